"""Throughput of the Python batch calls of bekker.terramechanics (100 000 inputs).

Run with `make bench` (after the criterion benchmarks). Reports the median of repeated trials after
a warm-up, in ns per element, beside the same inputs evaluated one Python call at a time (to show
what the batch call saves).
"""

from __future__ import annotations

import os
import platform
import statistics
import time

import numpy as np

from bekker import terramechanics as tm

N = 100_000
TRIALS = 15


def median_seconds(fn, trials: int = TRIALS) -> float:  # type: ignore[no-untyped-def]
    fn()  # warm-up
    times = []
    for _ in range(trials):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    rng = np.random.default_rng(0)
    z = rng.uniform(0.0, 0.075, N)
    slip = rng.uniform(-0.9, 0.99, N)
    load = rng.uniform(1.0, 60.0, N)
    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"Python {platform.python_version()}, numpy {np.__version__}"
    )
    t = median_seconds(lambda: tm.wheel_forces(z, slip))
    print(f"wheel_forces   batch of {N}: {t * 1e3:8.2f} ms  = {t / N * 1e9:7.1f} ns/element")
    t = median_seconds(lambda: tm.solve_sinkage(load, slip), trials=5)
    print(f"solve_sinkage  batch of {N}: {t * 1e3:8.2f} ms  = {t / N * 1e9:7.1f} ns/element")
    m = 2_000
    t = median_seconds(lambda: [tm.wheel_forces(z[i], slip[i]) for i in range(m)], trials=5)
    print(f"wheel_forces   one call per element: {t / m * 1e9:7.0f} ns/element")


if __name__ == "__main__":
    main()
