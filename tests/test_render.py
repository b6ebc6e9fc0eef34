"""The renderer's frames show what they claim: the spokes turn when the wheels spin, the wheels
are drawn where the simulator has the axles, a soil patch has its own colour, the ground moves
under a moving rover; the vector env tiles its sub-envs, the human window opens (headless), and
the video command writes playable files."""

from __future__ import annotations

import os
import pathlib

import numpy as np
import pytest

import bekker
from bekker.render import SOIL_COLOURS, SideView


def _drive(env: bekker.RoverEnv, torque: float, steps: int) -> None:
    for _ in range(steps):
        env.step(np.full(3, torque))


def _view(env: bekker.RoverEnv) -> SideView:
    view: SideView = env._viewer.views[0]
    return view


def _wheel_box(env: bekker.RoverEnv, frame: np.ndarray, i: int) -> np.ndarray:
    """The square inside wheel i's rim (spokes and hub only), from the simulator's axle."""
    view = _view(env)
    c, r = view.to_pixels(*env._env().axle_positions()[i])
    half = int(0.6 * view.radius_m * view.scale)
    return frame[int(r) - half : int(r) + half, int(c) - half : int(c) + half]


def test_a_frame_has_the_configured_size_and_renders_in_both_modes() -> None:
    env = bekker.RoverEnv("paper-ditch", render_mode="rgb_array", width=480, height=240)
    env.reset(seed=0)
    frame = env.render()
    assert frame is not None
    assert frame.shape == (240, 480, 3)
    assert frame.dtype == np.uint8
    assert bekker.RoverEnv("flat")._viewer is None  # rendering off: nothing kept, nothing drawn


def test_the_spokes_turn_when_the_wheels_spin_and_stand_still_when_they_do_not() -> None:
    opts = {"sinkage_exaggeration": 1.0}
    env = bekker.RoverEnv("flat", render_mode="rgb_array", render_options=opts)
    env.reset(seed=0)
    _drive(env, 0.0, 5)  # settled, at rest
    still = [env.render() for _ in range(1)]
    _drive(env, 0.0, 1)
    again = env.render()
    assert still[0] is not None
    assert again is not None
    for i in range(3):
        assert np.array_equal(_wheel_box(env, still[0], i), _wheel_box(env, again, i))
    _drive(env, 1.0, 20)  # spinning up
    before = env.render()
    _drive(env, 1.0, 1)
    after = env.render()
    assert before is not None
    assert after is not None
    spins = env._env().render_data()["absolute_spin_rate_rad_s"]
    assert min(spins) > 0.05  # rad/s: at least 0.15° per 50 ms step
    for i in range(3):
        assert not np.array_equal(_wheel_box(env, before, i), _wheel_box(env, after, i))


def test_the_wheels_are_drawn_at_the_simulators_axles() -> None:
    env = bekker.RoverEnv(
        "paper-ditch", render_mode="rgb_array", render_options={"sinkage_exaggeration": 1.0}
    )
    env.reset(seed=0)
    _drive(env, 0.8, 62)  # the middle wheel going down into the ditch: three heights
    frame = env.render()
    assert frame is not None
    view = _view(env)
    hub = np.all(frame == (40, 40, 40), axis=-1)  # the hub's colour (and the spokes')
    rows, cols = np.nonzero(hub)
    for x, z in env._env().axle_positions():
        c, r = view.to_pixels(x, z)
        near = (np.abs(cols - c) < 0.3 * view.radius_m * view.scale) & (
            np.abs(rows - r) < 0.3 * view.radius_m * view.scale
        )
        assert near.sum() > 20, "no hub drawn at the axle"
        # The hub is a disc centred on the axle (the spokes around it are symmetric but one).
        assert abs(cols[near].mean() - c) < 2.5
        assert abs(rows[near].mean() - r) < 2.5


def test_a_soil_patch_changes_the_ground_colour() -> None:
    patch = {"x_start_m": 0.5, "x_end_m": 1.0, "soil": {"cohesion_pa": 50.0}}
    env = bekker.RoverEnv("flat", render_mode="rgb_array", terrain={"patches": [patch]})
    env.reset(seed=0)
    frame = env.render()
    assert frame is not None
    view = _view(env)
    row = int(view.to_pixels(0.0, 0.0)[1]) + 40  # under the surface, below the texture band
    inside = frame[row, int(view.to_pixels(0.75, 0.0)[0])]
    outside = frame[row, int(view.to_pixels(-0.5, 0.0)[0])]
    assert tuple(outside) == SOIL_COLOURS[0]
    assert tuple(inside) == SOIL_COLOURS[1]


def _ground_change(camera: str) -> float:
    """The share of the ground band's pixels (the ticks and the texture, in the columns no wheel
    covers in either frame) that change between two consecutive frames of a rover driving on
    flat ground."""
    env = bekker.RoverEnv("flat", render_mode="rgb_array", render_options={"camera": camera})
    env.reset(seed=0)
    _drive(env, 0.6, 40)
    frames, wheel_cols = [], []
    for _ in range(2):
        _drive(env, 0.6, 1)
        frames.append(env.render())
        wheel_cols += [_view(env).to_pixels(*a)[0] for a in env._env().axle_positions()]
    h, k = frames
    assert h is not None
    assert k is not None
    view = _view(env)
    cols = np.arange(h.shape[1])
    clear = np.all(
        np.abs(cols[:, None] - np.array(wheel_cols)) > 1.3 * view.radius_m * view.scale, axis=1
    )
    surface = int(view.to_pixels(0.0, 0.0)[1])
    band = slice(surface + 2, surface + 26)
    return float(np.any(h[band][:, clear] != k[band][:, clear], axis=-1).mean())


def test_consecutive_frames_differ_on_flat_ground_while_the_rover_moves() -> None:
    # The camera follows the rover, so the ground's ticks and texture move under it ...
    assert _ground_change("follow") > 0.02
    # ... and with the camera fixed the same pixels stay: what changed above was the ground.
    assert _ground_change("fixed") == 0.0


def test_the_vector_env_renders_a_grid_of_its_sub_envs() -> None:
    env = bekker.RoverVectorEnv("rough", 6, render_mode="rgb_array", width=960, height=480)
    env.reset(seed=0)
    for _ in range(10):
        env.step(np.full((6, 3), 0.5))
    frame = env.render()
    assert frame is not None
    assert frame.shape == (480, 960, 3)
    tiles = [
        frame[r * 240 : r * 240 + 239, c * 320 : c * 320 + 319] for r in (0, 1) for c in (0, 1, 2)
    ]
    assert len({t.tobytes() for t in tiles}) == 6, "each tile shows its own sub-env"


def test_human_mode_opens_a_window_headless() -> None:
    pytest.importorskip("pygame")
    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    env = bekker.RoverEnv("flat", render_mode="human", width=320, height=160)
    env.reset(seed=0)
    for _ in range(3):
        env.step(np.zeros(3))
    assert env.render() is None
    env.close()


@pytest.mark.parametrize("ext", [".mp4", ".gif"])
def test_the_video_command_writes_a_playable_file(tmp_path: pathlib.Path, ext: str) -> None:
    imageio = pytest.importorskip("imageio.v2")
    from bekker.__main__ import main

    out = tmp_path / f"ditch{ext}"
    assert main(["video", "--scenario", "paper-ditch", "--controller", "smc", "--out", str(out),
                 "--seconds", "1", "--width", "320", "--height", "160"]) == 0  # fmt: skip
    if ext == ".gif":
        frames = imageio.mimread(str(out))
        assert len(frames) == 21  # 20 steps of 50 ms and the last frame
        assert frames[0].shape[:2] == (160, 320)
    else:
        imageio_ffmpeg = pytest.importorskip("imageio_ffmpeg")
        frames, seconds = imageio_ffmpeg.count_frames_and_secs(str(out))
        assert frames == 21
        assert seconds == pytest.approx(21 / 20, abs=0.06)


def test_bad_render_arguments_are_input_errors() -> None:
    with pytest.raises(bekker.InputError, match="width"):
        bekker.RoverEnv("flat", render_mode="rgb_array", width=10)
    with pytest.raises(bekker.InputError, match="render options"):
        bekker.RoverEnv("flat", render_mode="rgb_array", render_options={"zoom": 2})
    with pytest.raises(bekker.InputError, match="render_mode"):
        bekker.RoverEnv("flat", render_mode="ansi")


def test_the_video_command_records_a_saved_policy(tmp_path: pathlib.Path) -> None:
    pytest.importorskip("imageio.v2")
    from bekker.__main__ import main

    # A linear policy giving 0.5 on every wheel whatever it sees (W = 0, b = 0.5).
    path = tmp_path / "constant.npz"
    bekker.NumpyPolicy([(np.zeros((3, 14)), np.full(3, 0.5))], np.zeros(14), np.ones(14)).save(path)
    out = tmp_path / "run.gif"
    assert main(["video", "--scenario", "flat", "--policy", str(path), "--out", str(out),
                 "--seconds", "0.5", "--width", "320", "--height", "160"]) == 0  # fmt: skip
    assert out.stat().st_size > 0
