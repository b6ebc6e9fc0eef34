"""``python -m bekker train``: a policy by ARS, CMA-ES or PPO on a suite's train split
(:mod:`bekker.train`), then its test-split leaderboard beside the baselines."""

from __future__ import annotations

import argparse
import json
import os
from collections.abc import Sequence

from bekker.benchmark.leaderboard import DEFAULT_BASELINES, leaderboard_markdown, write_leaderboard
from bekker.benchmark.run import evaluate, evaluate_cached
from bekker.benchmark.suite import SUITES, get_suite
from bekker.errors import InputError
from bekker.train import TrainConfig, train, write_outputs

__all__ = ["main"]


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m bekker train``: train, write the policy and curve, then the leaderboard."""
    d = TrainConfig()
    parser = argparse.ArgumentParser(
        prog="bekker train",
        description="Train a policy with ARS or CMA-ES (numpy) or PPO (Stable-Baselines3, "
        "pip install 'bekker[sb3]') on a benchmark suite's train split (validated on its "
        "validation split, the best iterate kept as a numpy policy), then write its test-split "
        "leaderboard beside the baselines.",
    )
    parser.add_argument("--algo", default=d.algo, choices=["ars", "cmaes", "ppo"])
    parser.add_argument("--policy", default=d.policy, choices=["linear", "mlp"])
    parser.add_argument("--hidden", default="16", help="mlp hidden sizes, e.g. 32,32 (16)")
    parser.add_argument("--action-mode", default=d.action_mode, choices=["residual", "torque"])
    parser.add_argument("--observation", default=d.observation, choices=["sensors", "privileged"])
    parser.add_argument("--base-controller", help="residual base: a name or JSON config")
    parser.add_argument(
        "--history",
        default="0",
        help="the observation history, control steps back (memory), e.g. 0,10,20,40 (0: none)",
    )
    parser.add_argument("--suite", default=d.suite, choices=sorted(SUITES))
    parser.add_argument("--tasks", help="comma-separated tasks to train on (default: all)")
    parser.add_argument("--tasks-per-iteration", type=int, default=d.tasks_per_iteration)
    parser.add_argument("--validation-tasks", help="comma-separated tasks validated on (all)")
    parser.add_argument("--seed", type=int, default=d.seed)
    parser.add_argument("--iterations", type=int, default=d.iterations)
    parser.add_argument("--minutes", type=float, help="wall-time budget (stops earlier)")
    parser.add_argument("--directions", type=int, default=d.directions, help="ARS")
    parser.add_argument("--top", type=int, default=d.top, help="ARS")
    parser.add_argument("--step-size", type=float, default=d.step_size, help="ARS")
    parser.add_argument("--noise", type=float, default=d.noise, help="ARS")
    parser.add_argument("--population", type=int, default=d.population, help="CMA-ES")
    parser.add_argument("--sigma0", type=float, default=d.sigma0, help="CMA-ES")
    parser.add_argument(
        "--cost-weight",
        type=float,
        default=d.cost_weight,
        help="price of a step above the speed band, in return units (0)",
    )
    parser.add_argument(
        "--init", help="start from this policy (a file or pretrained/NAME; ARS, CMA-ES)"
    )
    parser.add_argument("--ppo-steps", type=int, default=d.ppo_steps, help="PPO")
    parser.add_argument("--ppo-envs-per-task", type=int, default=d.ppo_envs_per_task, help="PPO")
    parser.add_argument(
        "--eval-every", type=int, default=d.eval_every, help="iterations (PPO: rollouts)"
    )
    parser.add_argument(
        "--no-standardise-per-task",
        dest="standardise_per_task",
        action="store_false",
        help="sum the tasks' raw returns (default: each task's standardised over the candidates)",
    )
    parser.add_argument("--threads", type=int, default=0)
    parser.add_argument("--out", default=None, help="output folder (results/train/<label>)")
    parser.add_argument("--no-leaderboard", action="store_true", help="skip the test split")
    parser.add_argument("--quiet", action="store_true", help="no progress bars")
    args = parser.parse_args(argv)
    base = args.base_controller
    if base and base.strip().startswith("{"):
        try:
            base = json.loads(base)
        except json.JSONDecodeError as exc:
            raise InputError(f"--base-controller: not valid JSON ({exc})") from None
    hidden = _integers("--hidden", args.hidden, "layer sizes, e.g. 64,64")
    history = _integers("--history", args.history, "control steps, e.g. 0,10,20,40")
    cfg = TrainConfig(
        algo=args.algo,
        policy=args.policy,
        hidden=hidden,
        action_mode=args.action_mode,
        observation=args.observation,
        base_controller=base,
        suite=args.suite,
        tasks=tuple(args.tasks.split(",")) if args.tasks else None,
        tasks_per_iteration=args.tasks_per_iteration,
        validation_tasks=tuple(args.validation_tasks.split(",")) if args.validation_tasks else None,
        seed=args.seed,
        iterations=args.iterations,
        time_budget_s=None if args.minutes is None else 60.0 * args.minutes,
        directions=args.directions,
        top=args.top,
        step_size=args.step_size,
        noise=args.noise,
        population=args.population,
        sigma0=args.sigma0,
        eval_every=args.eval_every,
        num_threads=args.threads,
        ppo_steps=args.ppo_steps,
        cost_weight=args.cost_weight,
        init=args.init,
        ppo_envs_per_task=args.ppo_envs_per_task,
        history=history,
        standardise_per_task=args.standardise_per_task,
    )
    out = args.out or os.path.join("results", "train", cfg.label())
    print(f"bekker train {cfg.label()} (seed {cfg.seed}) → {out}/")
    result = train(cfg, progress=not args.quiet, log=print)
    paths = write_outputs(result, out)
    print(
        f"validation return {result.initial_validation_return:.0f} → "
        f"{result.best_validation_return:.0f} in {result.env_steps:,} env steps, "
        f"{result.wall_s / 60:.1f} min; wrote {', '.join(os.path.basename(p) for p in paths)}"
    )
    if not args.no_leaderboard:
        suite = get_suite(cfg.suite)
        cache = os.path.join("results", "benchmark", "cache")
        results = [
            evaluate_cached(
                policy,
                suite,
                "test",
                cache,
                label=label,
                num_threads=cfg.num_threads,
                progress=not args.quiet,
            )
            for label, policy in DEFAULT_BASELINES.items()
        ]
        mine = evaluate(
            result.policy,
            suite,
            "test",
            label=cfg.label(),
            num_threads=cfg.num_threads,
            progress=not args.quiet,
        )
        mine.env_steps, mine.wall_s = result.env_steps, result.wall_s
        results.append(mine)
        write_leaderboard(results, out)
        print()
        print(leaderboard_markdown(results))
    return 0


def _integers(flag: str, text: str, what: str) -> tuple[int, ...]:
    """A flag's comma-separated integers; InputError naming the flag otherwise."""
    try:
        return tuple(int(h) for h in text.split(",") if h)
    except ValueError:
        raise InputError(f"{flag} {text!r}: comma-separated {what}") from None
