"""What slip-sinkage changes (docs/physics.md, "Slip-sinkage"; docs/validation.md,
"Slip-sinkage"): the paper's controllers on the scenarios of scripts/multipass.py with the soil's
`slip_sinkage_exponent` off and at 0.78 (the fit to Ding et al.'s smooth wheel), and with ruts as
well: the energy per metre, the distance driven, each wheel's mean slip and sinkage over the
second half of the run and the deepest sinkage any wheel reached.

`python scripts/slip_sinkage.py` prints the markdown table docs/validation.md quotes (about 6 s
on a 2-core VM; tests/test_validation.py checks the page against it); `--json PATH` writes the
numbers.
"""

from __future__ import annotations

from typing import Any

from multipass import CASES, cli, measure

#: The slip-sinkage coefficient of the runs with it (docs/validation.md, "Slip-sinkage").
N1 = 0.78
#: (slip-sinkage, ruts) of each run.
VARIANTS = [(False, False), (True, False), (True, True)]


def table(rows: list[dict[str, Any]]) -> str:
    lines = [
        "| scenario (episodes) | controller | slip-sinkage | ruts | J/m | distance m "
        "| slip (front, middle, rear) | sinkage mm (front, middle, rear) | deepest mm |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['scenario']} ({r['episodes']}) | {r['controller']} "
            f"| {'on' if r['sinks'] else 'off'} | {'on' if r['ruts'] else 'off'} "
            f"| {r['energy_per_m']:.1f} | {r['distance_m']:.2f} "
            f"| {', '.join(f'{s:.3f}' for s in r['slip'])} "
            f"| {', '.join(f'{z:.1f}' for z in r['sinkage_mm'])} | {r['deepest_mm']:.1f} |"
        )
    return "\n".join(lines)


def rows() -> list[dict[str, Any]]:
    """Every case in every variant."""
    out = []
    for scenario, controller, seeds in CASES:
        for sinks, ruts in VARIANTS:
            overrides: dict[str, Any] = {"rover": {"ruts": ruts}}
            if sinks:
                overrides["terrain"] = {"soil": {"slip_sinkage_exponent": N1}}
            row: dict[str, Any] = {
                "scenario": scenario,
                "controller": controller,
                "sinks": sinks,
                "ruts": ruts,
            }
            row.update(measure(scenario, controller, seeds, overrides))
            out.append(row)
    return out


def main() -> None:
    cli(__doc__, rows, table)


if __name__ == "__main__":
    main()
