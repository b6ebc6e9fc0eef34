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
  validation (every ``eval_every`` rollouts, once PPO has updated on the rollout), so the result
  evaluates without torch; the minibatch is at most a rollout.

Policies are :class:`~bekker.policies.NumpyPolicy`: ``linear`` or ``mlp`` (tanh hidden layers).
Two action modes (``torque``, or ``residual`` over a base controller: by default, on the
sensor-only track, the SMC on the rover's state estimator where the suite senses as a rover does
(traction-v2, -v3) and the SMC on its sensors alone on traction-v1, so the whole policy senses
nothing privileged; the privileged SMC for the privileged track) and two observation tracks
(``sensors``: the 14 measured components; ``privileged``: all the privileged terms too). The
env's observation is normalised (``observation.normalize``) under the policy's own statistics.
A policy may have memory (``history``: the observations of a few steps back, concatenated).

Each iteration draws ``tasks_per_iteration`` of the suite's tasks and, for each, one seed of the
**train split** (below 1 000 000: :func:`bekker.benchmark.check_train_seeds`); every candidate
runs that episode (one sub-env each, ``DISABLED`` autoreset, common random numbers). Every
``eval_every`` iterations the current θ is evaluated on the **validation split** (every task); the
best validation return's θ is kept and written (with ``cost_weight``, the best return less its
price of the steps above the speed band). ``init`` starts from a policy (fine-tuning: a shipped
one, ``pretrained/NAME``, or a file). A run is deterministic for a given seed, whatever the
thread count: an iteration budget gives the same policy every time; a time budget stops the same
sequence of iterates earlier or later.

``python -m bekker train`` writes into ``--out``: ``policy.npz`` (the best iterate, with its
normalisation and metadata), ``learning_curve.csv`` / ``.png``, ``train.json`` (the config and the
outcome) and, unless ``--no-leaderboard``, the suite's test-split leaderboard of the policy beside
the baselines (``leaderboard.md`` …). ``examples/train_ppo.py`` shows PPO on the SB3 adapter
directly.
"""

from __future__ import annotations

import csv
import json
import math
import os
import platform
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np
import numpy.typing as npt
from gymnasium.vector import AutoresetMode

from bekker import _native
from bekker._common import Progress, merged
from bekker.benchmark.run import evaluate
from bekker.benchmark.suite import TRACTION_V2, TRAIN_LIMIT, Task, check_train_seeds, get_suite
from bekker.envs import RoverVectorEnv
from bekker.errors import ConfigError, InputError
from bekker.policies import OBS_CLIP, History, NumpyPolicy, check_lags, load_policy

__all__ = [
    "STD_FLOOR",
    "TrainConfig",
    "TrainResult",
    "first_iterates",
    "machine",
    "retrain_command",
    "train",
    "validation_score",
]

#: Floor of the running standard deviations, in the env's normalised units.
STD_FLOOR = 0.1

#: Every privileged term, for the privileged track.
PRIVILEGED = dict.fromkeys(
    ("normal_loads", "true_slips", "sinkages", "terrain_slopes", "soil"), True
)


def _is_real(v: Any) -> bool:
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool)


def _is_int(v: Any) -> bool:
    return isinstance(v, (int, np.integer)) and not isinstance(v, bool)


@dataclass
class TrainConfig:
    """A training run's settings (the CLI's flags)."""

    #: ``ars`` or ``cmaes``.
    algo: str = "ars"
    #: ``linear`` or ``mlp``.
    policy: str = "linear"
    #: Hidden layer sizes of an ``mlp``.
    hidden: tuple[int, ...] = (16,)
    #: ``residual`` or ``torque``.
    action_mode: str = "residual"
    #: ``sensors`` or ``privileged``.
    observation: str = "sensors"
    #: Residual mode's base controller (name or config); None: on the sensors track the SMC on
    #: the rover's state estimator where the suite senses as a rover does (traction-v2, -v3:
    #: ``{"kind": "smc", "sensing": "estimated"}``), else on the sensors alone; the privileged
    #: SMC on the privileged track.
    base_controller: Any = None
    #: The suite whose train and validation splits are used.
    suite: str = TRACTION_V2.name
    #: The observation history (memory), control steps back: the policy takes the normalised
    #: observations of these steps, concatenated (``(0,)``: memoryless; ``(0, 10, 20, 40)``: now,
    #: 0.5, 1 and 2 s ago at the 0.05 s control step). ARS and CMA-ES only.
    history: tuple[int, ...] = (0,)
    #: The tasks trained on (default: all of the suite's).
    tasks: tuple[str, ...] | None = None
    #: Tasks drawn per iteration.
    tasks_per_iteration: int = 5
    #: Seed of every random draw.
    seed: int = 0
    #: Iterations (a stop; see ``time_budget_s``).
    iterations: int = 200
    #: Wall-time budget, s (None: none); the run stops at whichever comes first.
    time_budget_s: float | None = None
    #: ARS: directions per iteration.
    directions: int = 8
    #: ARS: the best directions used in an update.
    top: int = 4
    #: ARS: step size α.
    step_size: float = 0.005
    #: ARS: exploration noise ν (parameter units: 0.01 moves a torque by about 0.05 N·m per
    #: unit of a normalised input; larger residuals soon upset the base controller).
    noise: float = 0.01
    #: CMA-ES: population size.
    population: int = 16
    #: CMA-ES: initial step size σ₀.
    sigma0: float = 0.05
    #: Validation every this many iterations (and at the end).
    eval_every: int = 10
    #: Rust pool threads (0: one per core).
    num_threads: int = 0
    #: Validation tasks (default: all of the suite's).
    validation_tasks: tuple[str, ...] | None = None
    #: Standardise each task's returns over the candidates before summing them over the tasks,
    #: so that every task weighs the same in the update whatever its return scale (a task where
    #: a perturbation flips a goal would otherwise swamp the others).
    standardise_per_task: bool = True
    #: The price of a step above the speed band, in return units (0: none). The trainers
    #: maximise ``return − cost_weight × episode_cost`` (``info["episode_cost"]`` counts the
    #: steps above the band, Safety Gymnasium's cost) and keep the iterate that scores best so on
    #: the validation split: traction-v2 ranks arrivals within the band (at most a tenth of the
    #: steps above it) first, and the reward's overspeed term prices only the distance beyond it.
    cost_weight: float = 0.0
    #: A policy to start from (a file or ``pretrained/NAME``; None: θ₀, below): its weights and
    #: observation normalisation, the running statistics continuing from its own (counted as its
    #: env steps). It must take this run's observations and actions: the same inputs and history,
    #: the same action mode, base controller and observation options. ARS and CMA-ES.
    init: str | None = None
    #: PPO: env steps.
    ppo_steps: int = 2_000_000
    #: PPO: sub-envs per task (every task side by side).
    ppo_envs_per_task: int = 4

    def __post_init__(self) -> None:
        self.as_tuples()

    def as_tuples(self) -> None:
        """Turns the sequence fields given as lists (JSON, a policy's recorded ``config``) into
        the tuples they are."""
        for name in _TUPLE_FIELDS:
            if isinstance(getattr(self, name), list):
                setattr(self, name, tuple(getattr(self, name)))

    def check(self) -> None:
        """Raises InputError naming a bad setting."""
        choices = {
            "algo": ("ars", "cmaes", "ppo"),
            "policy": ("linear", "mlp"),
            "action_mode": ("residual", "torque"),
            "observation": ("sensors", "privileged"),
        }
        for name, allowed in choices.items():
            if getattr(self, name) not in allowed:
                raise InputError(f"{name} = {getattr(self, name)!r}: one of {', '.join(allowed)}")
        positive = (
            "iterations",
            "tasks_per_iteration",
            "directions",
            "top",
            "population",
            "eval_every",
            "ppo_steps",
            "ppo_envs_per_task",
        )
        for name in positive:
            v = getattr(self, name)
            if not _is_int(v) or v < 1:
                raise InputError(f"{name} = {v!r} must be a positive integer")
        for name in ("seed", "num_threads"):
            v = getattr(self, name)
            if not _is_int(v) or not 0 <= v < 2**32:
                raise InputError(f"{name} = {v!r} must be an integer in [0, 2³²)")
        for name in ("tasks", "validation_tasks"):
            v = getattr(self, name)
            if v is not None and (
                isinstance(v, str) or not v or not all(isinstance(t, str) for t in v)
            ):
                raise InputError(f"{name} = {v!r} must be a non-empty sequence of task names")
        check_lags(self.history, "history")
        if self.init is not None and (not isinstance(self.init, str) or not self.init):
            raise InputError(f"init = {self.init!r} must be a policy file or pretrained/NAME")
        if self.algo == "ppo" and self.init is not None:
            raise InputError("init: PPO starts from its own initial network (ARS and CMA-ES only)")
        if self.algo == "ppo" and tuple(self.history) != (0,):
            raise InputError("history: PPO trains memoryless policies (history = 0)")
        if self.top > self.directions:
            raise InputError(f"top = {self.top} exceeds directions = {self.directions}")
        w = self.cost_weight
        if not (_is_real(w) and math.isfinite(w) and w >= 0):
            raise InputError(f"cost_weight = {w!r} must be finite and ≥ 0")
        for name in ("step_size", "noise", "sigma0"):
            v = getattr(self, name)
            if not (_is_real(v) and math.isfinite(v) and v > 0):
                raise InputError(f"{name} = {v!r} must be finite and > 0")
        budget = self.time_budget_s
        if budget is not None and not (_is_real(budget) and math.isfinite(budget) and budget > 0):
            raise InputError(f"time_budget_s = {budget!r} must be finite and > 0 (or None)")
        hidden = self.hidden
        if (
            isinstance(hidden, (str, bytes))
            or not isinstance(hidden, Sequence)
            or not all(_is_int(h) for h in hidden)
            or (self.policy == "mlp" and not (hidden and all(h >= 1 for h in hidden)))
        ):
            raise InputError(
                f"hidden = {hidden!r}: a sequence of layer sizes, at least one of ≥ 1 unit"
            )

    def env_kwargs(self) -> dict[str, Any]:
        """The env options of the policy's track and action mode."""
        observation: dict[str, Any] = {"normalize": True}
        if self.observation == "privileged":
            observation["privileged"] = dict(PRIVILEGED)
        kwargs: dict[str, Any] = {
            "observation": observation,
            "control": {"action_mode": self.action_mode},
        }
        if self.action_mode == "residual":
            kwargs["base_controller"] = self.base_controller or self.default_base()
        return kwargs

    def default_base(self) -> Any:
        """The residual base controller when none is given (see ``base_controller``)."""
        if self.observation == "privileged":
            return "smc"
        scenario = get_suite(self.suite).tasks[0].scenario
        rover = scenario.get("observation", {}).get("sensing") == "rover"
        return {"kind": "smc", "sensing": "estimated" if rover else "sensors"}

    def label(self) -> str:
        """A short name, e.g. ``ars-linear-residual-sensors`` (``…-h0.10.40`` with a history of
        the observations 0, 10 and 40 steps back)."""
        memory = f"-h{'.'.join(map(str, self.history))}" if tuple(self.history) != (0,) else ""
        return f"{self.algo}-{self.policy}-{self.action_mode}-{self.observation}{memory}"

    def command(self) -> str:
        """The ``python -m bekker train`` command of these settings (the suite and the seed
        always, other flags where they differ from the defaults)."""
        d = TrainConfig()
        flags: list[str] = ["--suite", self.suite, "--seed", str(self.seed)]
        names = {
            "algo": "--algo",
            "policy": "--policy",
            "action_mode": "--action-mode",
            "observation": "--observation",
            "tasks_per_iteration": "--tasks-per-iteration",
            "iterations": "--iterations",
            "directions": "--directions",
            "top": "--top",
            "step_size": "--step-size",
            "noise": "--noise",
            "population": "--population",
            "sigma0": "--sigma0",
            "eval_every": "--eval-every",
            "num_threads": "--threads",
            "ppo_steps": "--ppo-steps",
            "ppo_envs_per_task": "--ppo-envs-per-task",
            "cost_weight": "--cost-weight",
            "init": "--init",
        }
        for name, flag in names.items():
            if getattr(self, name) != getattr(d, name):
                flags += [flag, str(getattr(self, name))]
        if self.policy == "mlp":
            flags += ["--hidden", ",".join(map(str, self.hidden))]
        for name, flag in (("tasks", "--tasks"), ("validation_tasks", "--validation-tasks")):
            if getattr(self, name) is not None:
                flags += [flag, ",".join(getattr(self, name))]
        if tuple(self.history) != (0,):
            flags += ["--history", ",".join(map(str, self.history))]
        if self.base_controller is not None:
            base = self.base_controller
            flags += ["--base-controller", base if isinstance(base, str) else json.dumps(base)]
        if self.time_budget_s is not None:
            flags += ["--minutes", repr(self.time_budget_s / 60.0)]
        if not self.standardise_per_task:
            flags += ["--no-standardise-per-task"]
        return " ".join(["python -m bekker train", *(_quote(f) for f in flags)])


#: The fields of :class:`TrainConfig` that hold tuples.
_TUPLE_FIELDS = ("hidden", "tasks", "validation_tasks", "history")


def _quote(flag: str) -> str:
    """A shell word: quoted if it holds anything but letters, digits and ``-_.,:/``."""
    plain = all(c.isalnum() or c in "-_.,:/" for c in flag)
    return flag if plain and flag else "'" + flag.replace("'", "'\\''") + "'"


class RunningStats:
    """Welford's running mean and variance of the observations (ARS V2)."""

    def __init__(self, dim: int) -> None:
        self.count = 0
        self.mean = np.zeros(dim)
        self.m2 = np.zeros(dim)

    def update(self, batch: npt.NDArray[np.float64]) -> None:
        """Adds the rows of ``batch``."""
        n = batch.shape[0]
        if n == 0:
            return
        mean = batch.mean(axis=0)
        m2 = ((batch - mean) ** 2).sum(axis=0)
        total = self.count + n
        delta = mean - self.mean
        self.mean = self.mean + delta * n / total
        self.m2 = self.m2 + m2 + delta**2 * self.count * n / total
        self.count = total

    @property
    def std(self) -> npt.NDArray[np.float64]:
        """The standard deviations, floored at :data:`STD_FLOOR`."""
        var = self.m2 / max(self.count - 1, 1)
        return np.maximum(np.sqrt(var), STD_FLOOR)


class Layout:
    """How a flat parameter vector θ maps to the policy's layers."""

    def __init__(self, dim: int, hidden: Sequence[int]) -> None:
        sizes = [dim, *hidden, 3]
        self.shapes = [(sizes[k + 1], sizes[k]) for k in range(len(sizes) - 1)]
        self.size = sum(o * i + o for o, i in self.shapes)

    def initial(self, rng: np.random.Generator) -> npt.NDArray[np.float64]:
        """θ₀: every output weight 0 (so a residual policy starts at its base controller), hidden
        weights N(0, 1/fan-in)."""
        parts = []
        for k, (o, i) in enumerate(self.shapes):
            last = k == len(self.shapes) - 1
            w = np.zeros((o, i)) if last else rng.normal(0.0, 1.0 / math.sqrt(i), (o, i))
            parts += [w.ravel(), np.zeros(o)]
        return np.concatenate(parts)

    def flatten(self, layers: Sequence[tuple[Any, Any]]) -> npt.NDArray[np.float64]:
        """θ of a policy's (W, b) layers: the inverse of :meth:`layers`."""
        return np.concatenate([np.concatenate([np.ravel(w), b]) for w, b in layers])

    def layers(self, theta: npt.NDArray[np.float64]) -> list[tuple[Any, Any]]:
        """The (W, b) of each layer of one θ."""
        out, k = [], 0
        for o, i in self.shapes:
            w = theta[k : k + o * i].reshape(o, i)
            k += o * i
            b = theta[k : k + o]
            k += o
            out.append((w, b))
        return out

    def act(self, thetas: npt.NDArray[np.float64], x: npt.NDArray[np.float64]) -> Any:
        """Actions of M parameter vectors (M × P) on their M normalised observations (M × D)."""
        h, k = x, 0
        for n, (o, i) in enumerate(self.shapes):
            w = thetas[:, k : k + o * i].reshape(-1, o, i)
            k += o * i
            b = thetas[:, k : k + o]
            k += o
            h = np.einsum("moi,mi->mo", w, h) + b
            if n < len(self.shapes) - 1:
                h = np.tanh(h)
        return np.clip(h, -1.0, 1.0)


@dataclass
class TrainResult:
    """What a run produced."""

    #: The best iterate by validation return.
    policy: NumpyPolicy
    config: TrainConfig
    #: One row per iteration: iteration, env steps, wall s, the candidates' mean return per
    #: episode, validation return (NaN where not evaluated).
    curve: list[dict[str, float]] = field(default_factory=list)
    best_validation_return: float = -math.inf
    initial_validation_return: float = math.nan
    env_steps: int = 0
    wall_s: float = 0.0
    #: The last iterate.
    final_policy: NumpyPolicy | None = None

    def consider(self, policy: NumpyPolicy, validation_return: float) -> None:
        """Keeps ``policy`` if its validation return is the best so far."""
        if validation_return > self.best_validation_return:
            self.best_validation_return, self.policy = validation_return, policy

    def log_validation(
        self, log: Callable[[str], None] | None, where: str, val: float, steps: int, wall_s: float
    ) -> None:
        """One line on a validation, to ``log``."""
        if log is not None:
            log(
                f"{where}: validation return {val:.0f} (best {self.best_validation_return:.0f}), "
                f"{steps:,} env steps, {wall_s:.0f} s"
            )


class Trainer:
    """The rollout machinery shared by ARS and CMA-ES."""

    def __init__(self, cfg: TrainConfig, candidates: int) -> None:
        self.cfg = cfg
        self.suite = get_suite(cfg.suite)
        names = cfg.tasks or tuple(t.name for t in self.suite.tasks)
        self.tasks = [self.suite.task(n) for n in names]
        self.rng = np.random.default_rng(cfg.seed)
        kwargs = cfg.env_kwargs()
        base = kwargs.pop("base_controller", None)
        self.envs = {
            t.name: RoverVectorEnv(
                merged(dict(t.scenario), kwargs),
                candidates,
                num_threads=cfg.num_threads,
                autoreset_mode=AutoresetMode.DISABLED,
                base_controller=base,
            )
            for t in self.tasks
        }
        first = next(iter(self.envs.values()))
        shape = first.single_observation_space.shape
        assert shape is not None  # a Box has one
        self.dim = int(shape[0])
        self.lags = check_lags(cfg.history)
        self.layout = Layout(self.dim * len(self.lags), cfg.hidden if cfg.policy == "mlp" else ())
        self.stats = RunningStats(self.dim)
        self.env_steps = 0

    def start_from(self, path: str) -> npt.NDArray[np.float64]:
        """θ of the policy at ``path`` (a file or ``pretrained/NAME``), whose observation
        normalisation becomes the running statistics' start, counted as the env steps it was
        trained on. Raises InputError where it does not fit this run."""
        policy = load_policy(path)
        where = f"init = {path!r}"
        if policy.lags != self.lags:
            raise InputError(f"{where}: its history {policy.lags} is not this run's {self.lags}")
        shapes = [w.shape for w, _ in policy.layers]
        if shapes != self.layout.shapes or policy.observation_dim != self.dim:
            raise InputError(
                f"{where}: its layers {shapes} are not this run's {self.layout.shapes} "
                f"(policy {self.cfg.policy!r}, hidden {self.cfg.hidden})"
            )
        theirs, ours = policy.env_kwargs(), self.cfg.env_kwargs()
        if theirs != ours:
            raise InputError(
                f"{where}: it was trained with {json.dumps(theirs, sort_keys=True)}, "
                f"this run uses {json.dumps(ours, sort_keys=True)}"
            )
        count = max(int(policy.metadata.get("env_steps", 0)), 2)
        self.stats.count = count
        self.stats.mean = policy.obs_mean.copy()
        self.stats.m2 = policy.obs_std**2 * (count - 1)
        return self.layout.flatten(policy.layers)

    def episodes(self) -> list[tuple[Task, int]]:
        """This iteration's tasks and train seeds."""
        k = min(self.cfg.tasks_per_iteration, len(self.tasks))
        picks = self.rng.choice(len(self.tasks), size=k, replace=False)
        out = []
        for j in sorted(picks):
            seed = int(self.rng.integers(0, TRAIN_LIMIT))
            check_train_seeds(seed)
            out.append((self.tasks[j], seed))
        return out

    def rollout(
        self, thetas: npt.NDArray[np.float64]
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """Each candidate's (row of ``thetas``) score over this iteration's episodes — the sum of
        its returns, each task's standardised over the candidates if so configured — and its
        raw summed return; the visited observations update the running statistics."""
        total = np.zeros(thetas.shape[0])
        score = np.zeros(thetas.shape[0])
        for task, seed in self.episodes():
            env = self.envs[task.name]
            obs, _ = env.reset(seed=[seed] * env.num_envs)
            done = np.zeros(env.num_envs, dtype=bool)
            mean, std = self.stats.mean.copy(), self.stats.std
            seen = []
            history = History(self.lags, env.num_envs, self.dim) if len(self.lags) > 1 else None
            while not done.all():
                o = np.asarray(obs, dtype=np.float64)
                seen.append(o[~done])
                x = np.clip((o - mean) / std, -OBS_CLIP, OBS_CLIP)
                if history is not None:
                    x = history.push(x)
                obs, _, terminated, truncated, infos = env.step(self.layout.act(thetas, x))
                self.env_steps += int((~done).sum())
                done |= terminated | truncated
            self.stats.update(np.concatenate(seen))
            returns = np.asarray(infos["episode_return"], dtype=np.float64)
            total += returns
            if self.cfg.cost_weight:
                returns = returns - self.cfg.cost_weight * np.asarray(infos["episode_cost"])
            if self.cfg.standardise_per_task:
                spread = returns.std()
                score += (returns - returns.mean()) / spread if spread > 0 else 0.0
            else:
                score += returns
        return score, total

    def policy(
        self,
        theta: npt.NDArray[np.float64],
        stats: tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]] | None = None,
        **meta: Any,
    ) -> NumpyPolicy:
        """θ with the normalisation ``stats`` (mean, std; default the current ones) as a policy
        file's policy."""
        cfg = self.cfg
        kwargs = cfg.env_kwargs()
        base = kwargs.pop("base_controller", None)
        metadata = {
            "env": kwargs,
            "base_controller": base,
            "suite": self.suite.name,
            "tasks": [t.name for t in self.tasks],
            "suite_fingerprint": self.suite.fingerprint(),
            "trainer": cfg.algo,
            "seed": cfg.seed,
            "command": cfg.command(),
            "config": asdict(cfg),
            **meta,
        }
        layers = [(w.copy(), b.copy()) for w, b in self.layout.layers(theta)]
        mean, std = stats if stats is not None else (self.stats.mean, self.stats.std)
        return NumpyPolicy(layers, mean.copy(), std.copy(), metadata, lags=self.lags)

    def validate_policy(self, policy: NumpyPolicy) -> float:
        """The policy's mean return over the validation split (the suite's overall mean over
        tasks), less ``cost_weight`` × its mean episode cost (the same mean)."""
        result = evaluate(
            policy,
            self.suite,
            "validation",
            tasks=self.cfg.validation_tasks,
            num_threads=self.cfg.num_threads,
            progress=False,
        )
        return validation_score(result, self.cfg.cost_weight)


def train(
    config: TrainConfig | None = None,
    *,
    progress: bool = True,
    log: Callable[[str], None] | None = None,
    **settings: Any,
) -> TrainResult:
    """Trains a policy (see the module docstring); ``settings`` override ``config``'s fields."""
    cfg = config or TrainConfig()
    if settings:
        cfg = TrainConfig(**{**asdict(cfg), **settings})
    cfg.as_tuples()  # fields set to lists after construction
    cfg.check()
    if cfg.algo == "ppo":
        return _train_ppo(cfg, progress, log)
    candidates = 2 * cfg.directions if cfg.algo == "ars" else cfg.population
    t = Trainer(cfg, candidates)
    theta = t.layout.initial(t.rng) if cfg.init is None else t.start_from(cfg.init)
    es = None
    if cfg.algo == "cmaes":
        try:
            import cma  # type: ignore[import-untyped]
        except ImportError:
            raise ConfigError("CMA-ES needs the cma package: pip install 'bekker[train]'") from None
        es = cma.CMAEvolutionStrategy(
            theta,
            cfg.sigma0,
            {"popsize": cfg.population, "seed": cfg.seed + 1, "verbose": -9},
        )
    started = time.perf_counter()
    result = TrainResult(t.policy(theta), cfg)
    result.initial_validation_return = t.validate_policy(result.policy)
    result.best_validation_return = result.initial_validation_return
    bar = Progress(cfg.label(), cfg.iterations, progress, unit="it")
    for it in range(1, cfg.iterations + 1):
        if es is not None:
            xs = np.array(es.ask())
            scores, returns = t.rollout(xs)
            es.tell(list(xs), list(-scores))
            theta = np.asarray(es.mean, dtype=np.float64)
        else:
            delta = t.rng.normal(size=(cfg.directions, t.layout.size))
            thetas = np.concatenate([theta + cfg.noise * delta, theta - cfg.noise * delta])
            scores, returns = t.rollout(thetas)
            plus, minus = scores[: cfg.directions], scores[cfg.directions :]
            order = np.argsort(-np.maximum(plus, minus))[: cfg.top]
            sigma = np.concatenate([plus[order], minus[order]]).std()
            if sigma > 0:
                step = ((plus[order] - minus[order])[:, None] * delta[order]).sum(axis=0)
                theta = theta + cfg.step_size / (cfg.top * sigma) * step
        elapsed = time.perf_counter() - started
        last = it == cfg.iterations or (
            cfg.time_budget_s is not None and elapsed >= cfg.time_budget_s
        )
        val = math.nan
        if it % cfg.eval_every == 0 or last:
            policy = t.policy(theta)
            val = t.validate_policy(policy)
            result.consider(policy, val)
            result.log_validation(log, f"iteration {it}", val, t.env_steps, elapsed)
        row = {
            "iteration": it,
            "env_steps": t.env_steps,
            "wall_s": time.perf_counter() - started,
            # The candidates' mean return per episode of this iteration's tasks.
            "train_return": float(np.mean(returns)) / min(cfg.tasks_per_iteration, len(t.tasks)),
            "validation_return": val,
        }
        result.curve.append(row)
        bar.update(
            it,
            ret=f"{row['train_return']:.0f}",
            val=f"{result.best_validation_return:.0f}",
            steps_per_s=f"{t.env_steps / max(row['wall_s'], 1e-9):.0f}",
        )
        if last:
            break
    bar.close()
    result.env_steps = t.env_steps
    result.wall_s = time.perf_counter() - started
    result.final_policy = t.policy(theta)
    result.policy.metadata.update(
        env_steps=result.env_steps,
        wall_s=round(result.wall_s, 1),
        iterations=len(result.curve),
        validation_return=result.best_validation_return,
        initial_validation_return=result.initial_validation_return,
        first_iterates=first_iterates(result.curve),
        retrain_command=retrain_command(cfg, len(result.curve)),
        machine=machine(),
    )
    return result


def validation_score(result: Any, cost_weight: float = 0.0) -> float:
    """A validation result's score: the mean over its tasks of the episodes' mean return, less
    ``cost_weight`` × their mean cost (steps above the band) — at 0, ``result.overall()["return"]``
    to the bit (the same means in the same order)."""
    scores = [
        np.mean([e.episode_return - cost_weight * e.cost for e in result.by_task(t)])
        for t in result.tasks()
    ]
    return float(np.mean(scores))


def retrain_command(cfg: TrainConfig, iterations: int) -> str:
    """The command that trains the same policy again: ``cfg``'s with the iterations the run
    made and no time budget (a time budget stops a rerun after another number of iterations)."""
    return replace(cfg, iterations=iterations, time_budget_s=None).command()


#: Iterations recorded in a policy's ``first_iterates``.
FIRST_ITERATES = 3


def first_iterates(curve: Sequence[Mapping[str, Any]]) -> list[dict[str, float | None]]:
    """The first :data:`FIRST_ITERATES` rows of a learning curve as (iteration, env steps, the
    candidates' mean return): a run from the same command and seed reproduces them exactly. A
    PPO rollout in which no episode ended has no return (None: JSON's null)."""
    return [
        {
            "iteration": int(r["iteration"]),
            "env_steps": int(r["env_steps"]),
            "train_return": None if math.isnan(r["train_return"]) else float(r["train_return"]),
        }
        for r in curve[:FIRST_ITERATES]
    ]


def machine() -> str:
    """The CPU model and core count of this machine (for a policy's metadata)."""
    model = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            for line in f:
                if line.startswith("model name"):
                    model = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return f"{model}, {os.cpu_count()} cores"


#: PPO's hyper-parameters (Stable-Baselines3's defaults but for the rollout length, the batch,
#: the discount over these 1 800-step episodes, and the initial action noise).
PPO_SETTINGS: dict[str, Any] = {
    "n_steps": 256,
    "batch_size": 1024,
    "learning_rate": 3e-4,
    "gamma": 0.995,
    "gae_lambda": 0.95,
    "ent_coef": 0.0,
}


def _train_ppo(cfg: TrainConfig, progress: bool, log: Callable[[str], None] | None) -> TrainResult:
    """PPO (Stable-Baselines3) on every task of the suite side by side, from train seeds; the
    actor is exported to a :class:`NumpyPolicy` at each validation, the best kept."""
    try:
        from stable_baselines3 import PPO  # type: ignore[import-not-found]
        from stable_baselines3.common.callbacks import (  # type: ignore[import-not-found]
            BaseCallback,
        )
        from stable_baselines3.common.vec_env import (  # type: ignore[import-not-found]
            VecEnvWrapper,
            VecNormalize,
        )
    except ImportError:
        raise ConfigError("PPO needs Stable-Baselines3: pip install 'bekker[sb3]'") from None
    from bekker.sb3 import make_sb3_suite_vec_env

    t = Trainer(cfg, 1)
    kwargs = cfg.env_kwargs()
    base = kwargs.pop("base_controller", None)
    venv = make_sb3_suite_vec_env(
        t.suite,
        cfg.ppo_envs_per_task,
        tasks=[task.name for task in t.tasks],
        num_threads=cfg.num_threads,
        base_controller=base,
        **kwargs,
    )
    if cfg.cost_weight:
        weight = cfg.cost_weight

        class CostPriced(VecEnvWrapper):  # type: ignore[misc]
            """The reward less ``cost_weight`` × the step's cost (1 above the band)."""

            def reset(self) -> Any:
                return self.venv.reset()

            def step_wait(self) -> Any:
                obs, rewards, dones, infos = self.venv.step_wait()
                cost = np.array([info["cost"] for info in infos], dtype=np.float32)
                return obs, rewards - np.float32(weight) * cost, dones, infos

        venv = CostPriced(venv)
    # PPO(seed=) seeds the env too: sub-env i starts at train seed ``seed + i`` and autoresets
    # along its own stream (the adapter refuses seeds outside the train split).
    pi = list(cfg.hidden) if cfg.policy == "mlp" else []
    # A minibatch is at most the rollout (a few sub-envs give fewer than 1024 steps a rollout).
    settings = {
        **PPO_SETTINGS,
        "batch_size": min(PPO_SETTINGS["batch_size"], PPO_SETTINGS["n_steps"] * venv.num_envs),
    }
    model = PPO(
        "MlpPolicy",
        # The observation is normalised by the env; the returns (thousands, the arrival bonus at
        # the end) are scaled for the value function by SB3's running reward normalisation.
        VecNormalize(venv, norm_obs=False, norm_reward=True, gamma=PPO_SETTINGS["gamma"]),
        policy_kwargs={
            "net_arch": {"pi": pi, "vf": [64, 64]},
            "log_std_init": -3.0 if cfg.action_mode == "residual" else -0.5,
        },
        seed=cfg.seed,
        device="cpu",
        verbose=0,
        **settings,
    )
    started = time.perf_counter()
    result = TrainResult(numpy_actor(model, t), cfg)
    result.initial_validation_return = t.validate_policy(result.policy)
    result.best_validation_return = result.initial_validation_return
    rollout_steps = PPO_SETTINGS["n_steps"] * venv.num_envs
    total = math.ceil(cfg.ppo_steps / rollout_steps)
    bar = Progress(cfg.label(), total, progress, unit="rollout")

    class Validate(BaseCallback):  # type: ignore[misc]
        """After each rollout, the curve and the time budget; once PPO has updated on it (at the
        next rollout's start, or after ``learn``), a validation every ``eval_every`` rollouts,
        so that a row's validation is of the policy its rollout trained."""

        def __init__(self) -> None:
            super().__init__()
            self.rollouts = 0
            self.returns: list[float] = []
            self.out_of_time = False

        def _on_step(self) -> bool:
            # The raw returns of the episodes that ended in this rollout.
            for info in self.locals.get("infos", ()):
                if "episode" in info:
                    self.returns.append(float(info["episode"]["r"]))
            return not self.out_of_time  # False stops SB3's learn() at once

        def _on_rollout_start(self) -> None:
            if self.rollouts and self.rollouts % cfg.eval_every == 0:
                validate_last_row(f"rollout {self.rollouts}")

        def _on_rollout_end(self) -> None:
            self.rollouts += 1
            elapsed = time.perf_counter() - started
            result.curve.append(
                {
                    "iteration": self.rollouts,
                    "env_steps": self.num_timesteps,
                    "wall_s": elapsed,
                    "train_return": float(np.mean(self.returns)) if self.returns else math.nan,
                    "validation_return": math.nan,
                }
            )
            self.returns.clear()
            bar.update(
                self.rollouts, val=f"{result.best_validation_return:.0f}", steps=self.num_timesteps
            )
            if cfg.time_budget_s is not None and elapsed >= cfg.time_budget_s:
                self.out_of_time = True

    def validate_last_row(where: str) -> float:
        """Validates the current policy as the last row's (once), keeping it if best."""
        row = result.curve[-1]
        if math.isnan(row["validation_return"]):
            policy = numpy_actor(model, t)
            row["validation_return"] = t.validate_policy(policy)
            result.consider(policy, row["validation_return"])
            elapsed = time.perf_counter() - started
            result.log_validation(
                log, where, row["validation_return"], int(row["env_steps"]), elapsed
            )
        return float(row["validation_return"])

    callback = Validate()
    model.learn(total_timesteps=cfg.ppo_steps, callback=callback)
    bar.close()
    result.env_steps = int(model.num_timesteps)
    if not (result.curve and result.curve[-1]["env_steps"] == result.env_steps):
        # Stopped inside a rollout (the time budget): a row for where it stopped.
        result.curve.append(
            {
                "iteration": callback.rollouts,
                "env_steps": result.env_steps,
                "wall_s": time.perf_counter() - started,
                "train_return": math.nan,
                "validation_return": math.nan,
            }
        )
    validate_last_row(f"rollout {callback.rollouts} (the end)")
    result.final_policy = numpy_actor(model, t)
    result.wall_s = time.perf_counter() - started
    meta = {
        "env_steps": result.env_steps,
        "wall_s": round(result.wall_s, 1),
        "validation_return": result.best_validation_return,
        "initial_validation_return": result.initial_validation_return,
        "ppo": settings,
        "first_iterates": first_iterates(result.curve),
        # The rollouts it trained on, without the time budget (whole rollouts: the same ones
        # again; a run stopped by its budget took one step of a rollout it did not train on).
        "retrain_command": replace(
            cfg, ppo_steps=callback.rollouts * rollout_steps, time_budget_s=None
        ).command(),
        "machine": machine(),
    }
    result.policy.metadata.update(meta)
    return result


#: The scale the exported actor's inputs are divided by: the env's normalised observations stay
#: within ±14, so they are never clipped at the policy's ±5 (see :func:`numpy_actor`).
_ACTOR_INPUT_SCALE = 10.0


def numpy_actor(model: Any, t: Trainer) -> NumpyPolicy:
    """Stable-Baselines3's MLP actor (its deterministic action: the mean, tanh hidden layers) as a
    :class:`NumpyPolicy`, so it evaluates without torch. Its inputs are divided by
    :data:`_ACTOR_INPUT_SCALE` and its first layer's weights multiplied by it."""
    import torch  # type: ignore[import-not-found]

    layers = []
    modules = [m for m in model.policy.mlp_extractor.policy_net if isinstance(m, torch.nn.Linear)]
    for m in [*modules, model.policy.action_net]:
        layers.append(
            (
                m.weight.detach().cpu().numpy().astype(np.float64),
                m.bias.detach().cpu().numpy().astype(np.float64),
            )
        )
    w0, b0 = layers[0]
    layers[0] = (w0 * _ACTOR_INPUT_SCALE, b0)
    policy = t.policy(
        np.zeros(t.layout.size), (np.zeros(t.dim), np.full(t.dim, _ACTOR_INPUT_SCALE))
    )
    return NumpyPolicy(
        layers, policy.obs_mean, policy.obs_std, {**policy.metadata, "trainer": "ppo"}
    )


def write_outputs(result: TrainResult, out_dir: str) -> list[str]:
    """``policy.npz``, ``learning_curve.csv`` / ``.png`` and ``train.json`` into ``out_dir``."""
    os.makedirs(out_dir, exist_ok=True)
    paths = []
    path = os.path.join(out_dir, "policy.npz")
    result.policy.save(path)
    paths.append(path)
    path = os.path.join(out_dir, "learning_curve.csv")
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, fieldnames=list(result.curve[0]))
        w.writeheader()
        w.writerows(result.curve)
    paths.append(path)
    path = os.path.join(out_dir, "train.json")
    with open(path, "w", encoding="utf-8") as f:
        json.dump(
            {
                "config": asdict(result.config),
                "env_steps": result.env_steps,
                "wall_s": result.wall_s,
                "iterations": len(result.curve),
                "initial_validation_return": result.initial_validation_return,
                "best_validation_return": result.best_validation_return,
                "bekker_version": _native.__version__,
            },
            f,
            indent=2,
        )
    paths.append(path)
    png = os.path.join(out_dir, "learning_curve.png")
    _plot_curve(result, png)
    paths.append(png)
    return paths


def _plot_curve(result: TrainResult, path: str) -> None:
    """Validation return (top) and the candidates' mean training return (bottom) against env
    steps."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps = np.array([r["env_steps"] for r in result.curve]) / 1e6
    train_ret = np.array([r["train_return"] for r in result.curve])
    val = np.array([r["validation_return"] for r in result.curve])
    fig, (top, bottom) = plt.subplots(
        2, 1, figsize=(8, 6), layout="constrained", sharex=True, height_ratios=(3, 2)
    )
    ok = np.isfinite(val)
    top.plot(
        np.concatenate([[0.0], steps[ok]]),
        np.concatenate([[result.initial_validation_return], val[ok]]),
        "o-",
        label="validation: mean return over the suite's tasks",
    )
    top.axhline(result.initial_validation_return, color="k", lw=0.8, ls="--", label="at the start")
    top.axhline(
        result.best_validation_return,
        color="tab:green",
        lw=0.8,
        ls=":",
        label="best (the policy kept)",
    )
    top.set_ylabel("validation return")
    top.set_title(f"{result.config.label()} (seed {result.config.seed})")
    top.grid(alpha=0.3)
    top.legend(fontsize=8)
    ended = np.isfinite(train_ret)
    bottom.plot(steps[ended], train_ret[ended], lw=0.6, color="tab:gray")
    bottom.set_ylabel(
        "train return per episode\n"
        + (
            "(the episodes ended in each rollout)"
            if result.config.algo == "ppo"
            else "(this iteration's tasks)"
        )
    )
    bottom.set_xlabel("env steps (millions)")
    bottom.grid(alpha=0.3)
    fig.savefig(path, dpi=110)
    plt.close(fig)
