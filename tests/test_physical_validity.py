"""Issue 14: every accepted config is physically valid. The findings' Python reproducers (2, 3, 4,
5, 6, 8), each now refused with a ConfigError naming its field, or running; and a fixed-budget
run of the 0.1–10× scan (scripts/scan_physical_validity.py)."""

from __future__ import annotations

import importlib.util
import math
import pathlib
import sys

import numpy as np
import pytest

import bekker

ROOT = pathlib.Path(__file__).resolve().parent.parent


def _refused(field: str, scenario: str, **overrides: object) -> str:
    with pytest.raises(bekker.ConfigError) as info:
        bekker.RoverEnv(scenario, **overrides)
    message = str(info.value)
    assert f"`{field}`" in message, message
    return message


@pytest.mark.parametrize("angle", [20, 30, 45, 60, -20, -60])
def test_documented_slopes_place_the_rover(angle: float) -> None:
    # Finding 2: above ~15.6° the placement was a "singular placement" InputError on `x0`. On a
    # uniform incline the three axles lie on one line, so the rover rests pitched by the angle.
    env = bekker.RoverEnv("paper-slope", terrain={"profile": {"angle_deg": angle}})
    obs, _ = env.reset(seed=0)
    pitch = float(obs[env.observation_names.index("pitch")])
    # The observation clips the pitch to its box, ±45°.
    want = math.radians(max(-45.0, min(45.0, angle)))
    assert pitch == pytest.approx(want, abs=1e-5)
    env.close()


def test_a_large_physics_step_is_refused_not_reported_as_a_tip_over() -> None:
    # Finding 3: at 50 ms, torques reversed every step drove the rover over ("tip-over"); the
    # step is now bounded (10 ms), and a divergence is a SimulationError (the Rust test
    # `a_non_physical_state_is_diverged_never_an_ending` steps the rover at 50 ms directly).
    message = _refused(
        "control.physics_dt_s", "rough", control={"physics_dt_s": 0.05, "substeps": 1}
    )
    assert "0.01]" in message, message


@pytest.mark.parametrize(
    ("overrides", "field"),
    [
        ({"control": {"commanded_speed_m_s": 5e-324}}, "control.commanded_speed_m_s"),
        ({"control": {"commanded_speed_m_s": 1e-6}}, "control.commanded_speed_m_s"),
        ({"rover": {"motor_torque_limit_nm": 5e-324}}, "rover.motor_torque_limit_nm"),
    ],
)
def test_degenerate_speeds_and_torques_are_refused(overrides: dict, field: str) -> None:
    # Finding 4: these gave rewards of −inf, −1e4 per step and NaN.
    _refused(field, "flat", **overrides)


def test_rewards_stay_bounded_at_the_slowest_accepted_speed() -> None:
    # The reward scale bound (scenario.MAX_REWARD_SCALE = 1000): per-step terms stay below it.
    env = bekker.RoverEnv("flat", control={"commanded_speed_m_s": 0.01})
    env.reset(seed=0)
    for _ in range(200):
        _, reward, terminated, truncated, info = env.step(np.ones(3, dtype=np.float32))
        per_step = reward - info["reward_arrival"] - info["reward_failure"]
        assert math.isfinite(per_step)
        assert abs(per_step) <= 1000.0
        if terminated or truncated:
            break
    env.close()


def test_the_rough_terrain_sample_count_is_bounded() -> None:
    # Finding 5: 1e6 m at 0.1 mm would be 1e10 samples; at most 2²⁰ are accepted.
    message = _refused(
        "terrain.profile.length_m",
        "rough",
        terrain={"resolution_m": 1e-4, "profile": {"length_m": 1e6}},
    )
    assert "1048576" in message, message


@pytest.mark.parametrize(
    ("overrides", "field"),
    [
        ({"rover": {"wheel_spin_inertia_kg_m2": 5e-5}}, "rover.wheel_spin_inertia_kg_m2"),
        ({"terrain": {"soil": {"cohesion_pa": 1e6}}}, "terrain.soil.cohesion_pa"),
        ({"terrain": {"soil": {"k_c": 1e300}}}, "terrain.soil.k_c"),
        ({"terrain": {"soil": {"k_phi": 1e300}}}, "terrain.soil.k_phi"),
    ],
)
def test_configs_that_diverged_are_refused(overrides: dict, field: str) -> None:
    # Finding 6: the spin inertia diverged at step 10 under full torque, the cohesion in 1.15 s.
    message = _refused(field, "flat", **overrides)
    if field == "rover.wheel_spin_inertia_kg_m2":
        assert "control.physics_dt_s" in message, message


def test_a_randomisation_box_that_fails_inside_is_refused_at_construction() -> None:
    # Finding 8: in front of a 1 m vertical step the rover is placed at −0.64 m and −0.49 m but
    # not in between (measured, 93% of the box); only the ends used to be checked.
    message = _refused(
        "randomization.ranges",
        "flat",
        terrain={"profile": {"family": "step", "start_m": 0, "height_m": 1, "face_angle_deg": 90}},
        randomization={"ranges": {"start_x_m": [-0.64, -0.49]}},
    )
    assert "draws from inside the ranges" in message, message
    # The ditch box is refused too (its upper end has a negative bottom width).
    _refused(
        "randomization.ranges",
        "paper-ditch",
        randomization={
            "ranges": {
                "terrain.profile.depth_m": [1e-6, 100],
                "terrain.profile.top_width_m": [1.2e-4, 0.01],
            }
        },
    )


def test_configs_scaled_around_the_defaults_are_refused_or_run() -> None:
    # Finding 6's scan at a fixed budget (≈ 10 s): 600 configs with 3 fields scaled 0.1–10×,
    # 300 steps at full and at alternating torque; about a quarter are refused. The full scan
    # (2054 configs, 400 steps) is `python scripts/scan_physical_validity.py`.
    spec = importlib.util.spec_from_file_location(
        "scan", ROOT / "scripts" / "scan_physical_validity.py"
    )
    assert spec is not None
    assert spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up while it loads
    spec.loader.exec_module(module)
    result = module.scan(configs=600, steps=300, fields=3)
    assert result.configs == 600
    assert result.ran > 300, (result.refused, result.ran)
    assert not result.failures, "\n".join(result.failures)
