#!/usr/bin/python3
"""Peer for bench/rpeak: a vectorised (batch) Pan-Tompkins QRS detector in NumPy/SciPy.

Reads raw float32 samples (millivolts) from the file given as argv[1] at the rate argv[2],
detects QRS complexes with the same signal chain as cathflow's streaming detector (5-15 Hz
Butterworth band-pass, five-point derivative, squaring, 150 ms moving-window integration), but
all at once: peaks of the integrated signal at least 200 ms apart above an adaptive threshold
(SPKI/NPKI updated beat by beat in a Python loop over the candidate peaks), the R wave as the
largest deflection near each. Prints "seconds N" (detection time, without file reading) and then
one detected sample per line.
"""
import sys
import time

import numpy as np
from scipy import signal


def detect(x, fs):
    b, a = signal.butter(2, [5 / (fs / 2), 15 / (fs / 2)], btype="band")
    bp = signal.lfilter(b, a, x - x[0])
    k = max(1, int(round(fs / 200)))
    d = np.zeros_like(bp)
    d[4 * k:] = (2 * bp[4 * k:] + bp[3 * k:-k] - bp[k:-3 * k] - 2 * bp[:-4 * k]) / 8
    w = int(round(0.15 * fs))
    mwi = np.convolve(d * d, np.ones(w) / w, mode="full")[: len(d)]
    peaks, _ = signal.find_peaks(mwi, distance=int(0.2 * fs))
    learn = peaks[peaks < 2 * fs]
    spki = mwi[: int(2 * fs)].max() / 3
    npki = mwi[: int(2 * fs)].mean() / 2
    out = []
    half = int(0.06 * fs)
    span = w + 2 * k
    for p in peaks:
        v = mwi[p]
        thr = npki + 0.25 * (spki - npki)
        if v > thr and (not out or p - out[-1][0] > 0.2 * fs):
            spki = 0.125 * v + 0.875 * spki
            lo = max(0, p - span)
            q = lo + int(np.argmax(np.abs(bp[lo:p + 1])))
            a0, a1 = max(0, q - half), min(len(x), q + half + 1)
            seg = x[a0:a1]
            r = a0 + int(np.argmax(np.abs(seg - seg.mean())))
            out.append((p, r))
        else:
            npki = 0.125 * v + 0.875 * npki
    del learn
    return [r for _, r in out]


def main():
    x = np.fromfile(sys.argv[1], dtype=np.float32).astype(np.float64)
    fs = float(sys.argv[2])
    t0 = time.perf_counter()
    r = detect(x, fs)
    dt = time.perf_counter() - t0
    print("seconds", dt)
    print("\n".join(str(v) for v in r))


if __name__ == "__main__":
    main()
