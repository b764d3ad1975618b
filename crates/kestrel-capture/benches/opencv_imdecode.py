"""Times OpenCV's cv2.imdecode on JPEG files, for the ratio printed by benches/mjpeg.rs.

Usage: python3 opencv_imdecode.py ITERATIONS FILE...
Prints one line per file: "<file> <median µs> <min µs> <width>x<height>". Decodes to BGR (OpenCV's
default, the same work as RGB). Single-threaded like the Rust decoder.
"""
import statistics
import sys
import time

import cv2
import numpy as np


def main() -> None:
    iterations = int(sys.argv[1])
    cv2.setNumThreads(1)
    for path in sys.argv[2:]:
        data = np.frombuffer(open(path, "rb").read(), dtype=np.uint8)
        img = cv2.imdecode(data, cv2.IMREAD_COLOR)
        if img is None:
            print(f"{path} failed failed 0x0")
            continue
        for _ in range(10):
            cv2.imdecode(data, cv2.IMREAD_COLOR)
        times = []
        for _ in range(iterations):
            t0 = time.perf_counter_ns()
            cv2.imdecode(data, cv2.IMREAD_COLOR)
            times.append(time.perf_counter_ns() - t0)
        median_us = statistics.median(times) / 1000.0
        min_us = min(times) / 1000.0
        print(f"{path} {median_us:.1f} {min_us:.1f} {img.shape[1]}x{img.shape[0]}")


if __name__ == "__main__":
    main()
