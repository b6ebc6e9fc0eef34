"""The largest rigid step the rover climbs: measured in the simulator at 200 m/h and at a
quasi-static 50 m/h, and predicted by the independent quasi-static force balance of
`scripts/rocker_bogie_statics.py`.

The measurement: the velocity PID (with ideal sensing) commanded to the speed drives the default
rover at a rigid step (a vertical face of rock, docs/physics.md "Rigid obstacles") 1.5 m ahead;
the step is climbed when the body has gone 3 m (every wheel on the top) within four times the
time that takes at the command plus 100 s, with the immobilisation window widened to 30 s at
200 m/h (and as much longer as the command is slower) so that a slow climb is not cut short. A
bisection on the height finds the largest step climbed, to 1 mm. Grounds: rock (an outcrop under
the whole run) with several friction coefficients, and the default lunar-nominal soil.

`make step-climb` runs it (about 40 s on a 2-core VM) and prints the table the README and
docs/validation.md quote; `--json` writes the numbers. Exit status 1 if a rock row's quasi-static
measurement and the prediction differ by more than 10% (the soil row is reported, not held to it:
docs/validation.md says why).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

import rocker_bogie_statics as statics
from bekker import baselines
from bekker.envs import resolve_scenario

STEP_AT_M = 1.5
GOAL_M = 3.0
TOLERANCE = 0.10
# (ground, μ) rows of the table.
CASES: list[tuple[str, float]] = [("rock", 0.4), ("rock", 0.6), ("rock", 0.8), ("soil", 0.6)]
QUASI_STATIC_M_H = 50.0


def terrain(height_m: float, ground: str, mu: float) -> dict[str, Any]:
    t: dict[str, Any] = {
        "profile": {
            "family": "step",
            "start_m": STEP_AT_M,
            "height_m": height_m,
            "face_angle_deg": 90.0,
            "rigid": True,
        },
        "rock": {"friction_coefficient": mu},
    }
    if ground == "rock":
        t["rock_patches"] = [{"x_start_m": -10.0, "x_end_m": STEP_AT_M}]
    return t


def climbs(height_m: float, ground: str, mu: float, speed_m_h: float = 200.0) -> bool:
    """Whether the velocity PID commanded to `speed_m_h` takes the rover over the step."""
    speed = speed_m_h / 3600.0
    _, metrics = baselines.rollout(
        "flat",
        "velocity_pid",
        seed=0,
        terrain=terrain(height_m, ground, mu),
        control={"commanded_speed_m_s": speed},
        episode={
            "time_limit_s": 4.0 * GOAL_M / speed + 100.0,
            "goal_distance_m": GOAL_M,
            "immobile_time_s": 30.0 * 200.0 / speed_m_h,
        },
    )
    return bool(metrics["end_reason"] == "goal")


def measured_largest_step(
    ground: str, mu: float, speed_m_h: float = 200.0, resolution_m: float = 0.001
) -> float:
    """The largest step climbed at `speed_m_h`, by bisection to `resolution_m`."""
    lo, hi = 0.0, 0.3  # 0 is flat ground; 0.3 m (a wheel diameter) is beyond any case here
    while hi - lo > resolution_m:
        mid = 0.5 * (lo + hi)
        if climbs(mid, ground, mu, speed_m_h):
            lo = mid
        else:
            hi = mid
    return lo


def predicted_largest_step(ground: str, mu: float) -> dict[str, Any]:
    rover_cfg = resolve_scenario("flat")["rover"]
    rover = statics.Rover.from_config(rover_cfg)
    surface = (
        statics.Traction("rock", mu=mu)
        if ground == "rock"
        else statics.Traction("soil", table=statics.soil_table("lunar-nominal", rover_cfg))
    )
    return statics.largest_step(rover, surface, mu)


def compare(cases: list[tuple[str, float]]) -> list[dict[str, Any]]:
    diameter = 2.0 * resolve_scenario("flat")["rover"]["wheel"]["radius_m"]
    rows = []
    for ground, mu in cases:
        fast = measured_largest_step(ground, mu, 200.0)
        slow = measured_largest_step(ground, mu, QUASI_STATIC_M_H)
        pred = predicted_largest_step(ground, mu)
        h = pred["largest_step_m"]
        rows.append(
            {
                "ground": ground,
                "mu": mu,
                "simulated_200_m_h_m": fast,
                "simulated_50_m_h_m": slow,
                "predicted_m": h,
                "limited_by": pred["limited_by"],
                "error_50_m_h": (slow - h) / h,
                "error_200_m_h": (fast - h) / h,
                "wheel_diameter_m": diameter,
            }
        )
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", type=Path, default=None, help="also write the rows here")
    args = ap.parse_args(argv)
    rows = compare(CASES)
    print(
        "| ground | rock μ | force balance (limiting wheel) | simulated, 50 m/h | difference | "
        "simulated, 200 m/h | difference |"
    )
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        d = r["wheel_diameter_m"]
        print(
            f"| {r['ground']} | {r['mu']} | {r['predicted_m'] * 100:.1f} cm = "
            f"{r['predicted_m'] / d:.2f} D ({r['limited_by']}) | "
            f"{r['simulated_50_m_h_m'] * 100:.1f} cm | {r['error_50_m_h'] * 100:+.0f}% | "
            f"{r['simulated_200_m_h_m'] * 100:.1f} cm = {r['simulated_200_m_h_m'] / d:.2f} D | "
            f"{r['error_200_m_h'] * 100:+.0f}% |"
        )
    if args.json:
        args.json.write_text(json.dumps(rows, indent=2) + "\n")
    bad = [r for r in rows if r["ground"] == "rock" and abs(r["error_50_m_h"]) > TOLERANCE]
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
