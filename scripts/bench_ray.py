"""RayVectorEnv against the local vector env: steps/s at N sub-envs with M = 1, 2 actors, and the
per-step overhead, side by side in one process on a Ray instance of this machine.

    python scripts/bench_ray.py [--num-envs 256] [--steps 300] [--scenario flat]

Prints a Markdown table and the machine. The overhead is the Ray env's time per step less the
local env's (the same physics, so the difference is dispatch, serialisation and gathering).
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np
import ray

import bekker
from bekker.distributed import RayVectorEnv


def timed(env: object, steps: int, n: int) -> float:
    """Seconds per step over ``steps`` steps of a constant forward torque (after 20 warm-up)."""
    actions = np.full((n, 3), 0.4)
    env.reset(seed=0)  # type: ignore[attr-defined]
    for _ in range(20):
        env.step(actions)  # type: ignore[attr-defined]
    started = time.perf_counter()
    for _ in range(steps):
        env.step(actions)  # type: ignore[attr-defined]
    return (time.perf_counter() - started) / steps


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--num-envs", type=int, default=256)
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--scenario", default="flat")
    parser.add_argument("--repeats", type=int, default=3, help="best of this many runs")
    args = parser.parse_args()
    n, cores = args.num_envs, os.cpu_count() or 1
    ray.init(num_cpus=cores, logging_level="warning", log_to_driver=False)
    rows = []
    local = bekker.RoverVectorEnv(args.scenario, n)
    base = min(timed(local, args.steps, n) for _ in range(args.repeats))
    rows.append(("local RoverVectorEnv", f"{cores} threads", base))
    local.close()
    for m in (1, 2):
        per_actor = max(1, cores // m)
        for every in (100, 0):
            env = RayVectorEnv(
                args.scenario, n, num_actors=m, num_cpus_per_actor=per_actor, checkpoint_every=every
            )
            t = min(timed(env, args.steps, n) for _ in range(args.repeats))
            label = "every 100 steps" if every else "at resets only"
            rows.append((f"RayVectorEnv M={m}", f"{per_actor} thread(s)/actor, ckpt {label}", t))
            env.close()
    print(
        f"\n{args.scenario}, N = {n}, {args.steps} steps (best of {args.repeats}); "
        f"{platform.processor() or platform.machine()}, {cores} cores, "
        f"Python {platform.python_version()}, Ray {ray.__version__}, one node\n"
    )
    print("| env | set-up | steps/s | ms/step | overhead/step µs |")
    print("|---|---|---:|---:|---:|")
    for name, setup, t in rows:
        overhead = "—" if name.startswith("local") else f"{(t - base) * 1e6:,.0f}"
        print(f"| {name} | {setup} | {n / t:,.0f} | {t * 1e3:.2f} | {overhead} |")
    ray.shutdown()


if __name__ == "__main__":
    main()
