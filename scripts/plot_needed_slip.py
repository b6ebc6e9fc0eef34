"""The plot behind the reward's slip term (README, "Reward"): the slip the terrain needs against
the slip of peak tractive efficiency, for the default wheel on both soil presets.

    python scripts/plot_needed_slip.py docs/needed_slip.png

Left: one wheel's drawbar pull against slip at its static load (W₀ = 32.4 N on level ground),
beside the pull per wheel that holds the rover on a 0°, 4°, 8° and 12° slope; where they cross
is the needed slip. Its tractive efficiency DP·v/(T·ω) on the right axis peaks near 0.39 whatever
the slope. Right: the needed slip against the slope angle for both presets, and the slip of peak
efficiency. Computed from the static single-wheel problem (bekker.terramechanics), independently
of the env's tables.
"""

from __future__ import annotations

import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from bekker import terramechanics as tm

R = B = 0.15  # the default wheel, m
WEIGHT_N = 60.0 * 1.62  # one side of the default rover, N
SLIPS = np.linspace(-0.1, 0.95, 211)


def pull_and_efficiency(load_n: float, soil: str) -> tuple[np.ndarray, np.ndarray]:
    sol = tm.solve_sinkage(load_n, SLIPS, radius_m=R, width_m=B, soil=soil)
    dp, torque = sol.drawbar_pull_n, sol.soil_torque_nm
    # η = DP v/(T ω) = DP r (1 − λ)/T for a driving wheel.
    eff = np.where((SLIPS > 0) & (dp > 0), dp * R * (1 - SLIPS) / torque, np.nan)
    return dp, eff


def needed_slip(angle_deg: float, soil: str) -> float:
    """The common slip at which three wheels carrying W cos α / 3 each pull W sin α (NaN if none
    does)."""
    a = np.radians(angle_deg)
    dp, _ = pull_and_efficiency(WEIGHT_N * np.cos(a) / 3, soil)
    need = WEIGHT_N * np.sin(a) / 3
    above = np.flatnonzero(dp >= need)
    if above.size == 0:
        return float("nan")
    j = above[0]
    if j == 0:
        return float(SLIPS[0])
    return float(np.interp(need, dp[j - 1 : j + 1], SLIPS[j - 1 : j + 1]))


def main(path: str) -> None:
    fig, (left, right) = plt.subplots(1, 2, figsize=(13, 5), layout="constrained")
    dp, eff = pull_and_efficiency(WEIGHT_N / 3, "lunar-nominal")
    left.plot(SLIPS, dp, "k", label="drawbar pull of one wheel (lunar-nominal, W₀ = 32.4 N)")
    colors = ("tab:blue", "tab:green", "tab:orange", "tab:red")
    for angle, color in zip((0, 4, 8, 12), colors, strict=True):
        need = WEIGHT_N * np.sin(np.radians(angle)) / 3
        slip = needed_slip(angle, "lunar-nominal")
        left.axhline(need, color=color, lw=0.8, ls="--")
        left.plot([slip], [need], "o", color=color)
        left.annotate(
            f"{angle}°: λ_need = {slip:.2f}",
            (slip, need),
            textcoords="offset points",
            xytext=(8, -14),
            color=color,
        )
    left.set_xlabel("slip ratio λ")
    left.set_ylabel("drawbar pull per wheel, N (dashed: what each slope needs)")
    left.grid(alpha=0.3)
    twin = left.twinx()
    twin.plot(SLIPS, eff, color="tab:purple", lw=1.2, label="tractive efficiency")
    peak = SLIPS[np.nanargmax(eff)]
    twin.axvline(peak, color="tab:purple", lw=0.8, ls=":")
    twin.set_ylabel("tractive efficiency DP·v/(T·ω)", color="tab:purple")
    twin.set_ylim(0, 0.5)
    left.set_title(f"the pull a slope needs, and the efficiency peak at λ = {peak:.2f}")
    left.legend(loc="upper left", fontsize=8)

    angles = np.linspace(0, 16, 33)
    for soil, style in (("lunar-nominal", "-"), ("regolith-simulant", "--")):
        needs = [needed_slip(a, soil) for a in angles]
        right.plot(angles, needs, style, color="k", label=f"needed slip, {soil}")
        _, e = pull_and_efficiency(WEIGHT_N / 3, soil)
        right.axhline(SLIPS[np.nanargmax(e)], ls=style, color="tab:purple", lw=0.8)
    right.plot([], [], color="tab:purple", lw=0.8, label="slip of peak efficiency")
    right.set_xlabel("slope angle, °")
    right.set_ylabel("slip ratio")
    right.set_title("what the reward tolerates: the needed slip, not a fixed slip")
    right.grid(alpha=0.3)
    right.legend(fontsize=8)
    fig.savefig(path, dpi=110)
    print(f"wrote {path}")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "docs/needed_slip.png")
