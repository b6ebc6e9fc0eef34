"""bekker: a Gymnasium-compatible environment of a rocker-bogie lunar rover on deformable soil.

The physics lives in a Rust core (``bekker._native``); this package is its Python face.

- :class:`RoverEnv` / :class:`RoverVectorEnv`: the Gymnasium environments; importing bekker
  registers one id per built-in scenario (``bekker/Flat-v1``, ``bekker/PaperSlope-v1``,
  ``bekker/PaperDitch-v1``, ``bekker/Rough-v1``) for ``gymnasium.make`` and ``gymnasium.make_vec``,
  and its ``-v2`` task (``bekker/Rough-v2``, ...: :data:`TASK_V2`, the commanded speed held within
  a band, sensed as a rover senses it, with the slip check).
  (The ``-v0`` versions, with the earlier reward and observation bounds, are retired: Gymnasium
  names the ``-v1`` successor when one asks for them.)
- :mod:`bekker.baselines`: the reference controllers (velocity PID, kn, the paper's SMC) as
  policies on the single and the vector env, and closed-loop rollouts.
- :mod:`bekker.benchmark`: the ``traction-v1`` suite with held-out seeds, the evaluator of any
  policy and the leaderboard (``python -m bekker evaluate``).
- :mod:`bekker.policies`: numpy policies (linear, MLP, with an observation history) and their
  files (:func:`load_policy`); :mod:`bekker.pretrained`: the learned policies shipped with bekker
  (``load_policy("pretrained/NAME")``).
- :mod:`bekker.terramechanics`: the Wong–Reece wheel–soil model, vectorised over numpy arrays.
- :mod:`bekker.sb3`: an adapter to Stable-Baselines3's ``VecEnv`` (needs the ``sb3`` extra).
- :class:`EnvState` (:mod:`bekker.state`): saved env states (``get_state`` / ``set_state``,
  ``clone``, pickle) for planning, tree search and checkpoints.
- :mod:`bekker.errors`: the exception classes.
"""

from __future__ import annotations

import gymnasium as gym

from bekker import baselines, benchmark, policies, pretrained, terramechanics
from bekker._native import __version__
from bekker.envs import (
    LIVE_FIELDS,
    TASK_V2,
    RoverEnv,
    RoverVectorEnv,
    resolve_scenario,
    scenario_names,
)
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

#: Gymnasium id of each built-in scenario as a ``-v2`` task (:data:`bekker.envs.TASK_V2`: the
#: speed-band reward, the slip check and the rover's sensors).
ENV_IDS_V2: dict[str, str] = {name: env_id[:-1] + "2" for name, env_id in ENV_IDS.items()}

for _scenario, _env_id in ENV_IDS.items():
    for _id, _entry in (
        (_env_id, ("RoverEnv", "RoverVectorEnv")),
        (ENV_IDS_V2[_scenario], ("make_v2", "make_vec_v2")),
    ):
        if _id not in gym.registry:
            gym.register(
                id=_id,
                entry_point=f"bekker.envs:{_entry[0]}",
                vector_entry_point=f"bekker.envs:{_entry[1]}",
                kwargs={"scenario": _scenario},
            )

__all__ = [
    "ENV_IDS",
    "ENV_IDS_V2",
    "LIVE_FIELDS",
    "TASK_V2",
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
    "pretrained",
    "resolve_scenario",
    "scenario_names",
    "terramechanics",
]
