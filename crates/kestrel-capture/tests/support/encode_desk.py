"""Encodes desk.png as the two webcam-style JPEGs that tests/mjpeg.rs and benches/mjpeg.rs decode.

Usage: python3 encode_desk.py DESK_PNG OUT_DIR

Writes, with cv2.imencode at quality 80, 4:2:2 chroma (the layout UVC webcams send), baseline,
and libjpeg's standard Huffman tables (no optimisation: the tests strip the tables and put the
standard ones back):
  OUT_DIR/desk_vga_422.jpg   the photo as it is (640x480);
  OUT_DIR/desk_720p_422.jpg  the photo resized to 1280x720 (cv2.INTER_CUBIC).
With opencv-python-headless 5.1.0 both are byte for byte the files once committed under
tests/data/. Exit status 3: cv2 is missing or too old to set the chroma subsampling (the
caller skips, or fails when KESTREL_REQUIRE_OPENCV=1); any other failure is an error.
"""
import os
import sys

try:
    import cv2
    import numpy  # noqa: F401  (cv2's arrays)

    SAMPLING = cv2.IMWRITE_JPEG_SAMPLING_FACTOR
    SAMPLING_422 = cv2.IMWRITE_JPEG_SAMPLING_FACTOR_422
except (ImportError, AttributeError) as e:
    print(f"python3 cannot use OpenCV for the desk JPEGs: {e}", file=sys.stderr)
    sys.exit(3)

QUALITY = 80
SIZES = {"desk_vga_422.jpg": None, "desk_720p_422.jpg": (1280, 720)}


def sof0_sampling(jpeg: bytes) -> tuple[int, int, list[int]]:
    """(width, height, per-component sampling bytes) from the baseline SOF0 segment."""
    at = 2
    while at + 4 <= len(jpeg):
        marker = jpeg[at + 1]
        length = int.from_bytes(jpeg[at + 2 : at + 4], "big")
        if marker == 0xC0:
            seg = jpeg[at + 4 : at + 2 + length]
            height = int.from_bytes(seg[1:3], "big")
            width = int.from_bytes(seg[3:5], "big")
            return width, height, [seg[7 + 3 * c] for c in range(seg[5])]
        if marker == 0xDA:
            break
        at += 2 + length
    raise SystemExit("encode_desk.py: no baseline SOF0 segment in the encoded JPEG")


def main() -> None:
    if len(sys.argv) != 3:
        raise SystemExit("usage: encode_desk.py DESK_PNG OUT_DIR")
    src_path, out_dir = sys.argv[1], sys.argv[2]
    src = cv2.imread(src_path, cv2.IMREAD_COLOR)
    if src is None:
        raise SystemExit(f"encode_desk.py: cv2.imread cannot read {src_path}")
    if src.shape[:2] != (480, 640):
        raise SystemExit(f"encode_desk.py: {src_path} is {src.shape[1]}x{src.shape[0]}, expected 640x480")
    params = [
        cv2.IMWRITE_JPEG_QUALITY, QUALITY,
        SAMPLING, SAMPLING_422,
        cv2.IMWRITE_JPEG_OPTIMIZE, 0,
        cv2.IMWRITE_JPEG_PROGRESSIVE, 0,
    ]
    for name, size in SIZES.items():
        img = src if size is None else cv2.resize(src, size, interpolation=cv2.INTER_CUBIC)
        ok, buf = cv2.imencode(".jpg", img, params)
        if not ok:
            raise SystemExit(f"encode_desk.py: cv2.imencode failed for {name}")
        jpeg = buf.tobytes()
        # imencode ignores flags it does not know: check that 4:2:2 was really applied
        # (luma 2x1, both chroma planes 1x1).
        width, height, sampling = sof0_sampling(jpeg)
        if (width, height) != (img.shape[1], img.shape[0]) or sampling != [0x21, 0x11, 0x11]:
            raise SystemExit(
                f"encode_desk.py: {name} came out {width}x{height} with sampling "
                f"{[hex(s) for s in sampling]}, expected 4:2:2 ['0x21', '0x11', '0x11']"
            )
        with open(os.path.join(out_dir, name), "wb") as f:
            f.write(jpeg)


if __name__ == "__main__":
    main()
