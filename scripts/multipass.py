"""What ruts and multipass change (docs/physics.md, "Ruts and multipass"; docs/validation.md,
"Multipass"): the paper's controllers on the scenarios with `rover.ruts` off and on, the
energy per metre, the distance driven (the paper's runs end at their 70 s time limit, the others
at the goal or an immobilisation) and each wheel's mean slip and sinkage over the second half of
the run.

`python scripts/multipass.py` prints the markdown table docs/validation.md quotes (about 3 s on a
2-core VM; tests/test_validation.py checks the page against it); `--json PATH` writes the
numbers.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable
from typing import Any

import numpy as np

from bekker import baselines

# (scenario, controller, seeds): the flat and paper runs are deterministic, rough is 8 seeds.
CASES: list[tuple[str, str, list[int]]] = [
    ("flat", "velocity_pid", [0]),
    ("paper-slope", "velocity_pid", [0]),
    ("paper-slope", "smc", [0]),
    ("paper-ditch", "smc", [0]),
    ("rough", "smc", list(range(8))),
]


def measure(
    scenario: str, controller: str, seeds: list[int], overrides: dict[str, Any]
) -> dict[str, Any]:
    """The controller's episodes on the scenario with the config `overrides` (e.g. `{"rover":
    {"ruts": True}}`): mean energy per metre and distance, each wheel's mean slip and sinkage over
    the second half, and the deepest sinkage any wheel reached."""
    energy, distance, slips, sinks, deepest = [], [], [], [], []
    for seed in seeds:
        series, metrics = baselines.rollout(scenario, controller, seed=seed, **overrides)
        half = len(series["time_s"]) // 2
        energy.append(metrics["energy_per_m"])
        distance.append(metrics["distance_m"])
        slips.append(series["slip"][half:].mean(axis=0))
        sinks.append(series["sinkage_m"][half:].mean(axis=0))
        deepest.append(series["sinkage_m"].max())
    return {
        "energy_per_m": float(np.mean(energy)),
        "distance_m": float(np.mean(distance)),
        "episodes": len(seeds),
        "slip": np.mean(slips, axis=0).round(3).tolist(),
        "sinkage_mm": (1000 * np.mean(sinks, axis=0)).round(1).tolist(),
        "deepest_mm": round(1000 * float(np.max(deepest)), 1),
    }


def table(rows: list[dict[str, Any]]) -> str:
    lines = [
        "| scenario (episodes) | controller | ruts | J/m | distance m | slip (front, middle, rear) "
        "| sinkage mm (front, middle, rear) |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['scenario']} ({r['episodes']}) | {r['controller']} "
            f"| {'on' if r['ruts'] else 'off'} | {r['energy_per_m']:.1f} | {r['distance_m']:.2f} "
            f"| {', '.join(f'{s:.3f}' for s in r['slip'])} "
            f"| {', '.join(f'{z:.1f}' for z in r['sinkage_mm'])} |"
        )
    return "\n".join(lines)


def rows() -> list[dict[str, Any]]:
    """Every case with ruts off and on."""
    out = []
    for scenario, controller, seeds in CASES:
        for ruts in (False, True):
            row: dict[str, Any] = {"scenario": scenario, "controller": controller, "ruts": ruts}
            row.update(measure(scenario, controller, seeds, {"rover": {"ruts": ruts}}))
            out.append(row)
    return out


def cli(
    doc: str,
    rows_of: Callable[[], list[dict[str, Any]]],
    table_of: Callable[[list[dict[str, Any]]], str],
) -> None:
    """The command line of such a script: prints the table; `--json PATH` writes the rows."""
    parser = argparse.ArgumentParser(description=doc.splitlines()[0])
    parser.add_argument("--json", help="write the numbers to this file")
    args = parser.parse_args()
    rows_ = rows_of()
    print(table_of(rows_))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows_, f, indent=2)


def main() -> None:
    cli(__doc__, rows, table)


if __name__ == "__main__":
    main()
