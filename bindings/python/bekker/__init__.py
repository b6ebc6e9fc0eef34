"""bekker: a Gymnasium-compatible environment of a rocker-bogie lunar rover on deformable soil.

The physics lives in a Rust core (``bekker._native``); this package is its Python face.

- :class:`RoverEnv` / :class:`RoverVectorEnv`: the Gymnasium environments; importing bekker
  registers one id per built-in scenario (``bekker/Flat-v1``, ``bekker/PaperSlope-v1``,
  ``bekker/PaperDitch-v1``, ``bekker/Rough-v1``) for ``gymnasium.make`` and ``gymnasium.make_vec``.
  (The ``-v0`` versions, with the earlier reward and observation bounds, are retired: Gymnasium
  names the ``-v1`` successor when one asks for them.)
- :mod:`bekker.baselines`: the reference controllers (velocity PID, kn, the paper's SMC) as
  policies on the single and the vector env, and closed-loop rollouts.
- :mod:`bekker.benchmark`: the ``traction-v1`` suite with held-out seeds, the evaluator of any
  policy and the leaderboard (``python -m bekker evaluate``).
- :mod:`bekker.policies`: numpy policies (linear, MLP) and their files (:func:`load_policy`).
- :mod:`bekker.terramechanics`: the Wong–Reece wheel–soil model, vectorised over numpy arrays.
- :mod:`bekker.sb3`: an adapter to Stable-Baselines3's ``VecEnv`` (needs the ``sb3`` extra).
- :class:`EnvState` (:mod:`bekker.state`): saved env states (``get_state`` / ``set_state``,
  ``clone``, pickle) for planning, tree search and checkpoints.
- :mod:`bekker.errors`: the exception classes.
"""

from __future__ import annotations

import gymnasium as gym

from bekker import baselines, benchmark, policies, terramechanics
from bekker._native import __version__
from bekker.envs import LIVE_FIELDS, RoverEnv, RoverVectorEnv, resolve_scenario, scenario_names
from bekker.errors import (
    BekkerError,
    ConfigError,
    ConvergenceError,
    EnvBusyError,
    InputError,
    NoSolutionError,
    SimulationError,
)
from bekker.policies import NumpyPolicy, load_policy
from bekker.state import EnvState

#: Gymnasium id of each built-in scenario.
ENV_IDS: dict[str, str] = {
    "flat": "bekker/Flat-v1",
    "paper-slope": "bekker/PaperSlope-v1",
    "paper-ditch": "bekker/PaperDitch-v1",
    "rough": "bekker/Rough-v1",
}

for _scenario, _env_id in ENV_IDS.items():
    if _env_id not in gym.registry:
        gym.register(
            id=_env_id,
            entry_point="bekker.envs:RoverEnv",
            vector_entry_point="bekker.envs:RoverVectorEnv",
            kwargs={"scenario": _scenario},
        )

__all__ = [
    "ENV_IDS",
    "LIVE_FIELDS",
    "BekkerError",
    "ConfigError",
    "ConvergenceError",
    "EnvBusyError",
    "EnvState",
    "InputError",
    "NoSolutionError",
    "NumpyPolicy",
    "RoverEnv",
    "RoverVectorEnv",
    "SimulationError",
    "__version__",
    "baselines",
    "benchmark",
    "load_policy",
    "policies",
    "resolve_scenario",
    "scenario_names",
    "terramechanics",
]
