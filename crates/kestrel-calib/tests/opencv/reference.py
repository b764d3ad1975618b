#!/usr/bin/env python3
"""OpenCV reference for kestrel-calib's parity test.

Runs OpenCV on the stereo sample images exactly as OpenCV's stereo_calib sample does
for the corners (findChessboardCorners with the default ADAPTIVE_THRESH|NORMALIZE_IMAGE
flags, then cornerSubPix with winSize (11, 11), zeroZone (-1, -1), criteria
COUNT+EPS 30 / 0.01), then calibrateCamera per camera (default flags: k1 k2 p1 p2 k3 all
free) and stereoCalibrate with CALIB_FIX_INTRINSIC on the pairs found in both images.
The square is 1 (results in squares). Writes one JSON document.

usage: reference.py DATA_DIR OUT_JSON
"""
import hashlib
import json
import os
import sys

import cv2
import numpy as np

PATTERN = (9, 6)
PAIRS = ["01", "02", "03", "04", "05", "06", "07", "08", "09", "11", "12", "13", "14"]


def main():
    data, out = sys.argv[1], sys.argv[2]
    obj = np.zeros((PATTERN[0] * PATTERN[1], 3), np.float32)
    obj[:, :2] = np.mgrid[0 : PATTERN[0], 0 : PATTERN[1]].T.reshape(-1, 2)
    crit = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 30, 0.01)
    images = {}
    corners = {"left": [], "right": []}
    both = []
    size = None
    for p in PAIRS:
        found_both = True
        pair = {}
        for cam in ("left", "right"):
            name = f"{cam}{p}.jpg"
            img = cv2.imread(os.path.join(data, name), cv2.IMREAD_GRAYSCALE)
            size = img.shape[::-1]
            ok, c = cv2.findChessboardCorners(
                img, PATTERN, cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
            )
            entry = {"found": bool(ok)}
            if ok:
                c = cv2.cornerSubPix(img, c, (11, 11), (-1, -1), crit)
                entry["corners"] = c.reshape(-1, 2).astype(float).tolist()
                pair[cam] = c
            else:
                found_both = False
            images[name] = entry
        if found_both:
            both.append(p)
            for cam in ("left", "right"):
                corners[cam].append(pair[cam])
    cams = {}
    for cam in ("left", "right"):
        pts = [c for c in corners[cam]]
        rms, k, d, _, _ = cv2.calibrateCamera([obj] * len(pts), pts, size, None, None)
        cams[cam] = {
            "rms_px": float(rms),
            "fx": float(k[0, 0]),
            "fy": float(k[1, 1]),
            "cx": float(k[0, 2]),
            "cy": float(k[1, 2]),
            "distortion": d.reshape(-1)[:5].astype(float).tolist(),
            "K": k,
            "D": d,
        }
    res = cv2.stereoCalibrate(
        [obj] * len(both),
        corners["left"],
        corners["right"],
        cams["left"]["K"],
        cams["left"]["D"],
        cams["right"]["K"],
        cams["right"]["D"],
        size,
        flags=cv2.CALIB_FIX_INTRINSIC,
    )
    srms, r, t = res[0], res[5], res[6]
    for c in cams.values():
        del c["K"], c["D"]
    with open(__file__, "rb") as f:
        script = f.read()
    doc = {
        "opencv_version": cv2.__version__,
        "numpy_version": np.__version__,
        "script": "crates/kestrel-calib/tests/opencv/reference.py",
        "script_sha256": hashlib.sha256(script).hexdigest(),
        "pattern": list(PATTERN),
        "square": 1.0,
        "image_size": list(size),
        "pairs_used": both,
        "images": images,
        "cameras": cams,
        "stereo": {
            "rms_px": float(srms),
            "rotation": r.astype(float).tolist(),
            "translation": t.reshape(-1).astype(float).tolist(),
        },
    }
    with open(out, "w") as f:
        json.dump(doc, f, indent=1)
        f.write("\n")


if __name__ == "__main__":
    main()
