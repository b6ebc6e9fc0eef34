"""The plot behind the README's note on the paper's controller at a rock (README, "The
benchmark"): one rough test episode that the SMC loses and full torque wins.

    python scripts/plot_stall.py docs/stall.png

traction-v1's rough task, test seed 2 000 000, run twice on the same terrain and soil: under the
privileged SMC and under the full 5 N·m on every wheel. Top: distance and the ground height under
the middle wheel. Middle: the three slips. Bottom: the three torques, and dashed the motor
envelope's limit at each wheel's spin rate, T_max (1 − ω/ω₀) (``rover.motor_torque_limit_nm``,
``rover.motor_no_load_speed_rad_s``). At the rock the SMC's wheels spin up together (equal slips
near 1, so its coordinating error is zero) and the envelope leaves them too little torque to
climb; full torque from the start meets the rock with momentum and climbs it.
"""

from __future__ import annotations

import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import bekker
from bekker import baselines, benchmark

SEED = 2_000_000  # the rough task's first test seed: the SMC stalls there
WHEELS = ("front", "middle", "rear")
COLORS = ("tab:blue", "tab:green", "tab:red")


def run(controller: str | None) -> dict[str, np.ndarray]:
    """One episode: the series from the env's infos and observations (``None``: full torque)."""
    task = next(t for t in benchmark.TRACTION_V1.tasks if t.name == "rough")
    env = bekker.RoverEnv(dict(task.scenario))
    obs, info = env.reset(seed=SEED)
    policy = baselines.policy(env, controller) if controller else None
    names = env.unwrapped.observation_names
    spin = [names.index(f"spin_rate_{w}") for w in WHEELS]
    native = env.unwrapped._env()
    rows: dict[str, list[np.ndarray]] = {
        k: [] for k in ("t", "x", "slip", "torque", "spin", "axle_x")
    }
    terminated = truncated = False
    while not (terminated or truncated):
        action = policy(obs) if policy else np.ones(3)
        obs, _, terminated, truncated, info = env.step(action)
        rows["t"].append(np.asarray(info["time_s"]))
        rows["x"].append(np.asarray(info["distance_m"]))
        rows["slip"].append(np.asarray(info["slips"]))
        rows["torque"].append(np.asarray(info["torques_nm"]))
        rows["spin"].append(np.asarray(obs)[spin])
        rows["axle_x"].append(np.asarray(native.axle_positions())[:, 0])
    out = {k: np.array(v) for k, v in rows.items()}
    rover = env.unwrapped.scenario["rover"]
    limit, w0 = rover["motor_torque_limit_nm"], rover["motor_no_load_speed_rad_s"]
    out["envelope"] = limit * np.clip(1.0 - out["spin"] / w0, 0.0, 1.0)
    xs = out["axle_x"].ravel().tolist()
    out["ground"] = np.asarray(native.terrain_heights(xs)).reshape(out["axle_x"].shape)
    out["reason"] = np.array(info["end_reason"])
    env.close()
    return out


def main(path: str) -> None:
    runs = {"SMC (privileged)": run("smc"), "full torque on every wheel": run(None)}
    fig, axes = plt.subplots(3, 2, figsize=(13, 8.5), sharex="col", layout="constrained")
    for col, (title, r) in enumerate(runs.items()):
        top, mid, bottom = axes[:, col]
        top.plot(r["t"], r["x"], "k", label="distance")
        top.set_ylabel("distance m")
        top.set_title(f"{title}: {r['reason']} at {r['x'][-1]:.2f} m, {r['t'][-1]:.0f} s")
        ground = top.twinx()
        ground.set_ylabel("ground height under each axle cm (thin)")
        for i, (w, c) in enumerate(zip(WHEELS, COLORS, strict=True)):
            ground.plot(r["t"], 100 * r["ground"][:, i], color=c, lw=0.6, alpha=0.7)
            mid.plot(r["t"], r["slip"][:, i], color=c, lw=1, label=f"{w} wheel")
            bottom.plot(r["t"], r["torque"][:, i], color=c, lw=1, label=f"{w} wheel")
            bottom.plot(r["t"], r["envelope"][:, i], color=c, lw=0.8, ls="--")
        mid.set_ylabel("slip ratio λ")
        mid.set_ylim(-0.2, 1.05)
        bottom.set_ylabel("torque N·m (dashed: envelope)")
        bottom.set_xlabel("time s")
        mid.legend(loc="lower right", fontsize=8)
    fig.suptitle(f"traction-v1 rough, test seed {SEED}: the same terrain under two policies")
    fig.savefig(path, dpi=90)
    print(f"wrote {path}")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "stall.png")
