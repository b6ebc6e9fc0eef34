"""``python -m bekker tune``: a baseline's gains tuned by Ray Tune and Optuna on a suite's train
split (:func:`bekker.distributed.tune`; needs the ray extra)."""

from __future__ import annotations

import argparse
import os
from collections.abc import Sequence

from bekker.benchmark.suite import TRACTION_V1
from bekker.distributed import SEARCH_SPACES, init, tune

__all__ = ["main"]


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m bekker tune``: tune a baseline's gains and write its controller config."""
    parser = argparse.ArgumentParser(
        prog="bekker tune",
        description="Tune a baseline's gains with Ray Tune and Optuna on a benchmark suite's "
        "train split; evaluate the best config beside the default on the test split and write "
        "it as a controller JSON file (controller.json) that `bekker evaluate` takes.",
    )
    parser.add_argument("--baseline", default="smc", choices=sorted(SEARCH_SPACES))
    parser.add_argument("--samples", type=int, default=32, help="trials (default 32)")
    parser.add_argument("--seed", type=int, default=0, help="the Optuna sampler's seed (0)")
    parser.add_argument(
        "--concurrent",
        type=int,
        help="trials at once (default: the cluster's CPUs; 1 is reproducible)",
    )
    parser.add_argument(
        "--train-seeds", type=int, default=4, help="train seeds per task and trial (default 4)"
    )
    parser.add_argument("--tasks", help="comma-separated subset of the suite's tasks")
    parser.add_argument("--suite", default=TRACTION_V1.name)
    parser.add_argument("--minutes", type=float, help="stop starting trials after this long")
    parser.add_argument("--out", default="results/tune", help="output folder (results/tune)")
    parser.add_argument(
        "--ray",
        metavar="ADDRESS",
        default="local",
        help="'auto' (the cluster this machine joined), HOST:PORT of its head, or 'local' (the "
        "default: a cluster of this machine)",
    )
    args = parser.parse_args(argv)
    init(None if args.ray == "local" else args.ray)
    result = tune(
        args.baseline,
        num_samples=args.samples,
        max_concurrent=args.concurrent,
        seed=args.seed,
        suite=args.suite,
        tasks=args.tasks.split(",") if args.tasks else None,
        train_seeds=args.train_seeds,
        out_dir=args.out,
        time_budget_s=None if args.minutes is None else 60.0 * args.minutes,
    )
    print(result.markdown())
    print(f"\nwrote {', '.join(os.path.basename(p) for p in result.paths)} into {args.out}/")
    return 0
