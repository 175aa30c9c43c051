#!/usr/bin/python3
"""bench/snakes/skimage_peer.py - the peer of bench_snakes: scikit-image's active_contour on the
same images from the same starts. Reads a JSON job list written by bench_snakes, writes the
contours and the time per snake.

Each job: {"id", "image" (raw float32 file), "width", "height", "start": [[x, y], ...] or
"from": <job id> with "shrink": s (start from that job's result scaled by s about its centroid)}.
Settings: scikit-image's documented example (alpha=0.015, beta=10, gamma=0.001, w_edge=1),
Gaussian smoothing sigma = 2 px of the image normalised to 0..1 by its 1st/99th percentiles.
"""
import json
import sys
import time

import numpy as np
from skimage.filters import gaussian
from skimage.segmentation import active_contour


def main():
    jobs = json.load(open(sys.argv[1]))
    out = {}
    times = []
    for job in jobs:
        img = np.fromfile(job["image"], dtype=np.float32).reshape(job["height"], job["width"])
        lo, hi = np.percentile(img, [1, 99])
        img = np.clip((img - lo) / max(hi - lo, 1e-9), 0, 1)
        if "from" in job:
            prev = np.array(out[job["from"]]["contour"])
            c = prev.mean(axis=0)
            start = c + (prev - c) * job["shrink"]
        else:
            start = np.array(job["start"], dtype=float)
        init = start[:, ::-1]  # (row, col)
        t0 = time.perf_counter()
        smooth = gaussian(img, 2, preserve_range=False)
        snake = active_contour(smooth, init, alpha=0.015, beta=10, gamma=0.001, w_edge=1)
        dt = time.perf_counter() - t0
        times.append(dt)
        out[job["id"]] = {"contour": snake[:, ::-1].tolist(), "seconds": dt}
    json.dump(out, open(sys.argv[2], "w"))


if __name__ == "__main__":
    main()
