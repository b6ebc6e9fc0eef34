"""The reference controllers (the docs' Physics page, "Controllers") as Gymnasium-style policies,
on the single and the vector env.

Each factory binds a controller to an env and returns a :class:`Policy`; calling it with the env's
observation gives the action for ``env.step``::

    env = gymnasium.make("bekker/PaperSlope-v1")
    policy = bekker.baselines.smc(env)
    obs, info = env.reset(seed=0)
    while True:
        obs, reward, terminated, truncated, info = env.step(policy(obs))
        if terminated or truncated:
            break

On a vector env (``gymnasium.make_vec(..., vectorization_mode="vector_entry_point")`` or
:class:`~bekker.RoverVectorEnv`) the call takes the ``(N, D)`` observations and returns ``(N, 3)``
actions, computed in one Rust call. A policy keeps one controller state per sub-env and resets it
when that sub-env starts a new episode (it watches the env), so it follows autoresets by itself.

The controllers (details and every gain in the Rust docs of ``bekker-baselines``):

- :func:`velocity_pid`: the paper's velocity-only control: a PID on the observation's speed
  estimate to the commanded speed (200 m/h), the same torque on every wheel.
- :func:`velocity_pid_kn`: the same total shared in proportion to the wheels' normal loads
  (kn = N_i / N̄; reads the privileged true loads).
- :func:`smc`: the paper's slip-ratio sliding-mode traction coordinating controller. Model-based:
  it reads the privileged slips, soil torques, axle and spin rates. Options: ``strategy``
  (``"additive"``, the default, ``"limiter"`` or ``"cascade"``), ``surface`` (``"integral"``, the
  default, or ``"paper"``), gains ``r1``, ``r2``, ``epsilon``, ``exponent``, ``k``,
  ``boundary_layer``, ``correction_limit``, ``rate_filter_s``, ``engage_speed_fraction``, and the
  nested ``pid`` and ``cascade`` gain dicts; ``sensing="sensors"`` runs it on the observation
  alone (slips from the speed estimate, soil torques estimated from the spin dynamics, no loads:
  what the paper's controller loses without privileged state).
- :func:`energy_optimal`: a privileged, model-based reference: at each step the velocity PID's
  traction demand split over the wheels at the least motor power, from the Wong–Reece model at
  each wheel's current load and sinkage — the bound on what torque allocation can save.
- :func:`min_max_tn`: the prior art the paper cites (Iagnemma & Dubowsky's traction
  optimisation): the same traction demand at the least max(Tᵢ/Nᵢ), which puts every wheel at one
  torque-to-load ratio.
- :func:`slip_tracking`: the other prior art (Yoshida's slip-based traction control): each wheel's
  slip held by its own torque loop at a target, the speed loop's slip command capped at the slip of
  peak tractive efficiency (from the wheel–soil model at the wheel's load).

Model-based controllers read the simulator's state, so a policy is bound to one env (wrappers are
looked through with ``env.unwrapped``). The actions are ``torque`` mode's: a ``residual`` env
already adds its own base controller (the SMC by default), and a policy refuses to drive it.

:func:`rollout` and :func:`evaluate` run whole episodes in Rust (no Python loop), for experiments.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping
from typing import Any, Union

import gymnasium as gym
import numpy as np
import numpy.typing as npt

from bekker import _native
from bekker._common import check_seed, resolve_controller
from bekker.envs import RoverEnv, RoverVectorEnv, ScenarioLike, resolve_scenario
from bekker.errors import InputError

__all__ = [
    "CONTROLLERS",
    "Policy",
    "controller_config",
    "energy_optimal",
    "evaluate",
    "min_max_tn",
    "policy",
    "rollout",
    "slip_tracking",
    "smc",
    "velocity_pid",
    "velocity_pid_kn",
]

#: The controllers' names.
CONTROLLERS: tuple[str, ...] = tuple(_native.controller_names())

ControllerLike = Union[str, Mapping[str, Any]]
EnvLike = Union[gym.Env[Any, Any], gym.vector.VectorEnv[Any, Any, Any]]


def controller_config(controller: ControllerLike = "smc", **config: Any) -> dict[str, Any]:
    """The full config of a controller (a name or a mapping with ``"kind"``), keyword options
    merged in, every default filled in.

    Raises:
        ConfigError: an unknown controller, an unknown option (named by its path) or a bad value.
    """
    if isinstance(controller, str):
        spec: dict[str, Any] = {"kind": controller}
    elif isinstance(controller, Mapping):
        spec = dict(controller)
    else:
        raise InputError(f"controller must be a name or a mapping, got {type(controller).__name__}")
    spec.update(config)
    return resolve_controller(spec, "controller options")


class Policy:
    """A controller bound to an env: ``policy(observation) -> action``.

    Args:
        env: a :class:`~bekker.RoverEnv` or :class:`~bekker.RoverVectorEnv` (or a wrapper of one;
            ``torque`` action mode).
        controller: a controller name or config mapping (see :func:`controller_config`).
        **config: controller options merged into it.
    """

    def __init__(self, env: EnvLike, controller: ControllerLike = "smc", **config: Any) -> None:
        base = env.unwrapped
        if not isinstance(base, (RoverEnv, RoverVectorEnv)):
            raise InputError(
                f"a bekker policy needs a bekker env (RoverEnv or RoverVectorEnv), got "
                f"{type(base).__name__}"
            )
        if base.scenario["control"]["action_mode"] != "torque":
            raise InputError(
                "the env is in residual mode, whose actions add to its own base controller; a "
                "policy gives absolute torques and drives a torque-mode env (in residual mode "
                "the zero action is the base controller alone)"
            )
        self.env = base
        self.config: dict[str, Any] = controller_config(controller, **config)
        self.name: str = self.config["kind"]
        self._native = _native.Policy(json.dumps(self.config))

    def reset(self) -> None:
        """Forgets the controller state of every sub-env (it also resets by itself whenever a
        sub-env starts a new episode)."""
        self._native.reset()

    def undo(self) -> None:
        """Takes back the last call's update of the controller state (one level), for when the
        env step it was for failed: calling again then gives the same action."""
        self._native.undo()

    def __call__(self, observation: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """The action for the env's current state: (3,) for a single env from its (D,)
        observation; (N, 3) for a vector env from its (N, D) observations."""
        obs = np.ascontiguousarray(observation, dtype=np.float32)
        env = self.env
        wanted = 1 if isinstance(env, RoverEnv) else 2
        if obs.ndim != wanted:
            shape = "(D,)" if wanted == 1 else "(N, D)"
            raise InputError(f"observation has shape {obs.shape}; this policy's env wants {shape}")
        if isinstance(env, RoverEnv):
            return self._native.act(env._env(), obs)
        return self._native.act_batch(env._env(), obs)

    def __repr__(self) -> str:
        return f"Policy({self.name!r}, env={type(self.env).__name__})"


def policy(env: EnvLike, controller: ControllerLike = "smc", **config: Any) -> Policy:
    """A :class:`Policy` running ``controller`` on ``env``."""
    return Policy(env, controller, **config)


def velocity_pid(env: EnvLike, **config: Any) -> Policy:
    """The paper's velocity-only control (equal torques). Options: ``pid={"kp": ..., "ki": ...,
    "kd": ..., "derivative_filter_s": ...}``."""
    return Policy(env, "velocity_pid", **config)


def velocity_pid_kn(env: EnvLike, **config: Any) -> Policy:
    """The velocity PID with torque ∝ normal load (kn = N_i / N̄). Options as for
    :func:`velocity_pid`."""
    return Policy(env, "velocity_pid_kn", **config)


def smc(env: EnvLike, **config: Any) -> Policy:
    """The paper's sliding-mode traction coordinating controller (options in the module doc)."""
    return Policy(env, "smc", **config)


def energy_optimal(env: EnvLike, **config: Any) -> Policy:
    """The energy-optimal allocation of the velocity PID's traction demand. Options: ``pid={...}``,
    ``engage_speed_fraction``."""
    return Policy(env, "energy_optimal", **config)


def min_max_tn(env: EnvLike, **config: Any) -> Policy:
    """Traction optimisation: the velocity PID's traction demand at the least max(Tᵢ/Nᵢ). Options:
    ``pid={...}``, ``engage_speed_fraction``."""
    return Policy(env, "min_max_tn", **config)


def slip_tracking(env: EnvLike, **config: Any) -> Policy:
    """Slip-based traction control: each wheel held at its target slip. Options: ``pid={...}``,
    ``speed={"kp": ..., "ki": ...}``, ``slip_kp``, ``slip_ki``, ``engage_speed_fraction``."""
    return Policy(env, "slip_tracking", **config)


def rollout(
    scenario: ScenarioLike = "paper-slope",
    controller: ControllerLike = "smc",
    *,
    seed: int = 0,
    **overrides: Any,
) -> tuple[dict[str, npt.NDArray[np.float64]], dict[str, Any]]:
    """One closed-loop episode in Rust: (time series, metrics).

    The series are arrays with one row per control step, the reset's state first: ``time_s``,
    ``distance_m``, ``speed_m_s``, ``energy_j`` (E⁺ so far) and, with one column per wheel (front,
    middle, rear), ``slip``, ``torque_nm``, ``normal_load_n``, ``spin_rate_rad_s``, ``sinkage_m``.
    The metrics: ``energy_j``, ``energy_per_m``, ``distance_m``, ``duration_s``,
    ``time_to_goal_s`` (NaN if not reached), ``mean_slip``, ``peak_slip`` (after the first 10 s),
    ``final_slip`` (mean over the last 10 s), ``mean_abs_slip_deviation``, ``end_reason``.
    """
    sc = resolve_scenario(scenario, **overrides)
    cfg = json.dumps(controller_config(controller))
    series, metrics = _native.rollout(json.dumps(sc), cfg, check_seed(seed))
    return series, metrics


def evaluate(
    scenario: ScenarioLike,
    controller: ControllerLike,
    seeds: Iterable[int],
    *,
    num_threads: int = 0,
    **overrides: Any,
) -> list[dict[str, Any]]:
    """One episode per seed, in parallel in Rust; the metrics (as :func:`rollout`) in seed order,
    the same whatever ``num_threads`` (0: one per core)."""
    if isinstance(num_threads, bool) or not isinstance(num_threads, (int, np.integer)):
        raise InputError(f"num_threads must be an integer, got {num_threads!r}")
    if not 0 <= num_threads <= 1024:
        raise InputError(f"num_threads = {num_threads} is out of range: allowed [0, 1024]")
    sc = resolve_scenario(scenario, **overrides)
    cfg = json.dumps(controller_config(controller))
    seed_list = [check_seed(s) for s in seeds]
    result: list[dict[str, Any]] = _native.evaluate(
        json.dumps(sc), cfg, seed_list, int(num_threads)
    )
    return result
