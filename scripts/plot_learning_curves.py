"""The README's learning curves (README, "Training"): the validation return of each training run
in ``results/train`` against env steps, beside the SMC's on the same validation split.

    python scripts/plot_learning_curves.py docs/learning_curves.png [results/train]

Reads each run's ``learning_curve.csv`` and ``train.json`` (written by ``python -m bekker
train``); the SMC's and the sensor-only SMC's validation returns are evaluated here.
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


def main(path: str, runs_dir: str = "results/train") -> None:
    runs = sorted(p.parent for p in pathlib.Path(runs_dir).glob("*/learning_curve.csv"))
    if not runs:
        raise SystemExit(f"no learning_curve.csv under {runs_dir}/: run python -m bekker train")
    refs = {
        "smc (privileged)": "smc",
        "smc on sensors (the residuals' base)": {"kind": "smc", "sensing": "sensors"},
    }
    ref_returns = {
        label: benchmark.evaluate(p, split="validation", progress=False).overall()["return"]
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
        ax.set_title(f"{title}: validation return (traction-v1, sensor-only policies)")
        ax.set_xlabel("env steps (millions)")
        ax.set_ylabel("mean validation return")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="lower right")
    lows = [min(line.get_ydata()) for line in axes[1].get_lines()]
    axes[1].set_ylim(min(lows) - 40, max(ref_returns.values()) + 120)
    fig.savefig(path, dpi=90)
    print(f"wrote {path}")


if __name__ == "__main__":
    main(
        sys.argv[1] if len(sys.argv) > 1 else "learning_curves.png",
        sys.argv[2] if len(sys.argv) > 2 else "results/train",
    )
