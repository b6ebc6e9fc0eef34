"""The wheel-soil model against published single-wheel measurements (docs/validation.md).

Prints the page's tables, computed with `bekker.terramechanics` (the static single-wheel problem
at the converged quadrature):

1. Ding, Gao, Deng, Nagatani & Yoshida (2011), J. Terramechanics 48:27-45, the smooth wheel
   (r = 157.35 mm, b = 165 mm, no lugs) under 80 N: drawbar pull, torque and sinkage against slip.
   The paper gives them in a figure; the values are those digitised from it in the public
   datasets `roverdevkit` (data/validation/single_wheel_experiments.csv) and Hugging Face
   `PINNeAPPle-Labs/single-wheel-tests` (the paper's soil table was not found: the soil here is
   the `regolith-simulant` preset with the shear modulus K = 11 mm the dataset gives).
2. Ding, Gao, Deng & Tao (2010), J. Cent. South Univ. Technol. 17:129-135: "the sinkage with
   slip ratio of 0.6 is 3-7 times of the static sinkage" (abstract), for Ding et al.'s wheels
   (r 135 and 157.35 mm, b 110 and 165 mm) under 30, 80 and 150 N.

    python scripts/single_wheel_validation.py

tests/test_validation.py checks that docs/validation.md quotes these tables as printed.
"""

from __future__ import annotations

import sys
from typing import Any

import numpy as np

from bekker import terramechanics as tm

# Ding et al. 2011, smooth wheel, 80 N [digitised]: slip, DP (N), sinkage (mm), torque (N·m).
DING_2011_SMOOTH = [
    (0.0, -6.5, 5.0, 0.0),
    (0.1, 11.0, 5.5, 3.0),
    (0.2, 14.5, 7.5, 4.2),
    (0.3, 15.0, 10.0, 4.8),
    (0.4, 15.0, 12.5, 5.0),
    (0.6, 15.0, 17.5, 5.3),
]
DING_2011_WHEEL = {"radius_m": 0.15735, "width_m": 0.165}
DING_2011_LOAD_N = 80.0
DING_SOIL: dict[str, Any] = {"preset": "regolith-simulant", "shear_modulus_m": 0.011}
# Ding et al. 2010's range of z(0.6)/z(0).
DING_2010_RATIO = (3.0, 7.0)


def _err(pred: float, meas: float) -> str:
    return "–" if meas == 0.0 else f"{(pred - meas) / abs(meas) * 100:+.0f}%"


def ding_2011_table(soil: Any = DING_SOIL) -> list[str]:
    slips = np.array([row[0] for row in DING_2011_SMOOTH])
    sol = tm.solve_sinkage(
        DING_2011_LOAD_N,
        slips,
        soil=soil,
        quadrature_points=tm.CONVERGED_QUADRATURE_POINTS,
        **DING_2011_WHEEL,
    )
    lines = [
        "| slip | DP measured (N) | DP model | error | torque measured (N·m) | torque model | "
        "error | sinkage measured (mm) | sinkage model | error |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for k, (s, dp, z, t) in enumerate(DING_2011_SMOOTH):
        dp_m = float(sol.drawbar_pull_n[k])
        t_m = float(sol.soil_torque_nm[k])
        z_m = float(sol.sinkage_m[k]) * 1000.0
        lines.append(
            f"| {s:.1f} | {dp:.1f} | {dp_m:.1f} | {_err(dp_m, dp)} | {t:.1f} | {t_m:.1f} | "
            f"{_err(t_m, t)} | {z:.1f} | {z_m:.1f} | {_err(z_m, z)} |"
        )
    return lines


def ding_2010_table(soil: Any = "lunar-nominal") -> list[str]:
    """z(0.6)/z(0) over Ding et al.'s wheels and loads, on `soil`."""
    lines = ["| r (mm) | b (mm) | 30 N | 80 N | 150 N |", "|---|---|---|---|---|"]
    for r in (0.135, 0.15735):
        for b in (0.110, 0.165):
            ratios = []
            for w in (30.0, 80.0, 150.0):
                z = tm.solve_sinkage(
                    w,
                    np.array([0.0, 0.6]),
                    radius_m=r,
                    width_m=b,
                    soil=soil,
                    quadrature_points=tm.CONVERGED_QUADRATURE_POINTS,
                ).sinkage_m
                ratios.append(float(z[1] / z[0]))
            lines.append(
                f"| {r * 1000:.2f} | {b * 1000:.0f} | "
                + " | ".join(f"{x:.2f}" for x in ratios)
                + " |"
            )
    return lines


def _sinkage_at_exponent(
    load_n: float, slip: float, n: float, soil: Any, wheel: dict[str, float]
) -> float:
    spec = {"preset": soil} if isinstance(soil, str) else dict(soil)
    spec["sinkage_exponent"] = n
    sol = tm.solve_sinkage(
        load_n, slip, soil=spec, quadrature_points=tm.CONVERGED_QUADRATURE_POINTS, **wheel
    )
    return float(sol.sinkage_m)


def slip_sinkage_fit(
    soil: Any = "lunar-nominal",
    wheel: dict[str, float] | None = None,
    load_n: float = 32.4,
) -> tuple[float, list[str]]:
    """Ding et al.'s slip-dependent exponent n(λ) = n + n₁|λ| evaluated as the static model at
    the slip's exponent, n₁ fitted so that z(0.6)/z(0) is the smooth wheel's 3.5; and the table of
    the sinkage ratio against slip, model and measurement (the default wheel and its static load
    on `soil` unless given)."""
    from scipy.optimize import brentq  # type: ignore[import-untyped]

    wheel = wheel or {"radius_m": 0.15, "width_m": 0.15}
    n0 = tm.soil_parameters(soil)["sinkage_exponent"]
    z0 = _sinkage_at_exponent(load_n, 0.0, n0, soil, wheel)
    measured = [row[2] / DING_2011_SMOOTH[0][2] for row in DING_2011_SMOOTH]

    def ratio(slip: float, n1: float) -> float:
        return _sinkage_at_exponent(load_n, slip, n0 + n1 * abs(slip), soil, wheel) / z0

    n1 = float(brentq(lambda x: ratio(0.6, x) - measured[-1], 0.0, 2.0 - n0, xtol=1e-6))
    lines = [
        "| slip | z/z(0) measured | z/z(0) plain model | error | with n₁ = "
        + f"{n1:.2f} | error |",
        "|---|---|---|---|---|---|",
    ]
    for (s, _, _, _), m in zip(DING_2011_SMOOTH, measured, strict=True):
        plain = _sinkage_at_exponent(load_n, s, n0, soil, wheel) / z0
        fitted = ratio(s, n1)
        lines.append(
            f"| {s:.1f} | {m:.2f} | {plain:.2f} | {_err(plain, m)} | {fitted:.2f} | "
            f"{_err(fitted, m)} |"
        )
    return n1, lines


def tables() -> dict[str, list[str]]:
    return {
        "ding-2011": ding_2011_table(),
        "ding-2010-lunar-nominal": ding_2010_table("lunar-nominal"),
        "ding-2010-regolith-simulant": ding_2010_table("regolith-simulant"),
        "slip-sinkage-fit": slip_sinkage_fit()[1],
    }


def main() -> int:
    for name, lines in tables().items():
        print(f"<!-- {name} -->")
        print("\n".join(lines))
        print()
    return 0


if __name__ == "__main__":
    sys.exit(main())
