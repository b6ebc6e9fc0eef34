"""The learning curves of docs/training.md: the validation return of each training run in a
folder against env steps, beside the SMC's on the same validation split.

    python scripts/plot_learning_curves.py docs/learning_curves_v2.png results/train traction-v2
    python scripts/plot_learning_curves.py docs/learning_curves.png results/train traction-v1

Reads each run's ``learning_curve.csv`` and ``train.json`` (written by ``python -m bekker
train``) whose suite is the one named; the privileged SMC's and the residuals' base's validation
returns (on traction-v1 the SMC on its sensors alone, on traction-v2 the SMC on the rover's
state estimator) are evaluated here.
"""

from __future__ import annotations

import csv
import json
import math
import pathlib
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from bekker import benchmark


def _suite(run: pathlib.Path) -> str:
    config = json.loads((run / "train.json").read_text(encoding="utf-8"))["config"]
    return str(config.get("suite", "traction-v1"))


def main(path: str, runs_dir: str = "results/train", suite: str = "traction-v2") -> None:
    runs = sorted(p.parent for p in pathlib.Path(runs_dir).glob("*/learning_curve.csv"))
    runs = [r for r in runs if _suite(r) == suite]
    if not runs:
        raise SystemExit(f"no {suite} learning_curve.csv under {runs_dir}/: run bekker train")
    base = "sensors" if suite == "traction-v1" else "estimated"
    refs = {
        "smc (privileged)": "smc",
        f"smc on {base} (the residuals' base)": {"kind": "smc", "sensing": base},
    }
    ref_returns = {
        label: benchmark.evaluate(p, suite, "validation", progress=False).overall()["return"]
        for label, p in refs.items()
    }
    fig, axes = plt.subplots(1, 2, figsize=(13, 4.8), layout="constrained")
    for run in runs:
        info = json.loads((run / "train.json").read_text(encoding="utf-8"))
        mode = info["config"]["action_mode"]
        ax = axes[0] if mode == "torque" else axes[1]
        with open(run / "learning_curve.csv", encoding="utf-8") as f:
            rows = [r for r in csv.DictReader(f) if not math.isnan(float(r["validation_return"]))]
        steps = [0.0] + [float(r["env_steps"]) / 1e6 for r in rows]
        vals = [info["initial_validation_return"]] + [float(r["validation_return"]) for r in rows]
        label = f"{run.name} ({info['env_steps'] / 1e6:.1f} M steps, {info['wall_s'] / 60:.0f} min)"
        ax.plot(steps, vals, ".-", lw=1, label=label)
    for ax, title in zip(axes, ("torque mode", "residual mode"), strict=True):
        for (label, ret), style in zip(ref_returns.items(), ("--", ":"), strict=True):
            ax.axhline(ret, color="k", lw=0.8, ls=style, label=f"{label}: {ret:.0f}")
        ax.set_title(f"{title}: validation return ({suite}, sensor-only policies)")
        ax.set_xlabel("env steps (millions)")
        ax.set_ylabel("mean validation return")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="lower right")
    ys = [line.get_ydata() for line in axes[1].get_lines()]
    axes[1].set_ylim(min(min(y) for y in ys) - 40, max(max(y) for y in ys) + 120)
    fig.savefig(path, dpi=90)
    print(f"wrote {path}")


if __name__ == "__main__":
    main(
        sys.argv[1] if len(sys.argv) > 1 else "learning_curves.png",
        sys.argv[2] if len(sys.argv) > 2 else "results/train",
        sys.argv[3] if len(sys.argv) > 3 else "traction-v2",
    )
