"""Env throughput through Gymnasium: single env (`gymnasium.make`) and the Rust-batched vector env
(`gymnasium.make_vec`), env-steps per second with a fixed action, median of repeated trials after a
warm-up. Run by `make bench`. (The side-by-side comparison with MuJoCo envs is a later issue.)
"""

from __future__ import annotations

import os
import platform
import statistics
import time

import gymnasium as gym
import numpy as np

import bekker  # noqa: F401  (registers the ids)

ENV_ID = "bekker/PaperSlope-v0"
TRIALS = 5


def single_env_rate(steps: int = 2000) -> float:
    env = gym.make(ENV_ID)
    env.reset(seed=0)
    action = np.full(3, 0.5, dtype=np.float32)
    rates = []
    for trial in range(TRIALS + 1):
        t0 = time.perf_counter()
        for _ in range(steps):
            _, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                env.reset()
        if trial:  # the first is the warm-up
            rates.append(steps / (time.perf_counter() - t0))
    return statistics.median(rates)


def vector_env_rate(num_envs: int, num_threads: int, steps: int = 20) -> float:
    env = gym.make_vec(ENV_ID, num_envs=num_envs, num_threads=num_threads)
    env.reset(seed=0)
    actions = np.full((num_envs, 3), 0.5)
    rates = []
    for trial in range(TRIALS + 1):
        t0 = time.perf_counter()
        for _ in range(steps):
            env.step(actions)
        if trial:
            rates.append(steps * num_envs / (time.perf_counter() - t0))
    env.close()
    return statistics.median(rates)


def main() -> None:
    print(
        f"machine: {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}"
    )
    print(f"{ENV_ID} single env (gymnasium.make): {single_env_rate():10.0f} env-steps/s")
    for n in (64, 256):
        for threads in (1, 2):
            rate = vector_env_rate(n, threads)
            print(f"{ENV_ID} make_vec N={n:4d}, {threads} thread(s): {rate:10.0f} env-steps/s")


if __name__ == "__main__":
    main()
