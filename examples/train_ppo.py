"""PPO (Stable-Baselines3) on the traction-v1 suite's train split, then its test-split leaderboard.

    pip install 'bekker[sb3]'    # Stable-Baselines3 and torch (about 4.5 GB with torch's CUDA libs)
    python examples/train_ppo.py --action-mode residual --steps 2000000 --out results/ppo-residual

Every task of the suite runs side by side (``bekker.sb3.make_sb3_suite_vec_env``, 4 sub-envs per
task, seeded from the train split only), on the normalised sensor-only observation; in residual
mode the actions add to the SMC on sensors alone, so the whole policy senses nothing privileged.
The model is saved as ``model.zip`` with ``model.bekker.json`` beside it (the env options), which
``python -m bekker evaluate results/ppo-residual/model.zip`` reads back.
"""

from __future__ import annotations

import argparse
import json
import os
import time

from bekker import benchmark
from bekker.sb3 import make_sb3_suite_vec_env


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--action-mode", default="residual", choices=["residual", "torque"])
    parser.add_argument("--steps", type=int, default=2_000_000, help="env steps to train")
    parser.add_argument("--envs-per-task", type=int, default=4)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default="results/ppo")
    args = parser.parse_args()

    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    env_kwargs: dict = {
        "observation": {"normalize": True},
        "control": {"action_mode": args.action_mode},
    }
    if args.action_mode == "residual":
        env_kwargs["base_controller"] = {"kind": "smc", "sensing": "sensors"}
    overrides = {k: v for k, v in env_kwargs.items() if k != "base_controller"}
    venv = make_sb3_suite_vec_env(
        "traction-v1",
        args.envs_per_task,
        base_controller=env_kwargs.get("base_controller"),
        **overrides,
    )
    # PPO(seed=...) seeds the sub-envs too: sub-env i starts at train seed ``seed + i``.
    # The observation is normalised by the env; the returns (thousands, with the arrival bonus
    # at the end) are scaled for the value function by SB3's running reward normalisation.
    model = PPO(
        "MlpPolicy",
        VecNormalize(venv, norm_obs=False, norm_reward=True, gamma=0.995),
        n_steps=256,
        batch_size=1024,
        learning_rate=3e-4,
        gamma=0.995,
        gae_lambda=0.95,
        ent_coef=0.0,
        # A small initial action noise: in residual mode the policy starts near the SMC.
        policy_kwargs={"log_std_init": -3.0 if args.action_mode == "residual" else -0.5},
        seed=args.seed,
        device="cpu",
        verbose=1,
    )
    started = time.perf_counter()
    model.learn(total_timesteps=args.steps, progress_bar=False)
    wall = time.perf_counter() - started
    os.makedirs(args.out, exist_ok=True)
    model.save(os.path.join(args.out, "model.zip"))
    with open(os.path.join(args.out, "model.bekker.json"), "w", encoding="utf-8") as f:
        json.dump({"env": env_kwargs, "env_steps": args.steps, "wall_s": wall}, f, indent=2)

    label = f"ppo-{args.action_mode}-sensors"
    result = benchmark.evaluate(model, label=label, **env_kwargs)
    result.env_steps, result.wall_s = args.steps, wall
    rows = [
        benchmark.evaluate_cached(
            p, benchmark.TRACTION_V1, "test", "results/benchmark/cache", label=name
        )
        for name, p in benchmark.DEFAULT_BASELINES.items()
    ]
    benchmark.write_leaderboard([*rows, result], args.out)
    print(benchmark.leaderboard_markdown([*rows, result]))


if __name__ == "__main__":
    main()
