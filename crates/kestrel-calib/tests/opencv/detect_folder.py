#!/usr/bin/env python3
"""OpenCV on every image of a folder, as OpenCV's calibration sample does it:
findChessboardCorners (ADAPTIVE_THRESH | NORMALIZE_IMAGE), cornerSubPix winSize (11, 11),
zeroZone (-1, -1), COUNT+EPS 30 / 0.01, then calibrateCamera (default flags) on the views
found (square = 1). Times the detection (find + subpix) of each image, the decode not
included; the best of REPEATS runs (default 1). Writes one JSON document.

usage: detect_folder.py DIR COLSxROWS OUT_JSON [REPEATS]
"""
import json
import os
import sys
import time

import cv2
import numpy as np


def main():
    folder, pattern, out = sys.argv[1], sys.argv[2], sys.argv[3]
    repeats = int(sys.argv[4]) if len(sys.argv) > 4 else 1
    cols, rows = (int(v) for v in pattern.lower().split("x"))
    obj = np.zeros((cols * rows, 3), np.float32)
    obj[:, :2] = np.mgrid[0:cols, 0:rows].T.reshape(-1, 2)
    crit = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 30, 0.01)
    names = sorted(
        n for n in os.listdir(folder) if n.lower().endswith((".png", ".jpg", ".jpeg"))
    )
    images = {}
    pts = []
    size = None
    total = 0.0
    for n in names:
        img = cv2.imread(os.path.join(folder, n), cv2.IMREAD_GRAYSCALE)
        size = img.shape[::-1]
        dt = float("inf")
        for _ in range(repeats):
            t0 = time.perf_counter()
            ok, c = cv2.findChessboardCorners(
                img, (cols, rows), cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
            )
            if ok:
                c = cv2.cornerSubPix(img, c, (11, 11), (-1, -1), crit)
            dt = min(dt, time.perf_counter() - t0)
        total += dt
        entry = {"found": bool(ok), "time_s": dt}
        if ok:
            entry["corners"] = c.reshape(-1, 2).astype(float).tolist()
            pts.append(c)
        images[n] = entry
    doc = {
        "opencv_version": cv2.__version__,
        "pattern": [cols, rows],
        "images": images,
        "detect_time_s": total,
        "found": len(pts),
    }
    if len(pts) >= 3:
        rms, k, d, _, _ = cv2.calibrateCamera([obj] * len(pts), pts, size, None, None)
        doc["calibration"] = {
            "rms_px": float(rms),
            "fx": float(k[0, 0]),
            "fy": float(k[1, 1]),
            "cx": float(k[0, 2]),
            "cy": float(k[1, 2]),
            "distortion": d.reshape(-1)[:5].astype(float).tolist(),
        }
    with open(out, "w") as f:
        json.dump(doc, f)


if __name__ == "__main__":
    main()
