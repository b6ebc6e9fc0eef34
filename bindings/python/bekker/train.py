"""Reference trainers: ARS, CMA-ES and PPO for numpy policies on the Rust vector env, over a
benchmark suite's train split, with periodic validation and the best iterate kept.

- **ARS** (Mania, Guy & Recht 2018, *Simple random search of static linear policies is
  competitive for reinforcement learning*, V2-t): per iteration, ``directions`` Gaussian
  perturbations δₖ of the parameters θ, each rolled out at θ ± ν δₖ on the same episodes; the
  ``top`` directions by max(r⁺, r⁻) give θ ← θ + α/(b σ_R) Σ (r⁺ − r⁻) δₖ, with σ_R the standard
  deviation of their returns; observations are normalised by running statistics of every state
  visited (V2), their standard deviations floored at :data:`STD_FLOOR` (in the env's normalised
  units) so that a component that hardly varies — the pitch on a uniform slope — does not blow up.
- **CMA-ES** (Hansen's ``cma`` package: ``pip install 'bekker[train]'``): the population's
  candidates rolled out on the same episodes, minus the (standardised) score told as the loss;
  the same observation normalisation.
- **PPO** (Stable-Baselines3: ``pip install 'bekker[sb3]'``): every task of the suite side by side
  (:func:`bekker.sb3.make_sb3_suite_vec_env`, ``ppo_envs_per_task`` each, train seeds), the
  returns scaled by SB3's running reward normalisation, :data:`PPO_SETTINGS`; the actor (a
  ``linear`` or ``mlp`` mean, tanh hidden layers) is exported to a numpy policy at every
  validation (every ``eval_every`` rollouts), so the result evaluates without torch.

Policies are :class:`~bekker.policies.NumpyPolicy`: ``linear`` or ``mlp`` (tanh hidden layers).
Two action modes (``torque``, or ``residual`` over a base controller: by default the SMC on
sensors alone for the sensor-only track, so the whole policy senses nothing privileged, and the
privileged SMC for the privileged track) and two observation tracks (``sensors``: the 14 measured
components; ``privileged``: all the privileged terms too). The env's observation is normalised
(``observation.normalize``) under the policy's own statistics.

Each iteration draws ``tasks_per_iteration`` of the suite's tasks and, for each, one seed of the
**train split** (below 1 000 000: :func:`bekker.benchmark.check_train_seeds`); every candidate
runs that episode (one sub-env each, ``DISABLED`` autoreset, common random numbers). Every
``eval_every`` iterations the current θ is evaluated on the **validation split** (every task); the
best validation return's θ is kept and written. A run is deterministic for a given seed and
thread count: an iteration budget gives the same policy every time; a time budget stops the same
sequence of iterates earlier or later.

``python -m bekker train`` writes into ``--out``: ``policy.npz`` (the best iterate, with its
normalisation and metadata), ``learning_curve.csv`` / ``.png``, ``train.json`` (the config and the
outcome) and, unless ``--no-leaderboard``, the suite's test-split leaderboard of the policy beside
the baselines (``leaderboard.md`` …). ``examples/train_ppo.py`` shows PPO on the SB3 adapter
directly.
"""

from __future__ import annotations

# The trainers live in bekker.trainers and the command line (``python -m bekker train``) in
# bekker.cli; this module is their public face. The API reference lists the names in the order
# of these imports (the order the module held them in before), so they are not sorted.
# isort: off
from bekker.trainers import (
    STD_FLOOR,
    PRIVILEGED as PRIVILEGED,
    TrainConfig,
    RunningStats as RunningStats,
    Layout as Layout,
    TrainResult,
    Trainer as Trainer,
    train,
    PPO_SETTINGS as PPO_SETTINGS,
    numpy_actor as numpy_actor,
    write_outputs as write_outputs,
)
from bekker.cli.train import main

# isort: on

__all__ = ["STD_FLOOR", "TrainConfig", "TrainResult", "main", "train"]
