"""Soak test: a vector env of 256 sub-envs (the randomised rough scenario, short episodes so that
autoresets rebuild terrains all the time) stepped with random actions for some minutes, with
saved states taken and restored, single envs made, pickled and dropped, and rollouts run beside;
it prints the resident memory (VmRSS) as it goes and fails if it keeps growing.

    python scripts/soak.py --minutes 3        (what `make soak` runs)
"""

from __future__ import annotations

import argparse
import pickle
import sys
import time

import numpy as np

import bekker
from bekker import baselines


def rss_mib() -> float:
    """Resident set size of this process, MiB (Linux /proc)."""
    with open("/proc/self/status", encoding="ascii") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    return float("nan")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=3.0)
    parser.add_argument("--num-envs", type=int, default=256)
    parser.add_argument("--report-every-s", type=float, default=10.0)
    parser.add_argument(
        "--max-growth-mib",
        type=float,
        default=32.0,
        help="fail if RSS grows more than this between the end of the first fifth and the end",
    )
    args = parser.parse_args()
    env = bekker.RoverVectorEnv("rough", args.num_envs, episode={"time_limit_s": 5.0})
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    start = time.perf_counter()
    deadline = start + 60.0 * args.minutes
    next_report = start
    steps = 0
    samples: list[tuple[float, float]] = []
    print(f"{'t (s)':>8} {'sub-env steps':>14} {'RSS (MiB)':>10}")
    while (now := time.perf_counter()) < deadline:
        env.step(rng.uniform(-1.0, 1.0, (args.num_envs, 3)))
        steps += args.num_envs
        if steps % (50 * args.num_envs) == 0:
            # Save and restore a sub-env, pickle a single env, run a short rollout.
            i = int(rng.integers(args.num_envs))
            env.set_state(i, env.get_state(i))
            single = bekker.RoverEnv("rough", episode={"time_limit_s": 2.0})
            single.reset(seed=int(rng.integers(2**32)))
            pickle.loads(pickle.dumps(single)).step(np.zeros(3))
            baselines.rollout("paper-ditch", "smc", episode={"time_limit_s": 2.0})
        if now >= next_report:
            samples.append((now - start, rss_mib()))
            print(f"{now - start:8.1f} {steps:14d} {samples[-1][1]:10.1f}", flush=True)
            next_report += args.report_every_s
    samples.append((time.perf_counter() - start, rss_mib()))
    print(f"{samples[-1][0]:8.1f} {steps:14d} {samples[-1][1]:10.1f}")
    warm = samples[max(1, len(samples) // 5)][1]
    growth = samples[-1][1] - warm
    rate = steps / (samples[-1][0] or 1.0)
    print(
        f"{steps} sub-env steps ({rate:.0f}/s); RSS {warm:.1f} MiB after warm-up, "
        f"{samples[-1][1]:.1f} MiB at the end: growth {growth:+.1f} MiB "
        f"(allowed {args.max_growth_mib} MiB)"
    )
    return 0 if growth <= args.max_growth_mib else 1


if __name__ == "__main__":
    sys.exit(main())
