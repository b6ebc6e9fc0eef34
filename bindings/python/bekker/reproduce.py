"""The paper's two experiments (Wu et al. 2011, §4; the docs' Physics page), beside its numbers.

Both at 200 m/h for 70 s on the paper's soil, from rest:

- ``paper-slope``: an 8° slope under the whole rover (an 8° slope needs about 35% slip with this
  soil and wheel; the paper does not give its angle). Fig. 4 (a): velocity-only
  control, the unloaded front wheel slips most (~60%); Fig. 4 (b): the proposed control, the three
  slips converge (~35%). Wheel energy 139.8 J vs 123.1 J.
- ``paper-ditch``: a ditch 0.10 m deep, 0.60 m wide at the top, with 30° walls, starting 1.0 m
  ahead of the rocker pivot (0.5 m ahead of the front wheel), so the front wheel meets it after
  ~9 s and the rear wheel has left it well inside the 70 s (the paper gives no size: two thirds of
  the wheel radius deep and four radii wide is a ditch every wheel drops into and must climb out
  of, with walls gentle enough for the default torque). Fig. 5: the proposed control holds the
  middle wheel's slip down. Energy 67.62 J vs 51.5 J.

``run`` drives each experiment with velocity-only control (``velocity_pid``) and the proposed one
(``smc``, the default strategy), plus the other baselines and SMC strategies for context, and
writes into the output folder: ``fig4a_slope_velocity_only.png``, ``fig4b_slope_smc.png``,
``fig5_ditch.png``, ``torques_energy.png``, ``timeseries.csv`` (every series of every run) and
``results.md`` (the table printed at the end).
"""

from __future__ import annotations

import csv
import math
import os
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from bekker import baselines
from bekker.errors import BekkerError, InputError

__all__ = ["EXPERIMENTS", "PAPER", "RUNS", "Run", "markdown_table", "run"]

#: The experiments: scenario name → title.
EXPERIMENTS: dict[str, str] = {
    "paper-slope": "8° slope, 70 s",
    "paper-ditch": "ditch 0.10 m deep × 0.60 m, 30° walls, 70 s",
}

#: The runs of each experiment: label → controller config. The first two are the paper's pair.
RUNS: dict[str, dict[str, Any]] = {
    "velocity-only": {"kind": "velocity_pid"},
    "proposed (smc)": {"kind": "smc"},
    "velocity + kn": {"kind": "velocity_pid_kn"},
    "smc limiter": {"kind": "smc", "strategy": "limiter"},
    "smc cascade": {"kind": "smc", "strategy": "cascade"},
    "smc paper surface": {"kind": "smc", "surface": "paper"},
    "smc sensors only": {"kind": "smc", "sensing": "sensors"},
    "energy_optimal": {"kind": "energy_optimal"},
    "min_max_tn (prior art)": {"kind": "min_max_tn"},
    "slip_tracking (prior art)": {"kind": "slip_tracking"},
}

#: The paper's published numbers (Wu et al. 2011, §4 and Figs. 4–5): energy in J, and the slips
#: it reports (front wheel ~60% under velocity-only control on the slope, ~35% for all three with
#: the proposed control). None where the paper gives no number.
PAPER: dict[str, dict[str, dict[str, float | None]]] = {
    "paper-slope": {
        "velocity-only": {"energy_j": 139.8, "peak_front": 0.60, "final": None},
        "proposed (smc)": {"energy_j": 123.1, "peak_front": None, "final": 0.35},
    },
    "paper-ditch": {
        "velocity-only": {"energy_j": 67.62, "peak_front": None, "final": None},
        "proposed (smc)": {"energy_j": 51.5, "peak_front": None, "final": None},
    },
}

WHEELS = ("front", "middle", "rear")


@dataclass
class Run:
    """One experiment under one controller."""

    experiment: str
    label: str
    series: dict[str, npt.NDArray[np.float64]]
    metrics: dict[str, Any]
    seconds: float = 0.0
    config: dict[str, Any] = field(default_factory=dict)


def run(
    out_dir: str | os.PathLike[str] = "results",
    *,
    seed: int = 0,
    plots: bool = True,
    progress: Callable[[str], None] | None = print,
) -> list[Run]:
    """Runs every experiment under every controller of :data:`RUNS`, writes the outputs into
    ``out_dir`` and returns the runs."""
    out_dir = os.fspath(out_dir)
    if plots:
        _pyplot()  # before the runs: a missing matplotlib fails at once, not after them
    os.makedirs(out_dir, exist_ok=True)
    runs: list[Run] = []
    total = len(EXPERIMENTS) * len(RUNS)
    for experiment in EXPERIMENTS:
        for label, controller in RUNS.items():
            start = time.perf_counter()
            series, metrics = baselines.rollout(experiment, controller, seed=seed)
            elapsed = time.perf_counter() - start
            runs.append(Run(experiment, label, series, metrics, elapsed, controller))
            if progress is not None:
                progress(
                    f"[{len(runs):2d}/{total}] {experiment:12s} {label:26s} "
                    f"E+ = {metrics['energy_j']:7.2f} J, final slips "
                    f"{_slips(metrics['final_slip'])}  ({elapsed:.2f} s)"
                )
    write_csv(runs, os.path.join(out_dir, "timeseries.csv"))
    table = markdown_table(runs)
    with open(os.path.join(out_dir, "results.md"), "w", encoding="utf-8") as f:
        f.write(table + "\n")
    if plots:
        write_plots(runs, out_dir)
    return runs


def _mean(metrics: Sequence[dict[str, Any]], key: str) -> float:
    return float(np.mean([m[key] for m in metrics]))


def _slips(values: Sequence[float]) -> str:
    return "/".join(f"{v:.3f}" for v in values)


def _find(runs: Sequence[Run], experiment: str, label: str) -> Run:
    for r in runs:
        if r.experiment == experiment and r.label == label:
            return r
    raise KeyError((experiment, label))


def write_csv(runs: Sequence[Run], path: str) -> None:
    """Every time series of every run, one row per control step (long format)."""
    columns = ["time_s", "distance_m", "speed_m_s", "energy_j"]
    per_wheel = ["slip", "torque_nm", "normal_load_n", "spin_rate_rad_s", "sinkage_m"]
    header = ["experiment", "controller", *columns]
    header += [f"{name}_{w}" for name in per_wheel for w in WHEELS]
    with open(path, "w", newline="", encoding="utf-8") as f:
        writer = csv.writer(f)
        writer.writerow(header)
        for r in runs:
            s = r.series
            for k in range(len(s["time_s"])):
                row: list[Any] = [r.experiment, r.label]
                row += [f"{s[c][k]:.6g}" for c in columns]
                row += [f"{s[name][k, i]:.6g}" for name in per_wheel for i in range(3)]
                writer.writerow(row)


def _fmt(value: float | None, spec: str = ".1f") -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "—"
    return format(value, spec)


def markdown_table(runs: Sequence[Run]) -> str:
    """Our energies, peak and final slips beside the paper's, as a Markdown table."""
    lines = [
        "| experiment | controller | E⁺ J (ours) | E⁺ J (paper) | E vs velocity-only (ours / "
        "paper) | peak slip F/M/R after 10 s | final slip F/M/R (last 10 s) | max Tᵢ/Nᵢ m | "
        "paper's slips |",
        "|---|---|---:|---:|---:|---|---|---:|---|",
    ]
    for experiment in EXPERIMENTS:
        reference = _find(runs, experiment, "velocity-only").metrics["energy_j"]
        paper = PAPER[experiment]
        paper_ref = paper["velocity-only"]["energy_j"]
        for r in (x for x in runs if x.experiment == experiment):
            m = r.metrics
            p = paper.get(r.label, {})
            paper_e = p.get("energy_j")
            ours_ratio = m["energy_j"] / reference - 1.0
            paper_ratio = (
                None if paper_e is None or paper_ref is None else paper_e / paper_ref - 1.0
            )
            ratio = f"{ours_ratio:+.1%} / {_fmt(paper_ratio, '+.1%')}"
            notes = []
            if p.get("peak_front") is not None:
                notes.append(f"front ~{p['peak_front']:.0%}")
            if p.get("final") is not None:
                notes.append(f"all ~{p['final']:.0%}")
            lines.append(
                f"| {experiment} | {r.label} | {m['energy_j']:.1f} | {_fmt(paper_e, '.2f')} | "
                f"{ratio} | {_slips(m['peak_slip'])} | {_slips(m['final_slip'])} | "
                f"{m['mean_max_torque_per_load_m']:.4f} | {', '.join(notes) or '—'} |"
            )
    return "\n".join(lines)


def _pyplot() -> Any:
    """matplotlib's pyplot on the Agg backend, or a BekkerError saying how to get it."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise BekkerError(
            "the plots need matplotlib (pip install 'bekker[plots]'); or pass --no-plots"
        ) from None
    return plt


def write_plots(runs: Sequence[Run], out_dir: str) -> None:
    """The paper's Fig. 4 (a)/(b) and Fig. 5 as slip-ratio plots, and torques and energy."""
    plt = _pyplot()

    colors = {"front": "tab:blue", "middle": "tab:orange", "rear": "tab:green"}

    def slip_axes(ax: Any, r: Run, title: str) -> None:
        t = r.series["time_s"]
        for i, w in enumerate(WHEELS):
            ax.plot(t, r.series["slip"][:, i], color=colors[w], label=f"{w} wheel")
        ax.set_xlabel("time t (s)")
        ax.set_ylabel("slip ratio λ")
        ax.set_title(title)
        ax.set_xlim(0, t[-1])
        ax.set_ylim(-0.2, 1.0)
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right")

    for name, label, title in (
        ("fig4a_slope_velocity_only.png", "velocity-only", "Fig. 4 (a): 8° slope, velocity-only"),
        ("fig4b_slope_smc.png", "proposed (smc)", "Fig. 4 (b): 8° slope, proposed (SMC)"),
    ):
        fig, ax = plt.subplots(figsize=(7, 4), layout="constrained")
        slip_axes(ax, _find(runs, "paper-slope", label), title)
        fig.savefig(os.path.join(out_dir, name), dpi=120)
        plt.close(fig)

    fig, axes = plt.subplots(1, 2, figsize=(12, 4), layout="constrained", sharey=True)
    for ax, label in zip(axes, ("velocity-only", "proposed (smc)"), strict=True):
        slip_axes(ax, _find(runs, "paper-ditch", label), f"Fig. 5: ditch, {label}")
    fig.savefig(os.path.join(out_dir, "fig5_ditch.png"), dpi=120)
    plt.close(fig)

    fig, axes = plt.subplots(3, 2, figsize=(12, 9), layout="constrained", sharex=True)
    for col, experiment in enumerate(EXPERIMENTS):
        for row, label in enumerate(("velocity-only", "proposed (smc)")):
            r = _find(runs, experiment, label)
            ax = axes[row, col]
            for i, w in enumerate(WHEELS):
                ax.plot(r.series["time_s"], r.series["torque_nm"][:, i], color=colors[w], label=w)
            ax.set_ylabel("motor torque (N·m)")
            ax.set_title(f"{experiment}: {label}")
            ax.grid(alpha=0.3)
            ax.legend(loc="upper right")
        ax = axes[2, col]
        for label, style in (("velocity-only", "-"), ("proposed (smc)", "--")):
            r = _find(runs, experiment, label)
            ax.plot(r.series["time_s"], r.series["energy_j"], style, color="k", label=label)
        ax.set_xlabel("time t (s)")
        ax.set_ylabel("motor energy E⁺ (J)")
        ax.set_title(f"{experiment}: energy")
        ax.grid(alpha=0.3)
        ax.legend(loc="upper left")
    fig.savefig(os.path.join(out_dir, "torques_energy.png"), dpi=120)
    plt.close(fig)


#: The terrains of :func:`compare`: label → (scenario, overrides). Flat, slope and ditch share a
#: goal of 3 m (the ditch lies between 1.0 and 1.6 m) within 120 s, so every run has a time to
#: goal; the rough task is the registered one (10 m within 300 s, a new terrain and soil per seed).
COMPARE_TERRAINS: dict[str, tuple[str, dict[str, Any]]] = {
    "flat": ("flat", {"episode": {"goal_distance_m": 3.0, "time_limit_s": 120.0}}),
    "slope 8°": ("paper-slope", {"episode": {"goal_distance_m": 3.0, "time_limit_s": 120.0}}),
    "ditch": ("paper-ditch", {"episode": {"goal_distance_m": 3.0, "time_limit_s": 120.0}}),
    "rough": ("rough", {}),
}


def compare(
    rough_seeds: int = 100,
    *,
    num_threads: int = 0,
    progress: Callable[[str], None] | None = print,
    out_dir: str | os.PathLike[str] | None = None,
    evaluator: Callable[..., list[dict[str, float]]] | None = None,
    runs: Sequence[str] | None = None,
    terrains: Sequence[str] | None = None,
) -> str:
    """Every controller of :data:`RUNS` on flat, slope, ditch (seed 0) and ``rough_seeds`` seeded
    rough terrains: energy per metre, mean |λ − λ̄|, the time mean of max(Tᵢ/Nᵢ) and time to goal,
    as a Markdown table (rough: means over the seeds that reached the goal, with how many did).
    With ``out_dir``, also writes ``compare.csv`` (one row per controller and terrain),
    ``compare.md`` and ``compare.png`` (energy per metre by terrain). ``evaluator`` replaces
    :func:`bekker.baselines.evaluate` (same arguments and result; :func:`bekker.distributed.compare`
    passes one that gathers the episodes from a cluster). ``runs`` and ``terrains`` pick a subset
    of :data:`RUNS` and :data:`COMPARE_TERRAINS` by name (all by default)."""
    run = baselines.evaluate if evaluator is None else evaluator
    chosen_runs = _subset(RUNS, runs, "runs")
    chosen_terrains = _subset(COMPARE_TERRAINS, terrains, "terrains")
    if out_dir is not None:
        _pyplot()
    rows: dict[str, dict[str, tuple[float, float, float, float, int, int]]] = {}
    for label, controller in chosen_runs.items():
        rows[label] = {}
        for terrain, (scenario, overrides) in chosen_terrains.items():
            seeds = range(rough_seeds) if scenario == "rough" else range(1)
            start = time.perf_counter()
            metrics = run(scenario, controller, seeds, num_threads=num_threads, **overrides)
            reached = [m for m in metrics if not math.isnan(m["time_to_goal_s"])]
            # Means over the episodes that reached the goal (an energy per metre of a stalled run
            # is not comparable); the count says how many did.
            basis = reached or metrics
            rows[label][terrain] = (
                _mean(basis, "energy_per_m"),
                _mean(basis, "mean_abs_slip_deviation"),
                _mean(basis, "mean_max_torque_per_load_m"),
                _mean(basis, "time_to_goal_s") if reached else math.nan,
                len(reached),
                len(metrics),
            )
            if progress is not None:
                progress(
                    f"{label:26s} {terrain:9s} {len(metrics):3d} "
                    f"episode{'' if len(metrics) == 1 else 's'}, "
                    f"{len(reached):3d} at the goal ({time.perf_counter() - start:.1f} s)"
                )
    names = list(chosen_terrains)
    head = "| controller | " + " | ".join(
        f"{t}: J/m · mean ∣λ−λ̄∣ · max T/N m · time to goal s" for t in names
    )
    lines = [head + " |", "|---|" + "---|" * len(names)]
    for label, per in rows.items():
        cells = []
        for t in names:
            e, dev, tn, ttg, n_goal, n = per[t]
            goal = _fmt(ttg, ".1f") if n == 1 else f"{_fmt(ttg, '.1f')} ({n_goal}/{n})"
            cells.append(f"{e:.1f} · {dev:.3f} · {tn:.4f} · {goal}")
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    table = "\n".join(lines)
    if out_dir is not None:
        _write_compare(rows, names, table, os.fspath(out_dir))
    return table


def _subset(table: Mapping[str, Any], names: Sequence[str] | None, what: str) -> dict[str, Any]:
    if names is None:
        return dict(table)
    unknown = [n for n in names if n not in table]
    if unknown:
        raise InputError(f"unknown {what} {unknown}; known: {', '.join(table)}")
    return {n: table[n] for n in names}


def _write_compare(
    rows: dict[str, dict[str, tuple[float, float, float, float, int, int]]],
    terrains: list[str],
    table: str,
    out_dir: str,
) -> None:
    os.makedirs(out_dir, exist_ok=True)
    with open(os.path.join(out_dir, "compare.csv"), "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(
            [
                "controller",
                "terrain",
                "energy_per_m",
                "mean_abs_slip_deviation",
                "mean_max_torque_per_load_m",
                "time_to_goal_s",
                "episodes_at_goal",
                "episodes",
            ]
        )
        for label, per in rows.items():
            for t in terrains:
                w.writerow([label, t, *per[t]])
    with open(os.path.join(out_dir, "compare.md"), "w", encoding="utf-8") as f:
        f.write(table + "\n")
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(10, 4.5), layout="constrained")
    width = 0.8 / len(rows)
    for k, (label, per) in enumerate(rows.items()):
        xs = np.arange(len(terrains)) + k * width
        ax.bar(xs, [per[t][0] for t in terrains], width, label=label)
    ax.set_xticks(np.arange(len(terrains)) + 0.4 - width / 2, terrains)
    ax.set_ylabel("energy per metre, J/m")
    ax.set_title("Every controller on each terrain (rough: the episodes that reached the goal)")
    ax.legend(fontsize=7, ncol=2)
    fig.savefig(os.path.join(out_dir, "compare.png"), dpi=120)
    plt.close(fig)
