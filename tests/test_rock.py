"""Rigid obstacles from Python (docs/physics.md, "Rigid obstacles"): their config errors name the
field and change nothing, a wheel on rock reports its rock contact, the saved state of a rover on
rock continues bit for bit, the renderer draws rock, and the simulated step-climbing capability
agrees with the independent quasi-static force balance of scripts/rocker_bogie_statics.py."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import bekker
from bekker import RoverEnv, RoverVectorEnv, baselines

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "scripts"))

import rocker_bogie_statics as statics
import step_climb

STEP = {
    "profile": {
        "family": "step",
        "start_m": 1.5,
        "height_m": 0.06,
        "face_angle_deg": 90.0,
        "rigid": True,
    }
}


@pytest.mark.parametrize(
    ("terrain", "field"),
    [
        (
            {"profile": {"family": "step", "height_m": -0.05, "rigid": True}},
            "terrain.profile.height_m",
        ),
        ({"rock": {"friction_coefficient": 3.0}}, "terrain.rock.friction_coefficient"),
        ({"rock": {"stiffness_n_m": 1e9}}, "terrain.rock.stiffness_n_m"),
        ({"rock": {"grip": 1.0}}, "grip"),
        ({"rock_patches": [{"x_start_m": 2.0, "x_end_m": 1.0}]}, "terrain.rock_patches[0].x_end_m"),
        (
            {"profile": {"family": "rough", "rigid_rock_fraction": -0.5}},
            "terrain.profile.rigid_rock_fraction",
        ),
    ],
)
def test_a_bad_rock_field_is_a_config_error_naming_it(terrain: dict[str, Any], field: str) -> None:
    with pytest.raises(bekker.ConfigError, match=field.replace("[", r"\[").replace("]", r"\]")):
        RoverEnv("flat", terrain=terrain)


def test_a_bad_live_rock_field_is_refused_and_the_env_runs_on_unchanged() -> None:
    env = RoverVectorEnv("flat", num_envs=2, terrain=STEP)
    env.reset(seed=0)
    before = [env.get_state(i) for i in range(2)]
    with pytest.raises(bekker.ConfigError, match=r"terrain\.rock\.friction_coefficient"):
        env.set_attr("terrain.rock.friction_coefficient", -1.0)
    assert [env.get_state(i) for i in range(2)] == before
    # A good one applies at the next reset: the new friction is in the episode's scenario.
    env.set_attr("terrain.rock.friction_coefficient", 0.9)
    env.reset(seed=1)
    scenarios = env.call("episode_scenario")
    assert all(s["terrain"]["rock"]["friction_coefficient"] == 0.9 for s in scenarios)


def test_a_wheel_on_rock_reports_its_rock_contact_and_the_state_continues_bit_for_bit() -> None:
    # A rock outcrop under the whole run: every wheel carries its load on rock alone.
    env = RoverEnv("flat", terrain={"rock_patches": [{"x_start_m": -5.0, "x_end_m": 50.0}]})
    env.reset(seed=0)
    data = env._env().render_data()
    assert data["rock_contacts"] == [1, 1, 1]
    assert data["contacts"] == [1, 1, 1]
    # Pressed in by its share of the weight over the rock's stiffness (2e5 N/m): 0.16 mm.
    np.testing.assert_allclose(data["sinkage_m"], data["weight_n"] / 3 / 2e5, rtol=0.02)
    actions = np.random.default_rng(1).uniform(-1.0, 1.0, (60, 3))
    for a in actions[:20]:
        env.step(a)
    state = env.get_state()
    first = [env.step(a)[0].tobytes() for a in actions[20:]]
    env.set_state(state)
    again = [env.step(a)[0].tobytes() for a in actions[20:]]
    assert first == again


def test_the_renderer_draws_rock_in_its_own_colour() -> None:
    from bekker.render import ROCK_COLOUR, ROCK_SURFACE

    near = {"profile": {**STEP["profile"], "start_m": 0.9}}  # in the first frame
    env = RoverEnv("flat", terrain=near, render_mode="rgb_array")
    env.reset(seed=0)
    heights, soils = env._env().terrain_profile(0.4, 1.4, 101)
    assert (soils[:50] == 0).all()
    assert (soils[51:] == ROCK_SURFACE).all()
    np.testing.assert_allclose(heights[51:], 0.06)
    frame = env.render()
    assert frame is not None
    assert (frame.reshape(-1, 3) == np.array(ROCK_COLOUR, dtype=np.uint8)).all(axis=1).any()


def test_a_rigid_rough_terrain_runs_the_paper_controller_to_its_goal() -> None:
    # Half the rocks rigid: the SMC gets over the rough scenario's first 4 m.
    _, m = baselines.rollout(
        "rough",
        "smc",
        seed=5,
        terrain={"profile": {"family": "rough", "rigid_rock_fraction": 0.5, "rock_height_m": 0.04}},
        episode={"goal_distance_m": 4.0},
    )
    assert m["end_reason"] == "goal", m


def test_the_simulated_step_climb_agrees_with_the_quasi_static_force_balance() -> None:
    # On rock (μ = 0.6) at a quasi-static 50 m/h: scripts/step_climb.py's measurement against
    # scripts/rocker_bogie_statics.py's prediction (9.3 cm both, README "Rigid obstacles"); the
    # agreement the script checks for every row of its table is 10%.
    sim = step_climb.measured_largest_step("rock", 0.6, speed_m_h=50.0, resolution_m=0.002)
    pred = step_climb.predicted_largest_step("rock", 0.6)["largest_step_m"]
    assert abs(sim - pred) <= 0.10 * pred, (sim, pred)
    # The prediction's own sense: a higher friction climbs higher.
    rover = statics.Rover.from_config(statics.DEFAULT_ROVER)
    low = statics.largest_step(rover, statics.Traction("rock", mu=0.4), 0.4)["largest_step_m"]
    assert low < pred


def test_the_rock_s_friction_can_be_drawn_per_reset() -> None:
    # A field left out of the scenario's JSON at its default is still a dotted path: ranges,
    # get_attr and set_attr reach it.
    env = RoverVectorEnv(
        "flat",
        num_envs=2,
        terrain=STEP,
        randomization={"ranges": {"terrain.rock.friction_coefficient": [0.4, 0.8]}},
    )
    assert env.get_attr("terrain.rock.friction_coefficient") == (0.6, 0.6)
    drawn = set()
    for seed in (0, 10, 20):  # the sub-envs take seed, seed + 1
        env.reset(seed=seed)
        scenarios = env.call("episode_scenario")
        drawn |= {s["terrain"]["rock"]["friction_coefficient"] for s in scenarios}
    assert len(drawn) == 6
    assert all(0.4 <= mu <= 0.8 for mu in drawn)


def test_rigid_rocks_step_bit_for_bit_whatever_the_threads() -> None:
    # Determinism on rigid terrain: the rigid-rocks example (half the rocks rigid, the rock's
    # friction drawn per reset) in a vector env on one thread and on two, the same actions.
    scenario = str(Path(__file__).resolve().parents[1] / "examples/scenarios/rigid-rocks.json")
    actions = np.random.default_rng(3).uniform(-1.0, 1.0, (150, 8, 3))
    runs = []
    for threads in (1, 2):
        env = RoverVectorEnv(scenario, num_envs=8, num_threads=threads)
        obs, _ = env.reset(seed=11)
        trace = [obs.tobytes()]
        for a in actions:
            obs, reward, *_ = env.step(a)
            trace += [obs.tobytes(), reward.tobytes()]
        runs.append(trace)
    assert runs[0] == runs[1]
