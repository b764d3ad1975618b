#!/usr/bin/env python3
"""OpenCV baseline for `cargo bench -p kestrel-vision --bench detect` (see its docs).

Runs the usual OpenCV colour-blob pipeline on the frames the bench dumps with
KESTREL_BENCH_DUMP=1: cv2.cvtColor to Y'CrCb (YUYV frames go to RGB first, as OpenCV
has no direct YUYV→YCrCb), one cv2.inRange per colour box, cv2.findContours and
cv2.moments of every external contour. Single thread (cv2.setNumThreads(1)), timed
with time.perf_counter over many iterations (best of several repeats, like a
benchmark's low estimate; the mean is printed too). With --criterion DIR it reads
criterion's estimates of full_frame/* and prints the ratio kestrel / OpenCV.

    python3 crates/kestrel-vision/benches/opencv_baseline.py \
        --criterion "${CARGO_TARGET_DIR:-target}/criterion"
"""

import argparse
import json
import os
import tempfile
import time

import cv2
import numpy as np


def load(directory):
    with open(os.path.join(directory, "boxes.json")) as f:
        meta = json.load(f)
    w, h = meta["width"], meta["height"]
    frames = {}
    for name in ("rgb8_dark", "rgb8_bright"):
        bgr = cv2.imread(os.path.join(directory, name + ".png"), cv2.IMREAD_COLOR)
        assert bgr is not None and bgr.shape == (h, w, 3), name
        frames[name] = ("bgr", bgr)
    for name in ("yuyv_dark", "yuyv_bright"):
        raw = np.fromfile(os.path.join(directory, name + ".yuyv"), dtype=np.uint8)
        frames[name] = ("yuyv", raw.reshape(h, w, 2))
    # Y'CrCb channel order: box bounds [Y, U, V] become (Y, V, U).
    boxes = [
        (
            np.array([b["min"][0], b["min"][2], b["min"][1]], np.uint8),
            np.array([b["max"][0], b["max"][2], b["max"][1]], np.uint8),
        )
        for b in meta["boxes"]
    ]
    return frames, boxes


def pipeline(kind, img, boxes):
    if kind == "bgr":
        ycrcb = cv2.cvtColor(img, cv2.COLOR_BGR2YCrCb)
    else:
        rgb = cv2.cvtColor(img, cv2.COLOR_YUV2RGB_YUYV)
        ycrcb = cv2.cvtColor(rgb, cv2.COLOR_RGB2YCrCb)
    centres = []
    for lo, hi in boxes:
        mask = cv2.inRange(ycrcb, lo, hi)
        contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
        for c in contours:
            m = cv2.moments(c)
            if m["m00"] > 0:
                centres.append((m["m10"] / m["m00"], m["m01"] / m["m00"]))
    return centres


def time_per_frame(kind, img, boxes, iters, repeats):
    for _ in range(max(10, iters // 10)):
        pipeline(kind, img, boxes)
    runs = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(iters):
            pipeline(kind, img, boxes)
        runs.append((time.perf_counter() - t0) / iters)
    return min(runs), sum(runs) / len(runs)


def criterion_estimate(directory, bench):
    """Criterion's mean point estimate of `full_frame/<bench>`, seconds, or None."""
    path = os.path.join(directory, "full_frame_" + bench, "new", "estimates.json")
    try:
        with open(path) as f:
            return json.load(f)["mean"]["point_estimate"] * 1e-9
    except OSError:
        return None


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dir", default=os.path.join(tempfile.gettempdir(), "kestrel_bench"))
    ap.add_argument("--criterion", help="criterion output folder (target/criterion)")
    ap.add_argument("--iters", type=int, default=300)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    cv2.setNumThreads(1)
    frames, boxes = load(args.dir)
    print(f"OpenCV {cv2.__version__}, threads {cv2.getNumThreads()}")
    benches = {
        "rgb8_dark": "rgb8",
        "rgb8_bright": "rgb8_bright_background",
        "yuyv_dark": "yuyv",
        "yuyv_bright": "yuyv_bright_background",
    }
    for name, (kind, img) in frames.items():
        found = len(pipeline(kind, img, boxes))
        best, mean = time_per_frame(kind, img, boxes, args.iters, args.repeats)
        line = f"{name:12s} opencv best {best * 1e3:7.3f} ms  mean {mean * 1e3:7.3f} ms  ({found} contours)"
        if args.criterion:
            k = criterion_estimate(args.criterion, benches[name])
            if k is not None:
                line += f"  kestrel full_frame/{benches[name]} {k * 1e3:7.3f} ms  ratio opencv/kestrel {best / k:5.1f}x"
        print(line)


if __name__ == "__main__":
    main()
