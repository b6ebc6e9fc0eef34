"""The vector env's asynchronous and live-config interfaces, measured side by side in one run.

- `set_attr` on N randomised rough sub-envs (a curriculum step) against rebuilding them
  (construction, and construction plus the first reset, which builds a terrain per sub-env);
- sub-env steps/s of the synchronous `step` against EnvPool-style `send`/`recv` with
  batch_size = N/2, under a free numpy policy and under one that spends `--policy-ms` per N
  observations with the GIL released (inference elsewhere: another process, an accelerator),
  which the asynchronous mode can overlap with the physics.

Each figure is the best of `--trials` (the machines are shared). Prints a markdown table.

    python scripts/bench_vector_api.py [--num-envs 256] [--steps 100] [--trials 3]
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from collections.abc import Callable

import numpy as np
import numpy.typing as npt

import bekker
from bekker.bench import cpu_model

Policy = Callable[[npt.NDArray[np.float32], float], npt.NDArray[np.float64]]
W = np.random.default_rng(0).standard_normal((14, 3)) * 0.1


def policy(obs: npt.NDArray[np.float32], cost_s: float) -> npt.NDArray[np.float64]:
    if cost_s > 0:
        time.sleep(cost_s)  # time.sleep releases the GIL, as inference elsewhere would
    return np.tanh(obs[:, :14] @ W + 0.5)


def best(trials: int, fn: Callable[[], float]) -> float:
    return min(fn() for _ in range(trials))


def sync_rate(n: int, steps: int, cost_s: float) -> float:
    env = bekker.RoverVectorEnv("flat", n)
    obs, _ = env.reset(seed=0)
    start = time.perf_counter()
    for _ in range(steps):
        obs, *_ = env.step(policy(obs, cost_s))
    rate = n * steps / (time.perf_counter() - start)
    env.close()
    return rate


def async_rate(n: int, steps: int, cost_s: float) -> float:
    env = bekker.RoverVectorEnv("flat", n, batch_size=n // 2)
    env.async_reset(seed=0)
    start = time.perf_counter()
    for _ in range(2 * steps):  # two half batches per step of every sub-env
        obs, _, _, _, infos = env.recv()
        env.send(policy(obs, cost_s / 2), infos["env_id"])
    rate = n * steps / (time.perf_counter() - start)
    env.close()
    return rate


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--num-envs", type=int, default=256)
    parser.add_argument("--steps", type=int, default=100)
    parser.add_argument("--trials", type=int, default=3)
    parser.add_argument("--policy-ms", type=float, default=5.0)
    args = parser.parse_args()
    n, trials = args.num_envs, args.trials

    def build() -> float:
        start = time.perf_counter()
        bekker.RoverVectorEnv("rough", n).close()
        return time.perf_counter() - start

    def build_and_reset() -> float:
        start = time.perf_counter()
        env = bekker.RoverVectorEnv("rough", n)
        env.reset(seed=0)
        elapsed = time.perf_counter() - start
        env.close()
        return elapsed

    live = bekker.RoverVectorEnv("rough", n)
    live.reset(seed=0)
    changes: list[tuple[str, object]] = [
        ("randomization.ranges.control.commanded_speed_m_s", [[0.05, 0.06]] * n),
        ("terrain.profile.amplitude_m", 0.03),
        ("randomization.ranges.terrain.soil.cohesion_pa", [[600.0, 800.0]] * n),
        ("reward.energy", 2.0),
    ]
    rows: list[tuple[str, str]] = []
    for name, value in changes:

        def change(name: str = name, value: object = value) -> float:
            start = time.perf_counter()
            live.set_attr(name, value)
            return time.perf_counter() - start

        rows.append(
            (
                f"`set_attr('{name}', …)` on {n} rough sub-envs",
                f"{best(trials, change) * 1e3:.1f} ms",
            )
        )
    live.close()
    rows.append((f"rebuild {n} rough sub-envs", f"{best(trials, build) * 1e3:.0f} ms"))
    rows.append(
        (
            f"rebuild {n} rough sub-envs and reset them",
            f"{best(trials, build_and_reset) * 1e3:.0f} ms",
        )
    )
    for cost_ms in (0.0, args.policy_ms):
        cost = cost_ms / 1e3
        s = max(sync_rate(n, args.steps, cost) for _ in range(trials))
        a = max(async_rate(n, args.steps, cost) for _ in range(trials))
        what = (
            "a free numpy policy"
            if cost_ms == 0
            else f"a policy of {cost_ms:g} ms per {n} obs, GIL released"
        )
        rows.append((f"flat, N = {n}, {what}: `step`", f"{s:,.0f} sub-env steps/s"))
        rows.append(
            (
                f"the same, `send`/`recv` with batch_size = {n // 2}",
                f"{a:,.0f} sub-env steps/s ({a / s:.2f}×)",
            )
        )
    print(
        f"machine: {cpu_model()}, {os.cpu_count()} logical CPUs; "
        f"CPython {platform.python_version()}; bekker {bekker.__version__}; best of {trials}"
    )
    print("| what | measured |\n|---|---:|")
    for what, value in rows:
        print(f"| {what} | {value} |")


if __name__ == "__main__":
    main()
