"""The README's two frames, as PNGs in docs/: the SMC crossing the paper's ditch (the rear wheel
in it, 31 s) and the velocity-only PID on a 12° slope (40 s: the front wheel slips most, the rear
carries the most load, as the paper finds on its 8° slope).

    python scripts/render_frames.py
"""

from __future__ import annotations

import pathlib

import numpy as np
from PIL import Image

import bekker
from bekker import baselines

DOCS = pathlib.Path(__file__).resolve().parents[1] / "docs"


def frame_at(scenario: str, controller: str, seconds: float, **overrides: object) -> np.ndarray:
    env = bekker.RoverEnv(scenario, render_mode="rgb_array", width=800, height=400, **overrides)
    env.render_label = controller
    act = baselines.policy(env, controller)
    obs, _ = env.reset(seed=0)
    while env._env().render_data()["time_s"] < seconds - 1e-9:
        obs, *_ = env.step(act(obs))
    frame = env.render()
    assert frame is not None
    return frame


def main() -> None:
    shots = {
        "frame_ditch.png": frame_at("paper-ditch", "smc", 31.0),
        "frame_slope12.png": frame_at(
            "paper-slope", "velocity_pid", 40.0, terrain={"profile": {"angle_deg": 12.0}}
        ),
    }
    for name, frame in shots.items():
        Image.fromarray(frame).save(DOCS / name, optimize=True)
        print(f"wrote docs/{name}")


if __name__ == "__main__":
    main()
