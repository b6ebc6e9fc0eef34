"""What the benchmark evaluates: :class:`PolicySpec` and :func:`resolve_policy` (a baseline
controller, a reference policy, a policy file, a pretrained policy shipped with bekker
(``pretrained:NAME``), a Stable-Baselines3 model or a callable), and the
scripted reference policies (:data:`REFERENCE_POLICIES`)."""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt

from bekker import _native, baselines
from bekker._common import resolve_controller
from bekker.envs import RoverVectorEnv
from bekker.errors import ConfigError, InputError
from bekker.policies import NumpyPolicy, load_policy, pretrained_name

__all__ = ["REFERENCE_POLICIES", "Actor", "PolicySpec", "resolve_policy"]


class Actor(Protocol):
    """What acts on a task's vector env: ``(N, D)`` observations → ``(N, 3)`` actions."""

    def __call__(self, obs: npt.NDArray[np.float32], /) -> npt.ArrayLike: ...


@dataclass
class PolicySpec:
    """A policy, resolved: its label, the env options it needs, and a factory of its actor for a
    task's vector env (called once per task, so stateful policies start afresh)."""

    label: str
    make: Callable[[RoverVectorEnv], Actor]
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    #: A JSON-able description (keys cached results; None: not cacheable).
    key: Any = None


class _Scripted:
    """A reference policy in numpy on physical observations (it undoes any normalisation)."""

    def __init__(self, env: RoverVectorEnv) -> None:
        self.offset = env.observation_offset
        self.scale = env.observation_scale
        self.dt = env.control_dt
        self.n = env.num_envs
        self.steps = np.zeros(self.n, dtype=np.int64)
        self.integral = np.zeros(self.n)

    def physical(self, obs: npt.NDArray[np.float32]) -> npt.NDArray[np.float64]:
        return self.offset + self.scale * np.asarray(obs, dtype=np.float64)

    def speed_hold(self, obs: npt.NDArray[np.float64], factor: float) -> npt.NDArray[np.float64]:
        """Equal torques from a PI on the speed estimate to ``factor`` × the commanded speed (the
        velocity PID's gains, kp 100 N·m/(m/s), ki 40 N·m/m, conditional integration), as actions
        (fraction of the 5 N·m limit)."""
        error = factor * obs[:, 13] - obs[:, 9]
        torque = 100.0 * error + 40.0 * (self.integral + error * self.dt)
        self.integral += np.where(np.abs(torque) < 5.0, error * self.dt, 0.0)
        return np.repeat(np.clip(torque / 5.0, -1.0, 1.0)[:, None], 3, axis=1)


class _Shuttle(_Scripted):
    """Back and forth: 8 s forward under a speed hold, 1 s backward at full torque, repeated (a
    cycle inside the immobilised window)."""

    def __call__(self, obs: npt.NDArray[np.float32]) -> npt.NDArray[np.float64]:
        forward = self.speed_hold(self.physical(obs), 1.0)
        phase = (self.steps * self.dt) % 9.0
        self.steps += 1
        return np.where((phase >= 8.0)[:, None], -1.0, forward)


class _Overspeed(_Scripted):
    """A speed hold at twice the commanded speed."""

    factor = 2.0

    def __call__(self, obs: npt.NDArray[np.float32]) -> npt.NDArray[np.float64]:
        return self.speed_hold(self.physical(obs), self.factor)


class _Overspeed15(_Overspeed):
    """A speed hold at 1.5 times the commanded speed (above traction-v2's band)."""

    factor = 1.5


def _constant(value: float) -> Callable[[RoverVectorEnv], Actor]:
    def make(env: RoverVectorEnv) -> Actor:
        return lambda obs: np.full((env.num_envs, 3), value)

    return make


#: The scripted reference policies that bound and probe the reward: no torque, full torque on
#: every wheel, a back-and-forth shuttle and speed holds at twice and 1.5 times the commanded
#: speed.
REFERENCE_POLICIES: dict[str, tuple[str, Callable[[RoverVectorEnv], Actor]]] = {
    "zero_torque": ("no torque at all", _constant(0.0)),
    "full_torque": ("the full 5 N·m on every wheel from the start", _constant(1.0)),
    "shuttle": ("8 s forward at the commanded speed, 1 s back at full torque, repeated", _Shuttle),
    "overspeed": ("a speed hold at twice the commanded speed", _Overspeed),
    "overspeed_1.5": ("a speed hold at 1.5 times the commanded speed", _Overspeed15),
}


def _batched(fn: Callable[[Any], Any], env: RoverVectorEnv) -> Actor:
    """A callable taking one observation or a batch, as a batch actor: tried on the batch first,
    row by row if that fails or gives the wrong shape."""
    state: dict[str, bool] = {}

    def act(obs: npt.NDArray[np.float32]) -> npt.ArrayLike:
        if state.get("batched", True):
            try:
                out = np.asarray(fn(obs), dtype=np.float64)
                if out.shape == (env.num_envs, 3):
                    state["batched"] = True
                    return out
            except (ValueError, TypeError, IndexError):
                if state.get("batched"):
                    raise
            state["batched"] = False
        return np.stack([np.asarray(fn(row), dtype=np.float64).reshape(3) for row in obs])

    return act


def _sb3(model: Any) -> Callable[[RoverVectorEnv], Actor]:
    def make(env: RoverVectorEnv) -> Actor:
        return lambda obs: model.predict(obs, deterministic=True)[0]

    return make


def _file_label(path: str) -> str:
    """A policy file's row label: its name without the extension, or its folder's name for the
    names the trainers write (``results/train/ars-linear-torque-sensors/policy.npz`` →
    ``ars-linear-torque-sensors``; ``model.zip`` likewise)."""
    stem = os.path.splitext(os.path.basename(path))[0]
    folder = os.path.basename(os.path.dirname(os.path.abspath(path)))
    return folder if stem in ("policy", "model") and folder else stem


def resolve_policy(policy: Any, *, label: str | None = None, **env_kwargs: Any) -> PolicySpec:
    """A :class:`PolicySpec` from anything the benchmark evaluates (see the module docstring).

    ``env_kwargs`` are env options the policy needs (``observation={...}``,
    ``control={"action_mode": "residual"}``, ``base_controller=...``); a policy file brings its
    own.

    Raises:
        ConfigError: an unknown name, a bad controller config, an unreadable file.
        InputError: something that is none of these.
    """
    if isinstance(policy, PolicySpec):
        return policy if label in (None, policy.label) else replace(policy, label=label)
    if isinstance(policy, NumpyPolicy):
        kwargs = {**policy.env_kwargs(), **env_kwargs}
        # actor(): a fresh observation history per task for a policy with memory.
        return PolicySpec(label or "policy", lambda env: policy.actor(), kwargs)
    if isinstance(policy, (str, os.PathLike)):
        text = os.fspath(policy)
        name = pretrained_name(text)
        if name is not None:
            return resolve_policy(load_policy(text), label=label or name, **env_kwargs)
        if text in REFERENCE_POLICIES:
            # Probes of the reward and the task, not of sensing: on the simulator's speed.
            kwargs = {"observation": {"sensing": "ideal"}, **env_kwargs}
            return PolicySpec(label or text, REFERENCE_POLICIES[text][1], kwargs, key=text)
        if text.endswith(".npz"):
            loaded = load_policy(text)
            return resolve_policy(loaded, label=label or _file_label(text), **env_kwargs)
        if text.endswith(".zip"):
            # The env options it was trained with, if saved beside it (examples/train_ppo.py).
            sidecar = text[: -len(".zip")] + ".bekker.json"
            kwargs = dict(env_kwargs)
            if os.path.exists(sidecar):
                with open(sidecar, encoding="utf-8") as f:
                    kwargs = {**json.load(f).get("env", {}), **kwargs}
            return resolve_policy(_load_sb3(text), label=label or _file_label(text), **kwargs)
        if text.endswith(".json") and os.path.exists(text):
            with open(text, encoding="utf-8") as f:
                return resolve_policy(json.load(f), label=label, **env_kwargs)
        return _controller_spec(text, label, env_kwargs)
    if isinstance(policy, Mapping):
        return _controller_spec(policy, label, env_kwargs)
    if hasattr(policy, "predict"):  # a Stable-Baselines3 model
        return PolicySpec(label or type(policy).__name__, _sb3(policy), env_kwargs)
    if callable(policy):
        fn_name = label or str(getattr(policy, "__name__", type(policy).__name__))
        return PolicySpec(fn_name, lambda env: _batched(policy, env), env_kwargs)
    raise InputError(
        f"cannot evaluate a {type(policy).__name__}: give a controller name or config, a reference "
        "policy name, a .npz policy file, pretrained:NAME, an SB3 model or a callable"
    )


def _controller_spec(
    controller: str | Mapping[str, Any], label: str | None, env_kwargs: dict[str, Any]
) -> PolicySpec:
    spec: str | Mapping[str, Any] = controller
    if isinstance(controller, str) and controller.strip().startswith("{"):
        try:
            spec = json.loads(controller)
        except json.JSONDecodeError as exc:
            raise ConfigError(f"controller JSON: {exc}") from None
    config = resolve_controller(spec, "policy")
    name = label or _controller_label(config)
    if env_kwargs.get("control", {}).get("action_mode", "torque") != "torque":
        raise InputError("a baseline controller drives a torque-mode env")

    def make(env: RoverVectorEnv) -> Actor:
        return baselines.policy(env, config)

    return PolicySpec(name, make, env_kwargs, key=config)


def _controller_label(config: Mapping[str, Any]) -> str:
    """A short label of a controller config: its kind, with the options that differ from the
    kind's defaults (e.g. ``smc[sensing=sensors]``)."""
    default = json.loads(_native.controller_json(config["kind"]))
    changed = [f"{k}={_short(v)}" for k, v in config.items() if k != "kind" and default.get(k) != v]
    return str(config["kind"]) + (f"[{','.join(changed)}]" if changed else "")


def _short(value: Any) -> str:
    return str(value) if isinstance(value, str) else json.dumps(value, separators=(",", ":"))


def _load_sb3(path: str) -> Any:
    try:
        import stable_baselines3 as sb3  # type: ignore[import-not-found]
    except ImportError:
        raise ConfigError(
            f"{path!r} looks like a Stable-Baselines3 model; install it: pip install 'bekker[sb3]'"
        ) from None
    errors = []
    for algo in ("PPO", "SAC", "TD3", "A2C", "DDPG"):
        try:
            return getattr(sb3, algo).load(path, device="cpu")
        except Exception as exc:
            errors.append(f"{algo}: {exc}")
    raise ConfigError(f"cannot load {path!r} as an SB3 model: {'; '.join(errors)}")
