"""``python -m bekker wheel-table``: the Wong–Reece wheel–soil table (sinkage, drawbar pull and
torque against slip for a wheel carrying a load, solved from the static single-wheel problem),
and the reference table of an independent integration beside ours."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from bekker import terramechanics as tm

__all__ = [
    "DEFAULT_WHEEL_LOAD_N",
    "REFERENCE_LOAD_N",
    "REFERENCE_RADIUS_M",
    "REFERENCE_ROWS",
    "REFERENCE_WIDTH_M",
    "reference_comparison",
    "wheel_table",
]

# The reference table (docs/simulator.md, “The wheel–soil model”): an independent Wong–Reece
# integration, theta2 = 0, paper soil with K = 0.018 m, a0 = 0.40, a1 = 0.15, wheel r = b = 0.1 m,
# W = 32 N.
# Rows: (slip, sinkage mm, DP N, torque N·m).
REFERENCE_RADIUS_M = REFERENCE_WIDTH_M = 0.1
REFERENCE_LOAD_N = 32.0
REFERENCE_ROWS: list[tuple[float, float, float, float]] = [
    (0.1, 14.92, -2.892, 0.555),
    (0.2, 14.96, -0.731, 0.774),
    (0.3, 15.03, 1.003, 0.952),
    (0.4, 15.13, 2.400, 1.098),
    (0.5, 15.25, 3.530, 1.219),
    (0.6, 15.40, 4.443, 1.319),
]

# The default rover: one side carries m0 = 60 kg on three wheels under lunar gravity.
DEFAULT_WHEEL_LOAD_N = 60.0 * 1.62 / 3.0


def wheel_table(
    *, radius_m: float, width_m: float, load_n: float, soil: str, slips: Sequence[float]
) -> str:
    """The wheel–soil table for one wheel and load, as aligned text."""
    sol = tm.solve_sinkage(load_n, np.asarray(slips), radius_m=radius_m, width_m=width_m, soil=soil)
    z, dp, torque, theta1 = (
        np.atleast_1d(f)
        for f in (sol.sinkage_m, sol.drawbar_pull_n, sol.soil_torque_nm, sol.entry_angle_rad)
    )
    lines = [
        f"wheel r = {radius_m} m, b = {width_m} m, load W = {load_n:.2f} N, soil {soil}",
        f"{'slip':>6} {'sinkage mm':>11} {'DP N':>9} {'torque N·m':>11} {'theta1 deg':>11}",
    ]
    for i, slip in enumerate(slips):
        lines.append(
            f"{slip:>6.2f} {z[i] * 1e3:>11.3f} {dp[i]:>9.3f} "
            f"{torque[i]:>11.3f} {np.degrees(theta1[i]):>11.2f}"
        )
    return "\n".join(lines)


def reference_comparison() -> str:
    """The reference table (an independent Wong–Reece integration) beside ours, with the relative
    deviations."""
    slips = np.array([row[0] for row in REFERENCE_ROWS])
    sol = tm.solve_sinkage(
        REFERENCE_LOAD_N, slips, radius_m=REFERENCE_RADIUS_M, width_m=REFERENCE_WIDTH_M
    )
    z, dp_ours, torque_ours = (
        np.atleast_1d(f) for f in (sol.sinkage_m, sol.drawbar_pull_n, sol.soil_torque_nm)
    )
    lines = [
        "Reference: an independent Wong–Reece integration (r = b = 0.1 m, W = 32 N, "
        "lunar-nominal): ours vs ref",
        f"{'slip':>6} {'z mm':>8} {'ref':>7} {'DP N':>8} {'ref':>7} {'T N·m':>7} {'ref':>6}"
        f" {'max dev':>8}",
    ]
    for i, (slip, z_mm, dp, torque) in enumerate(REFERENCE_ROWS):
        ours = (z[i] * 1e3, dp_ours[i], torque_ours[i])
        dev = max(abs(o / s - 1.0) for o, s in zip(ours, (z_mm, dp, torque), strict=True))
        lines.append(
            f"{slip:>6.2f} {ours[0]:>8.3f} {z_mm:>7.2f} {ours[1]:>8.3f} {dp:>7.3f} "
            f"{ours[2]:>7.3f} {torque:>6.3f} {dev:>7.3%}"
        )
    return "\n".join(lines)
