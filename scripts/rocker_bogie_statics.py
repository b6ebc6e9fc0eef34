"""The largest rigid step a planar rocker-bogie climbs, by a quasi-static force balance.

An independent prediction for the simulator's step-climbing capability (`scripts/step_climb.py`
compares the two): it shares no code with the simulator's dynamics. It takes the rover's
geometry and masses as numbers (docs/physics.md, "The rocker-bogie half-rover") and, for wheels
on soil, a traction table of the soil model at stall (`--soil`, from `bekker.terramechanics`,
the single-wheel Wong-Reece solution, which is the soil's property and not the rover's).

The model (the rigid-wheel rocker-bogie statics of e.g. Thueer & Siegwart, "Mobility evaluation
of wheeled all-terrain robots", Robotics and Autonomous Systems 58 (2010)):

- One side of the rover, side view: the main body with the rocker (the front axle on it), the
  bogie on a free pivot (the middle and rear axles on it), masses at their centres and at the
  axles. No inertia: the climb is slow (200 m/h) and quasi-static.
- The step is a rigid ledge of height h with a vertical face at x = 0. One wheel j at a time
  climbs it; the wheels ahead of j stand on its top, on rock; the wheels behind on the ground,
  of soil or rock. Wheel j touches the face's top corner E alone: the climb is checked at the
  moment its ground contact unloads (its bottom still on the ground, sunk by the soil's sinkage)
  and at points of its roll round the corner up to the top, and the hardest one counts.
- Contact forces: a normal N and a tangential F. On rock |F| ≤ μ N and |F| ≤ T_s / r (the
  motor's stall torque over the radius), with the soil-free torque r F on the wheel. On soil
  F ≤ DP_max(N), the drawbar pull of the single-wheel model at the slip where its torque
  reaches T_s (or at slip 1), with the torque T = ρ F at the same point (ρ = T/DP there).
- Equilibrium: the whole rover's two forces and its moment about the rocker pivot, and the
  bogie's (with its two wheels) moment about its pivot. Four equations, six force unknowns; the
  wheels share the traction as well as they can. A linear programme finds the largest common
  margin s (every |F_i| ≤ its limit − s N̄, N̄ a third of the weight): the rover climbs where
  s ≥ 0. The soil's limits depend on the loads, so the programme is solved again at the loads it
  found until they settle.

Run it: `python scripts/rocker_bogie_statics.py` (the default rover on lunar-nominal soil,
μ = 0.6), `--ground rock --mu 0.8`, `--json` for the numbers.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.optimize import linprog  # type: ignore[import-untyped]

# The parts of bekker's default rover this needs (bekker.resolve_scenario("flat")["rover"]).
DEFAULT_ROVER: dict[str, Any] = {
    "gravity_m_s2": 1.62,
    "wheel": {"radius_m": 0.15, "width_m": 0.15},
    "wheel_mass_kg": 4.0,
    "body_mass_kg": 40.0,
    "body_com_x_m": 0.0,
    "body_com_height_m": 0.5,
    "rocker_mass_kg": 4.0,
    "bogie_mass_kg": 4.0,
    "front_axle_x_m": 0.5,
    "middle_axle_x_m": 0.0,
    "rear_axle_x_m": -0.5,
    "rocker_pivot_height_m": 0.45,
    "bogie_pivot_height_m": 0.3,
    "motor_torque_limit_nm": 5.0,
}


def rot(angle: float, p: np.ndarray) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([c * p[0] - s * p[1], s * p[0] + c * p[1]])


def cross(a: np.ndarray, b: np.ndarray) -> float:
    return float(a[0] * b[1] - a[1] * b[0])


@dataclass
class Rover:
    """The geometry of docs/physics.md: the rocker frame at the rocker pivot P (level when the
    pitch θ is 0), the bogie frame at the bogie pivot, turned a further β."""

    r: float
    g: float
    m_wheel: float
    m_main: float
    m_bogie: float
    main_com: np.ndarray  # rocker frame
    front: np.ndarray  # rocker frame
    bogie_pivot: np.ndarray  # rocker frame
    middle: np.ndarray  # bogie frame
    rear: np.ndarray  # bogie frame
    stall_nm: float

    @classmethod
    def from_config(cls, c: dict[str, Any]) -> Rover:
        r = c["wheel"]["radius_m"]
        hp, hb = c["rocker_pivot_height_m"], c["bogie_pivot_height_m"]
        body = np.array([c["body_com_x_m"], c["body_com_height_m"] - hp])
        front = np.array([c["front_axle_x_m"], r - hp])
        rocker = 0.5 * front  # the rocker's mass midway between its pivot and the front axle
        m_main = c["body_mass_kg"] + c["rocker_mass_kg"]
        main_com = (c["body_mass_kg"] * body + c["rocker_mass_kg"] * rocker) / m_main
        xb = 0.5 * (c["middle_axle_x_m"] + c["rear_axle_x_m"])
        return cls(
            r=r,
            g=c["gravity_m_s2"],
            m_wheel=c["wheel_mass_kg"],
            m_main=m_main,
            m_bogie=c["bogie_mass_kg"],
            main_com=main_com,
            front=front,
            bogie_pivot=np.array([xb, hb - hp]),
            middle=np.array([c["middle_axle_x_m"] - xb, r - hb]),
            rear=np.array([c["rear_axle_x_m"] - xb, r - hb]),
            stall_nm=c["motor_torque_limit_nm"],
        )

    def points(self, q: np.ndarray) -> dict[str, np.ndarray]:
        """World positions at q = (x_P, z_P, θ, β)."""
        p, th, be = q[:2], q[2], q[3]
        pivot = p + rot(th, self.bogie_pivot)
        return {
            "P": p,
            "main_com": p + rot(th, self.main_com),
            "B": pivot,
            "axles": np.array(
                [
                    p + rot(th, self.front),
                    pivot + rot(th + be, self.middle),
                    pivot + rot(th + be, self.rear),
                ]
            ),
        }


# A soil's stall table: loads W, and DP, T and sinkage at stall, one row per load.
Table = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]


@dataclass
class Traction:
    """A wheel's traction limit on one surface at load N: F ≤ coef(N) N, torque ρ(N) F."""

    kind: str  # "rock" or "soil"
    mu: float = 0.0
    table: Table | None = None  # W, DP, T and z at stall

    def limit(self, load: float, rover: Rover) -> tuple[float, float, float]:
        """(largest |F|, torque per unit F, sinkage) at `load`."""
        if self.kind == "rock":
            return min(self.mu * load, rover.stall_nm / rover.r), rover.r, 0.0
        assert self.table is not None
        w, dp, t, z = self.table
        load = float(np.clip(load, w[0], w[-1]))
        dp_at = float(np.interp(load, w, dp))
        return (
            max(dp_at, 0.0),
            float(np.interp(load, w, t / np.maximum(dp, 1e-9))),
            float(np.interp(load, w, z)),
        )


def soil_table(soil: str | dict[str, Any], rover_cfg: dict[str, Any]) -> Table:
    """DP, T and sinkage at stall over a grid of loads: at each load the slip where the soil
    torque reaches the motor's stall torque, or slip 1 if it never does (bekker.terramechanics,
    the single-wheel Wong-Reece solution)."""
    from bekker import terramechanics as tm

    r, b = rover_cfg["wheel"]["radius_m"], rover_cfg["wheel"]["width_m"]
    stall = rover_cfg["motor_torque_limit_nm"]
    loads = np.linspace(2.0, 90.0, 45)
    slips = np.linspace(0.0, 1.0, 201)
    sol = tm.solve_sinkage(
        loads[:, None],
        slips[None, :],
        radius_m=r,
        width_m=b,
        soil=soil,
        quadrature_points=tm.CONVERGED_QUADRATURE_POINTS,
        on_error="nan",
    )
    dp, tq, z = (np.asarray(a) for a in (sol.drawbar_pull_n, sol.soil_torque_nm, sol.sinkage_m))
    out: tuple[list[float], ...] = ([], [], [], [])
    for i, w in enumerate(loads):
        ok = np.isfinite(dp[i]) & (tq[i] <= stall)
        if not ok.any():
            continue
        k = int(np.flatnonzero(ok)[-1])  # the highest slip the motor can hold
        for col, v in zip(out, (w, dp[i, k], tq[i, k], z[i, k]), strict=True):
            col.append(float(v))
    return (np.array(out[0]), np.array(out[1]), np.array(out[2]), np.array(out[3]))


def pose_for(rover: Rover, axle_j: np.ndarray, j: int, heights: list[float]) -> np.ndarray:
    """The pose with wheel j's axle at `axle_j` and every other axle at its height (Newton)."""
    q = np.array([axle_j[0] - rover.points(np.zeros(4))["axles"][j][0], heights[1] + 0.3, 0.0, 0.0])
    for _ in range(60):

        def residual(q: np.ndarray) -> np.ndarray:
            a = rover.points(q)["axles"]
            res = [a[j][0] - axle_j[0], a[j][1] - axle_j[1]]
            res += [a[i][1] - heights[i] for i in range(3) if i != j]
            return np.array(res)

        f = residual(q)
        if np.max(np.abs(f)) < 1e-12:
            break
        jac = np.empty((4, 4))
        for k in range(4):
            dq = np.zeros(4)
            dq[k] = 1e-7
            jac[:, k] = (residual(q + dq) - f) / 1e-7
        q = q - np.linalg.solve(jac, f)
    return q


def traction_margin(
    rover: Rover,
    q: np.ndarray,
    j: int,
    corner: np.ndarray,
    surfaces: list[Traction],
    mu_rock: float,
    loads: np.ndarray,
) -> tuple[float, np.ndarray]:
    """The largest common traction margin s at pose q with wheel j on the corner (the LP of the
    module docs: every |F_i| ≤ its limit − s N̄, N̄ a third of the weight), the soil's limits taken
    at `loads`; and the loads found. The rover holds (and, at s > 0, climbs) where s ≥ 0."""
    pts = rover.points(q)
    axles = pts["axles"]
    nominal = rover.g * (rover.m_main + rover.m_bogie + 3 * rover.m_wheel) / 3.0
    motor = rover.stall_nm / rover.r
    # Per wheel: normal, tangent, moment arm of F on the wheel, and the friction law: a
    # coefficient on its own N (rock, the corner) or on the load's soil limit.
    normals, tangents, arms, coefs = [], [], [], []
    for i in range(3):
        if i == j:
            n = (axles[i] - corner) / np.linalg.norm(axles[i] - corner)
            normals.append(n)
            tangents.append(np.array([n[1], -n[0]]))
            arms.append(rover.r)
            coefs.append(mu_rock)
        elif surfaces[i].kind == "rock":
            normals.append(np.array([0.0, 1.0]))
            tangents.append(np.array([1.0, 0.0]))
            arms.append(rover.r)
            coefs.append(surfaces[i].mu)
        else:
            cap, rho, _ = surfaces[i].limit(loads[i], rover)
            normals.append(np.array([0.0, 1.0]))
            tangents.append(np.array([1.0, 0.0]))
            arms.append(rho)
            coefs.append(cap / max(loads[i], 1e-9))  # DP_max / W at the load
    # Unknowns x = (N0, N1, N2, F0, F1, F2, s). Each contact acts on its axle as N n + F t, with
    # the moment arm·F on the wheel (counter-clockwise for a forward F: the soil torque, or r F
    # at a rim point on rock).
    g = rover.g
    weights = [
        (pts["main_com"], rover.m_main),
        (pts["B"], rover.m_bogie),
        *((axles[i], rover.m_wheel) for i in range(3)),
    ]
    a_eq = np.zeros((4, 7))
    b_eq = np.zeros(4)
    for i in range(3):
        for col, direction in ((i, normals[i]), (3 + i, tangents[i])):
            a_eq[0, col] += direction[0]
            a_eq[1, col] += direction[1]
            a_eq[2, col] += cross(axles[i] - pts["P"], direction)
            if i > 0:
                a_eq[3, col] += cross(axles[i] - pts["B"], direction)
        a_eq[2, 3 + i] += arms[i]
        if i > 0:
            a_eq[3, 3 + i] += arms[i]
    total = sum(m for _, m in weights)
    b_eq[1] = total * g
    b_eq[2] = -sum(cross(p - pts["P"], np.array([0.0, -m * g])) for p, m in weights)
    bogie_side = [(pts["B"], rover.m_bogie), (axles[1], rover.m_wheel), (axles[2], rover.m_wheel)]
    b_eq[3] = -sum(cross(p - pts["B"], np.array([0.0, -m * g])) for p, m in bogie_side)
    a_ub, b_ub = [], []
    for i in range(3):
        for sign in (1.0, -1.0):
            friction = np.zeros(7)  # ±F − coef N + s N̄ ≤ 0
            friction[3 + i] = sign
            friction[i] = -coefs[i]
            friction[6] = nominal
            a_ub.append(friction)
            b_ub.append(0.0)
            if i == j or surfaces[i].kind == "rock":  # the motor on rock: ±F + s N̄ ≤ T_s / r
                limit = np.zeros(7)
                limit[3 + i] = sign
                limit[6] = nominal
                a_ub.append(limit)
                b_ub.append(motor)
    c = np.zeros(7)
    c[6] = -1.0  # maximise s
    bounds = [(0, None)] * 3 + [(None, None)] * 3 + [(-10.0, 10.0)]
    res = linprog(
        c,
        A_ub=np.array(a_ub),
        b_ub=np.array(b_ub),
        A_eq=a_eq,
        b_eq=b_eq,
        bounds=bounds,
        method="highs",
    )
    if not res.success:
        return -math.inf, loads
    return float(res.x[6]), res.x[:3]


def climb_margin(
    rover: Rover, h: float, j: int, ground: Traction, mu_rock: float, positions: int = 12
) -> float:
    """The smallest traction margin over wheel j's roll from lift-off round the corner of an h
    step (wheels ahead on the rock top, behind on `ground`)."""
    r = rover.r
    rock = Traction("rock", mu=mu_rock)
    surfaces = [rock if i < j else ground for i in range(3)]
    nominal = rover.g * (rover.m_main + rover.m_bogie + 3 * rover.m_wheel) / 3.0
    loads = np.full(3, nominal)
    sink = [s.limit(nominal, rover)[2] for s in surfaces]
    sink_j = ground.limit(nominal, rover)[2]
    rise = h + sink_j  # the corner's height above wheel j's lowest point at lift-off
    if rise >= r:
        return -math.inf
    corner = np.array([0.0, h])
    # Angle of the axle round the corner from the vertical: lift-off, then up to the top.
    start = math.acos((r - rise) / r)
    worst = math.inf
    for k in range(positions):
        phi = start * (1.0 - k / positions)
        axle_j = corner + r * np.array([-math.sin(phi), math.cos(phi)])
        heights = [(h if i < j else 0.0) + r - sink[i] for i in range(3)]
        heights[j] = axle_j[1]
        q = pose_for(rover, axle_j, j, heights)
        margin = -math.inf
        for _ in range(8):  # settle the soil limits at the loads found
            margin, found = traction_margin(rover, q, j, corner, surfaces, mu_rock, loads)
            if not math.isfinite(margin) or np.allclose(found, loads, rtol=1e-4):
                break
            loads = np.maximum(found, 1.0)
        worst = min(worst, margin)
    return worst


def largest_step(rover: Rover, ground: Traction, mu_rock: float) -> dict[str, Any]:
    """The largest step each wheel climbs (bisection on where the margin s crosses 0) and the
    rover's (their minimum)."""
    per_wheel = []
    for j in range(3):
        lo, hi = 0.0, rover.r * 0.999
        for _ in range(40):
            mid = 0.5 * (lo + hi)
            if climb_margin(rover, mid, j, ground, mu_rock) >= 0.0:
                lo = mid
            else:
                hi = mid
        per_wheel.append(lo)
    return {
        "per_wheel_m": per_wheel,
        "largest_step_m": min(per_wheel),
        "limited_by": ["front", "middle", "rear"][int(np.argmin(per_wheel))],
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ground", choices=["soil", "rock"], default="soil")
    ap.add_argument(
        "--soil", default="lunar-nominal", help="a bekker soil preset (for --ground soil)"
    )
    ap.add_argument("--mu", type=float, default=0.6, help="wheel-rock friction coefficient")
    ap.add_argument(
        "--rover", default=None, help="a JSON file of rover config fields (default: bekker's)"
    )
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    cfg = dict(DEFAULT_ROVER)
    if args.rover:
        with open(args.rover) as f:
            cfg.update(json.load(f))
    rover = Rover.from_config(cfg)
    ground = (
        Traction("rock", mu=args.mu)
        if args.ground == "rock"
        else Traction("soil", table=soil_table(args.soil, cfg))
    )
    out = largest_step(rover, ground, args.mu)
    if args.json:
        print(json.dumps(out))
    else:
        d = 2 * rover.r
        h = out["largest_step_m"]
        per_wheel = [round(x * 100, 1) for x in out["per_wheel_m"]]
        print(
            f"ground {args.ground}, μ = {args.mu}: largest step {h * 100:.1f} cm "
            f"({h / d:.2f} wheel diameters), limited by the {out['limited_by']} wheel; "
            f"per wheel {per_wheel} cm"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
