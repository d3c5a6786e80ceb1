"""Times duckiebot.simulate_batch from Python on the Rust benchmark's
workload (benches/sim.rs, `batch/kinematic/10000x1000`: 10^4 kinematic
robots, left wheels spread over ±1 %, 10^3 Euler steps of 10 ms under a
command that changes every second). Compare with
`cargo bench -p duckiebot --bench sim -- batch`."""

import time

import numpy as np

import duckiebot as db


def main(n=10_000, steps=1_000, repeat=5):
    base = db.Robot()
    robots = []
    for i in range(n):
        r = base.copy()
        r.wheel_radius_left = base.wheel_radius_left * (1.0 + 0.02 * (i / n - 0.5))
        robots.append(r)
    k = np.arange(steps // 100 + 1)
    u = 0.3 + 0.1 * (k % 5)
    commands = (k.astype(float), u, 0.8 - u)
    best = min(
        (lambda t0: (db.simulate_batch(robots, commands, steps=steps, dt=0.01), time.perf_counter() - t0)[1])(time.perf_counter())
        for _ in range(repeat)
    )
    print(f"simulate_batch: {best * 1e3:.1f} ms for {n} robots x {steps} steps ({best / (n * steps) * 1e9:.2f} ns per robot-step)")


if __name__ == "__main__":
    main()
