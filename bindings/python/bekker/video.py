"""Videos of runs: ``python -m bekker video`` records a baseline controller or a saved policy
driving a scenario, through the side-view renderer (:mod:`bekker.render`), to MP4 (imageio's
ffmpeg plugin, whose ``imageio-ffmpeg`` wheel ships the ffmpeg binary) or GIF.

    python -m bekker video --scenario paper-ditch --controller smc --out ditch.mp4
    python -m bekker video --scenario paper-slope --policy results/train/run/policy.npz --out s.gif
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
import numpy.typing as npt

from bekker.envs import RoverEnv
from bekker.errors import InputError

__all__ = ["record"]


def _writer(path: str, fps: float) -> Any:
    """An imageio writer for ``path`` (.mp4 through ffmpeg, .gif through Pillow)."""
    try:
        import imageio.v2 as imageio
    except ImportError:
        raise InputError("videos need imageio: pip install 'bekker[video]'") from None
    ext = os.path.splitext(path)[1].lower()
    if ext == ".mp4":
        try:
            import imageio_ffmpeg  # type: ignore[import-untyped]  # noqa: F401  (its binary)
        except ImportError:
            raise InputError("MP4 needs imageio-ffmpeg: pip install 'bekker[video]'") from None
        return imageio.get_writer(
            path, fps=fps, codec="libx264", quality=7, macro_block_size=16, ffmpeg_log_level="error"
        )
    if ext == ".gif":
        return imageio.get_writer(path, mode="I", duration=1000.0 / fps, loop=0)
    raise InputError(f"the video's file must end in .mp4 or .gif, got {path!r}")


def record(
    out: str | os.PathLike[str],
    scenario: str | Mapping[str, Any] = "paper-ditch",
    *,
    controller: str | Mapping[str, Any] | None = None,
    policy: str | os.PathLike[str] | None = None,
    seed: int = 0,
    seconds: float | None = None,
    every: int = 1,
    speed: float = 1.0,
    width: int = 640,
    height: int = 320,
    render_options: Mapping[str, Any] | None = None,
    on_frame: Callable[[int, npt.NDArray[np.uint8]], None] | None = None,
    **overrides: Any,
) -> dict[str, Any]:
    """Runs one episode of ``controller`` (a baseline's name or config; default the SMC) or of
    the saved ``policy`` on ``scenario`` from ``seed`` and writes every ``every``-th frame to
    ``out`` (.mp4 or .gif), played at ``speed`` × real time. Stops at the episode's end or after
    ``seconds`` of simulated time. Returns what was written (frames, simulated seconds, file).
    """
    from bekker import baselines
    from bekker.policies import load_policy

    if controller is not None and policy is not None:
        raise InputError("give a controller or a policy, not both")
    if isinstance(every, bool) or not isinstance(every, int) or every < 1:
        raise InputError(f"every must be a positive integer, got {every!r}")
    if not (isinstance(speed, (int, float)) and 0.01 <= speed <= 1000):
        raise InputError(f"speed must be in [0.01, 1000], got {speed!r}")
    if seconds is not None and not (isinstance(seconds, (int, float)) and seconds > 0):
        raise InputError(f"seconds must be > 0, got {seconds!r}")
    path = os.fspath(out)
    act: Callable[[npt.NDArray[np.float32]], npt.ArrayLike]
    loaded = None if policy is None else load_policy(policy)
    env = RoverEnv(
        scenario,
        render_mode="rgb_array",
        width=width,
        height=height,
        render_options=render_options,
        **{**({} if loaded is None else loaded.env_kwargs()), **overrides},
    )
    if loaded is not None and policy is not None:
        act = loaded
        env.render_label = f"policy {os.path.splitext(os.path.basename(os.fspath(policy)))[0]}"
    else:
        name = "smc" if controller is None else controller
        act = baselines.policy(env, name)
        env.render_label = name if isinstance(name, str) else str(name.get("kind", "controller"))
    fps = speed / (env.control_dt * every)
    obs, _ = env.reset(seed=seed)
    frames = 0
    started = time.perf_counter()
    writer = _writer(path, fps)
    try:
        step = 0
        while True:
            if step % every == 0:
                frame = env.render()
                assert frame is not None
                writer.append_data(frame)
                if on_frame is not None:
                    on_frame(step, frame)
                frames += 1
            obs, _, terminated, truncated, info = env.step(np.asarray(act(obs)))
            step += 1
            if terminated or truncated or (seconds is not None and info["time_s"] >= seconds):
                frame = env.render()
                assert frame is not None
                writer.append_data(frame)
                frames += 1
                break
    finally:
        writer.close()
    return {
        "file": path,
        "frames": frames,
        "fps": fps,
        "simulated_s": info["time_s"],
        "end_reason": info["end_reason"],
        "wall_s": time.perf_counter() - started,
    }
