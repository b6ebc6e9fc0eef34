"""RayVectorEnv against the local vector env: steps/s at N sub-envs with M = 1, 2 actors, and the
per-step overhead, side by side in one process on a Ray instance of this machine.

    python scripts/bench_ray.py [--num-envs 256] [--steps 100] [--rounds 5] [--scenario flat]

Prints a Markdown table and the machine, at N and at N = 4 (where the physics is negligible and
the time is the fixed cost of a step through Ray). The overhead is the Ray env's time per step
less the local env's (the same physics, so the difference is dispatch, serialisation, gathering
and the checkpoints).
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from typing import Any

import numpy as np
import ray

import bekker
from bekker.bench import cpu_model
from bekker.distributed import RayVectorEnv


def _seconds_per_step(env: Any, steps: int, n: int) -> float:
    actions = np.full((n, 3), 0.4)
    started = time.perf_counter()
    for _ in range(steps):
        env.step(actions)
    return (time.perf_counter() - started) / steps


def measure(envs: dict[str, Any], n: int, steps: int, rounds: int) -> dict[str, float]:
    """Seconds per step of each env: the envs take turns, ``rounds`` times ``steps`` steps each
    (after a reset and 20 warm-up steps), and each keeps its fastest round, so load from other
    processes on the machine spreads over all of them rather than one."""
    for env in envs.values():
        env.reset(seed=0)
        _seconds_per_step(env, 20, n)
    best = dict.fromkeys(envs, float("inf"))
    for _ in range(rounds):
        for name, env in envs.items():
            best[name] = min(best[name], _seconds_per_step(env, steps, n))
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--num-envs", type=int, default=256)
    parser.add_argument("--steps", type=int, default=100, help="steps per round")
    parser.add_argument("--rounds", type=int, default=5, help="rounds (each env keeps its best)")
    parser.add_argument("--scenario", default="flat")
    args = parser.parse_args()
    cores = os.cpu_count() or 1
    # The envs take turns, so they may reserve more logical CPUs than the machine has (each
    # RayVectorEnv reserves num_actors × num_cpus_per_actor while it lives).
    ray.init(num_cpus=8 * cores, logging_level="warning", log_to_driver=False)
    for n in (args.num_envs, 4):
        envs: dict[str, Any] = {"local RoverVectorEnv": bekker.RoverVectorEnv(args.scenario, n)}
        setups = {"local RoverVectorEnv": f"{cores} threads"}
        for m in (1, 2):
            per_actor = max(1, cores // m)
            for every in (100, 0):
                name = f"RayVectorEnv M={m}" + ("" if every else ", no checkpoints")
                envs[name] = RayVectorEnv(
                    args.scenario,
                    n,
                    num_actors=m,
                    num_cpus_per_actor=per_actor,
                    checkpoint_every=every,
                )
                setups[name] = f"{per_actor} thread(s)/actor, " + (
                    f"checkpoint every {every} steps" if every else "checkpoint at resets only"
                )
        t = measure(envs, n, args.steps, args.rounds)
        base = t["local RoverVectorEnv"]
        print(
            f"\n{args.scenario}, N = {n}, best of {args.rounds} rounds of {args.steps} steps; "
            f"{cpu_model()}, {cores} cores, Python {platform.python_version()}, "
            f"Ray {ray.__version__}, one node\n"
        )
        print("| env | set-up | steps/s | ms/step | overhead/step µs |")
        print("|---|---|---:|---:|---:|")
        for name, sec in t.items():
            overhead = "—" if name == "local RoverVectorEnv" else f"{(sec - base) * 1e6:,.0f}"
            print(f"| {name} | {setups[name]} | {n / sec:,.0f} | {sec * 1e3:.2f} | {overhead} |")
        for env in envs.values():
            env.close()
    ray.shutdown()


if __name__ == "__main__":
    main()
