"""Ship a trained policy as a pretrained policy of the package: score it on its suite's test split
and on the held-out conditions, record how it was trained, and write it into
``bindings/python/bekker/pretrained/NAME.npz`` (``bekker.load_policy("pretrained/NAME")``).

    python scripts/ship_pretrained.py results/train/RUN/policy.npz NAME

The metadata it adds (:mod:`bekker.pretrained` lists it): ``name``; ``command`` and
``retrain_command`` (the training command, and the one with the iterations the run made and no
time budget, rebuilt from the recorded config if the run predates their recording),
``first_iterates`` (from the run's ``learning_curve.csv`` beside the policy if the policy does
not carry them), ``suite_fingerprint``, ``machine``; ``test`` (the test-split summary, the
README's row, with the per-task goal rates within the band) and ``generalisation``
(:mod:`bekker.benchmark.generalisation`). It prints the README rows. ≈ 1 min per policy on the
2-core VM.
"""

from __future__ import annotations

import argparse
import csv
import os
import sys
from pathlib import Path

import bekker
from bekker.benchmark import get_suite
from bekker.benchmark.generalisation import CONDITIONS, generalisation_results, summary
from bekker.train import TrainConfig, first_iterates, machine, retrain_command

ROOT = Path(__file__).resolve().parents[1]
FOLDER = ROOT / "bindings" / "python" / "bekker" / "pretrained"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("policy", help="a trained policy.npz")
    parser.add_argument("name", help="its pretrained name, e.g. ars-linear-residual-v2")
    parser.add_argument("--threads", type=int, default=0)
    args = parser.parse_args()
    policy = bekker.load_policy(args.policy)
    meta = policy.metadata
    suite = get_suite(meta["suite"])
    cfg = TrainConfig(**meta["config"])
    meta.setdefault("command", cfg.command())
    meta.setdefault("retrain_command", retrain_command(cfg, int(meta["iterations"])))
    meta.setdefault("suite_fingerprint", suite.fingerprint())
    meta.setdefault("machine", machine())
    if "first_iterates" not in meta:
        curve = Path(args.policy).with_name("learning_curve.csv")
        with open(curve, encoding="utf-8") as f:
            meta["first_iterates"] = first_iterates(list(csv.DictReader(f)))
    meta["name"] = args.name
    runs = generalisation_results(policy, suite, num_threads=args.threads)
    test = runs["test split"]
    row = summary(test)
    row["by_task_goal_in_band"] = {
        task: test.task_metrics(task)["goal_in_band"] for task in test.tasks()
    }
    meta["test"] = row
    meta["generalisation"] = {k: summary(v) for k, v in runs.items()}
    FOLDER.mkdir(exist_ok=True)
    out = FOLDER / f"{args.name}.npz"
    policy.save(out)
    print(f"wrote {os.path.relpath(out, ROOT)} ({out.stat().st_size:,} bytes)")
    print(
        f"| {args.name} | {meta['env_steps'] / 1e6:.1f} M steps, {meta['wall_s'] / 60:.0f} min | "
        f"{row['goal_rate']:.2f} | {row['goal_in_band']:.2f} | {row['speed_error']:.2f} | "
        f"{row['energy_per_m']:.1f} | {row['return']:.0f} |"
    )
    gen = meta["generalisation"]
    print(
        " | ".join(
            f"{c}: {gen[c]['goal_in_band']:.2f} in band, {gen[c]['energy_per_m']:.1f} J/m"
            for c in CONDITIONS
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
