"""Times duckiebot.odometry on 10^6 paired samples from numpy arrays, end
to end in Python (issue 13's target: 15 ns per sample), against numpy's own
vectorised exact-arc odometry of the same counts."""

import sys
import time

import numpy as np

import duckiebot as db


def numpy_exact(t, left, right, robot):
    """The exact arc step (MODEL.md §3) in vectorised numpy."""
    ml, mr = robot.metres_per_tick
    dl = np.diff(left, prepend=left[0]) * ml
    dr = np.diff(right, prepend=right[0]) * mr
    d = 0.5 * (dl + dr)
    dth = (dr - dl) / robot.baseline
    theta = np.cumsum(dth)
    h = 0.5 * dth
    chord = d * np.sinc(h / np.pi)
    mid = theta - h
    x = np.cumsum(chord * np.cos(mid))
    y = np.cumsum(chord * np.sin(mid))
    return x, y, theta


def best(f, repeat):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        f()
        times.append(time.perf_counter() - t0)
    return min(times)


def main(n=1_000_000, repeat=7):
    rng = np.random.default_rng(0)
    t = np.arange(n) / 30.0
    left = np.cumsum(rng.integers(0, 6, n))
    right = np.cumsum(rng.integers(0, 6, n))
    robot = db.Robot()
    ours = best(lambda: db.odometry(t, left, right, robot=robot), repeat)
    ref = best(lambda: numpy_exact(t, left, right, robot), repeat)
    x = db.odometry(t, left, right, robot=robot)["x"]
    xr, _, _ = numpy_exact(t, left, right, robot)
    print(f"duckiebot.odometry: {ours / n * 1e9:.1f} ns per sample ({n} samples, best of {repeat})")
    print(f"numpy exact arc:    {ref / n * 1e9:.1f} ns per sample; largest difference {np.max(np.abs(x - xr)):.2e} m")


if __name__ == "__main__":
    main(*(int(a) for a in sys.argv[1:]))
