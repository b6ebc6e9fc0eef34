"""The benchmark: named, versioned suites of traction tasks with held-out seeds, an evaluator for
any policy on the Rust vector env, and a leaderboard (Markdown, CSV, plot).

``traction-v1`` (:data:`TRACTION_V1`) has eight tasks, every one a 5 m drive within 240 s at a
commanded speed drawn per episode from 150–250 m/h (the paper's 200 m/h ± 25%):

==============  ================================================================================
task            terrain (drawn per seed)
==============  ================================================================================
``flat``        level ground
``slope-4``     the whole rover on a 4° incline
``slope-8``     the paper's 8° incline (about 37% slip needed)
``slope-12``    a 12° incline (about 54% slip needed)
``ditch``       the paper's ditch: 0.10 m deep, 0.60 m wide, 30° walls, 1 m ahead
``step``        a single step 1.5 m ahead, 4–7 cm high (drawn), 45° face
``soft-patch``  level ground with 2 m of soft soil (c = 50 Pa, kφ = 3·10⁵, φ = 30°) from 1.5 m
``rough``       the ``rough`` scenario's terrain (roughness and rocks), wide soil ranges
==============  ================================================================================

The soil of the first seven is drawn near ``lunar-nominal`` (cohesion 130–250 Pa, friction angle
33–37°, K 0.015–0.022 m); the rough task draws it as the ``rough`` scenario does (100–800 Pa,
30–40°, 0.012–0.036 m).

**Seed splits.** Each task's episodes are the resets ``reset(seed=s)`` of its scenario. The
**test** split is seeds 2 000 000 + [0, n_test) (8 per task, 60 for ``rough``), the
**validation** split 1 000 000 + [0, n_val) (4 per task, 20 for ``rough``), and the **train** split
is every seed below 1 000 000. The trainers draw only train seeds (:func:`check_train_seeds`
refuses the others), and results are reported on the test split.

**Metrics** (per task, and overall as the mean over the tasks, each task weighing the same):
goal rate; energy per metre (the task's E⁺ over its furthest distances, both summed over its
episodes); slip excess (the mean of max(\\|λ\\| − \\|λ_need\\|, 0) over the rims' travel: slip
beyond what the terrain needs); slip spread (time mean of mean \\|λᵢ − λ̄\\|); peak slip (after
the first 10 s); time to goal (over the episodes that reach it); return. 95% confidence intervals
are percentile bootstraps over the seeds (stratified by task for the overall means; 2 000
resamples, seeded).

**Engineering score** (:func:`engineering_order`): goal rate first, then energy per metre, then
slip excess, each compared at a resolution below which two policies tie on it: 0.02 of goal rate
(about one test episode in the overall mean), 2% of energy per metre, 0.002 of slip excess.
The v1 reward is built so that mean return orders policies the same way (a test checks it on
the reference policies below).

Anything a user has can be evaluated (:func:`resolve_policy`): a baseline controller's name or
JSON config, a reference policy's name (:data:`REFERENCE_POLICIES`), a policy file
(:func:`bekker.load_policy`), a Stable-Baselines3 model (an object with ``predict``, or a ``.zip``
path with SB3 installed), or a Python callable taking one observation or a batch. Each task runs
as one :class:`~bekker.RoverVectorEnv` with one sub-env per seed, ``DISABLED`` autoreset (an ended
sub-env is frozen and costs no physics), until every episode has ended.
"""

from __future__ import annotations

import csv
import hashlib
import json
import math
import os
import sys
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt
from gymnasium.vector import AutoresetMode

from bekker import _native, baselines
from bekker.envs import RoverVectorEnv, _resolve_controller, resolve_scenario
from bekker.errors import ConfigError, InputError
from bekker.policies import NumpyPolicy, load_policy

__all__ = [
    "REFERENCE_POLICIES",
    "SPLITS",
    "SUITES",
    "TRACTION_V1",
    "EpisodeResult",
    "Result",
    "Suite",
    "Task",
    "check_train_seeds",
    "engineering_order",
    "evaluate",
    "leaderboard_markdown",
    "resolve_policy",
    "write_leaderboard",
]

SPLITS: tuple[str, ...] = ("train", "validation", "test")
#: First seed of each held-out split; the train split is every seed below the lowest.
SPLIT_BASE: dict[str, int] = {"validation": 1_000_000, "test": 2_000_000}
TRAIN_LIMIT = 1_000_000

_SPEED_RANGE = [150.0 / 3600.0, 250.0 / 3600.0]
_MILD_SOIL = {
    "terrain.soil.cohesion_pa": [130.0, 250.0],
    "terrain.soil.friction_angle_deg": [33.0, 37.0],
    "terrain.soil.shear_modulus_m": [0.015, 0.022],
}
_EPISODE = {"goal_distance_m": 5.0, "time_limit_s": 240.0}


@dataclass(frozen=True)
class Task:
    """One task of a suite: a scenario (a mapping, as :class:`~bekker.RoverEnv` takes) whose
    resets with the split's seeds are its episodes."""

    name: str
    description: str
    scenario: Mapping[str, Any]
    test_seeds: int
    validation_seeds: int

    def seeds(self, split: str) -> range:
        """The task's seeds of ``split`` (``validation`` or ``test``)."""
        if split not in SPLIT_BASE:
            raise InputError(f"split {split!r}: the held-out splits are validation and test")
        n = self.test_seeds if split == "test" else self.validation_seeds
        return range(SPLIT_BASE[split], SPLIT_BASE[split] + n)


@dataclass(frozen=True)
class Suite:
    """A named, versioned set of tasks."""

    name: str
    description: str
    tasks: tuple[Task, ...]

    def task(self, name: str) -> Task:
        """The task called ``name``."""
        for t in self.tasks:
            if t.name == name:
                return t
        names = ", ".join(t.name for t in self.tasks)
        raise InputError(f"suite {self.name} has no task {name!r}; its tasks: {names}")

    def fingerprint(self) -> str:
        """A short hash of the suite's definition (it keys cached results)."""
        text = json.dumps(
            [(t.name, dict(t.scenario), t.test_seeds, t.validation_seeds) for t in self.tasks],
            sort_keys=True,
        )
        return hashlib.sha256(text.encode()).hexdigest()[:12]


def _task(
    name: str, description: str, base: str, test: int = 8, val: int = 4, **sections: Any
) -> Task:
    ranges = {"control.commanded_speed_m_s": _SPEED_RANGE, **_MILD_SOIL}
    ranges.update(sections.pop("extra_ranges", {}))
    scenario = {"base": base, "episode": _EPISODE, **sections}
    if base != "rough":
        scenario["randomization"] = {"ranges": ranges}
    return Task(name, description, scenario, test, val)


#: The traction suite, version 1 (see the module docstring).
TRACTION_V1 = Suite(
    "traction-v1",
    "a 5 m drive at 150–250 m/h on flat ground, 4°, 8° and 12° slopes, the paper's ditch, a step, "
    "a soft patch and rough terrain, soil drawn per seed",
    (
        _task("flat", "level ground", "flat"),
        *(
            _task(
                f"slope-{a}",
                f"the whole rover on a {a}° incline",
                "paper-slope",
                terrain={"profile": {"family": "slope", "run_in_m": -1.0, "angle_deg": a}},
            )
            for a in (4, 8, 12)
        ),
        _task("ditch", "the paper's ditch: 0.10 m deep, 0.60 m wide, 30° walls", "paper-ditch"),
        _task(
            "step",
            "a single step 1.5 m ahead, 4–7 cm high, 45° face",
            "flat",
            terrain={"profile": {"family": "step", "start_m": 1.5, "face_angle_deg": 45.0}},
            extra_ranges={"terrain.profile.height_m": [0.04, 0.07]},
        ),
        _task(
            "soft-patch",
            "2 m of soft soil from 1.5 m",
            "flat",
            terrain={
                "patches": [
                    {
                        "x_start_m": 1.5,
                        "x_end_m": 3.5,
                        "soil": {
                            "cohesion_pa": 50.0,
                            "k_phi": 300000.0,
                            "friction_angle_deg": 30.0,
                        },
                    }
                ]
            },
        ),
        _task("rough", "rough terrain with rocks, wide soil ranges", "rough", test=60, val=20),
    ),
)

#: The suites by name.
SUITES: dict[str, Suite] = {TRACTION_V1.name: TRACTION_V1}


def get_suite(suite: str | Suite) -> Suite:
    """A suite by name (or the suite itself)."""
    if isinstance(suite, Suite):
        return suite
    if suite not in SUITES:
        raise InputError(f"unknown suite {suite!r}; known: {', '.join(SUITES)}")
    return SUITES[suite]


def check_train_seeds(first_seed: int, count: int = 1) -> None:
    """Raises unless seeds ``first_seed`` … ``first_seed + count − 1`` are all train seeds (below
    1 000 000, so no held-out episode is ever drawn by training code)."""
    if first_seed < 0 or first_seed + count > TRAIN_LIMIT:
        raise InputError(
            f"seeds {first_seed}…{first_seed + count - 1} are not train seeds: training draws only "
            f"seeds in [0, {TRAIN_LIMIT}); the validation and test splits start at "
            f"{SPLIT_BASE['validation']} and {SPLIT_BASE['test']}"
        )


# ------------------------------------------------------------------------------------------------
# policies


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

    def __call__(self, obs: npt.NDArray[np.float32]) -> npt.NDArray[np.float64]:
        return self.speed_hold(self.physical(obs), 2.0)


def _constant(value: float) -> Callable[[RoverVectorEnv], Actor]:
    def make(env: RoverVectorEnv) -> Actor:
        return lambda obs: np.full((env.num_envs, 3), value)

    return make


#: The scripted reference policies that bound and probe the reward: no torque, full torque on
#: every wheel, a back-and-forth shuttle and a speed hold at twice the commanded speed.
REFERENCE_POLICIES: dict[str, tuple[str, Callable[[RoverVectorEnv], Actor]]] = {
    "zero_torque": ("no torque at all", _constant(0.0)),
    "full_torque": ("the full 5 N·m on every wheel from the start", _constant(1.0)),
    "shuttle": ("8 s forward at the commanded speed, 1 s back at full torque, repeated", _Shuttle),
    "overspeed": ("a speed hold at twice the commanded speed", _Overspeed),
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
        return policy
    if isinstance(policy, NumpyPolicy):
        kwargs = {**policy.env_kwargs(), **env_kwargs}
        return PolicySpec(label or "policy", lambda env: policy, kwargs)
    if isinstance(policy, (str, os.PathLike)):
        text = os.fspath(policy)
        if text in REFERENCE_POLICIES:
            return PolicySpec(label or text, REFERENCE_POLICIES[text][1], env_kwargs, key=text)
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
        "policy name, a .npz policy file, an SB3 model or a callable"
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
    config = _resolve_controller(spec, "policy")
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


# ------------------------------------------------------------------------------------------------
# evaluation


@dataclass(frozen=True)
class EpisodeResult:
    """One episode's outcome."""

    task: str
    seed: int
    end_reason: str
    episode_return: float
    time_s: float
    furthest_m: float
    energy_j: float
    slip_excess: float
    slip_spread: float
    peak_slip: float
    mean_needed_slip: float
    obs_clipped: int
    #: The return's terms summed over the episode (``progress``, ``arrival``, ...).
    reward_terms: dict[str, float] = field(default_factory=dict)

    @property
    def goal(self) -> bool:
        """The episode reached the goal."""
        return self.end_reason == "goal"

    @property
    def energy_per_m(self) -> float:
        """E⁺ over the furthest distance, J/m (NaN below 1 mm)."""
        return self.energy_j / self.furthest_m if self.furthest_m > 1e-3 else math.nan

    @property
    def time_to_goal_s(self) -> float:
        """Time to the goal, s (NaN unless reached)."""
        return self.time_s if self.goal else math.nan


#: The metrics of a summary, in leaderboard order, with their labels and formats.
METRICS: dict[str, tuple[str, str]] = {
    "goal_rate": ("goal rate", ".2f"),
    "energy_per_m": ("J/m", ".1f"),
    "slip_excess": ("slip excess", ".3f"),
    "slip_spread": ("slip spread", ".3f"),
    "peak_slip": ("peak slip", ".2f"),
    "time_to_goal_s": ("time to goal s", ".0f"),
    "return": ("return", ".0f"),
}


def _task_stats(episodes: Sequence[EpisodeResult]) -> dict[str, float]:
    """The metrics of one task's episodes (NaN where undefined)."""
    furthest = sum(e.furthest_m for e in episodes)
    reached = [e.time_s for e in episodes if e.goal]
    return {
        "goal_rate": float(np.mean([e.goal for e in episodes])),
        "energy_per_m": sum(e.energy_j for e in episodes) / furthest
        if furthest > 1e-3
        else math.nan,
        "slip_excess": float(np.mean([e.slip_excess for e in episodes])),
        "slip_spread": float(np.mean([e.slip_spread for e in episodes])),
        "peak_slip": float(np.mean([e.peak_slip for e in episodes])),
        "time_to_goal_s": float(np.mean(reached)) if reached else math.nan,
        "return": float(np.mean([e.episode_return for e in episodes])),
    }


def _overall(per_task: Iterable[dict[str, float]]) -> dict[str, float]:
    """The mean over the tasks of each metric (NaN if any task's is NaN; time to goal over the
    tasks that have one)."""
    rows = list(per_task)
    out = {}
    for k in METRICS:
        values = np.array([r[k] for r in rows])
        if k == "time_to_goal_s":
            finite = values[np.isfinite(values)]
            out[k] = float(finite.mean()) if finite.size else math.nan
        else:
            out[k] = float(values.mean())
    return out


BOOTSTRAP_RESAMPLES = 2000


def _resampled_stats(
    episodes: Sequence[EpisodeResult], rng: np.random.Generator, resamples: int
) -> dict[str, npt.NDArray[np.float64]]:
    """:func:`_task_stats` of ``resamples`` bootstrap resamples of ``episodes``, vectorised: one
    array of ``resamples`` values per metric."""
    n = len(episodes)
    idx = rng.integers(0, n, (resamples, n))

    def column(f: Callable[[EpisodeResult], float]) -> npt.NDArray[np.float64]:
        return np.array([f(e) for e in episodes], dtype=np.float64)[idx]

    goal = column(lambda e: float(e.goal))
    furthest = column(lambda e: e.furthest_m).sum(axis=1)
    energy = column(lambda e: e.energy_j).sum(axis=1)
    reached = goal.sum(axis=1)
    time_sum = (column(lambda e: e.time_s) * goal).sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return {
            "goal_rate": goal.mean(axis=1),
            "energy_per_m": np.where(furthest > 1e-3, energy / furthest, np.nan),
            "slip_excess": column(lambda e: e.slip_excess).mean(axis=1),
            "slip_spread": column(lambda e: e.slip_spread).mean(axis=1),
            "peak_slip": column(lambda e: e.peak_slip).mean(axis=1),
            "time_to_goal_s": np.where(reached > 0, time_sum / np.maximum(reached, 1), np.nan),
            "return": column(lambda e: e.episode_return).mean(axis=1),
        }


@dataclass
class Result:
    """A policy's episodes on a suite's split, and their summary."""

    label: str
    suite: str
    split: str
    episodes: list[EpisodeResult]
    wall_s: float = 0.0
    env_steps: int = 0

    def tasks(self) -> list[str]:
        """The task names, in suite order."""
        return list(dict.fromkeys(e.task for e in self.episodes))

    def by_task(self, task: str) -> list[EpisodeResult]:
        """The episodes of ``task``."""
        return [e for e in self.episodes if e.task == task]

    def task_metrics(self, task: str) -> dict[str, float]:
        """The metrics of one task."""
        return _task_stats(self.by_task(task))

    def overall(self) -> dict[str, float]:
        """The mean over the tasks of each metric."""
        return _overall(self.task_metrics(t) for t in self.tasks())

    def confidence_intervals(
        self, task: str | None = None, resamples: int = BOOTSTRAP_RESAMPLES
    ) -> dict[str, tuple[float, float]]:
        """95% percentile-bootstrap intervals of a task's metrics (``task``) or of the overall
        means (stratified by task), from a fixed seed."""
        rng = np.random.default_rng(20261215)
        names = [task] if task is not None else self.tasks()
        draws = [_resampled_stats(self.by_task(t), rng, resamples) for t in names]
        out = {}
        for k in METRICS:
            stacked = np.stack([d[k] for d in draws])  # tasks × resamples
            if k == "time_to_goal_s":
                finite = np.isfinite(stacked)
                counts = finite.sum(axis=0)
                total = np.where(finite, stacked, 0.0).sum(axis=0)
                values = np.where(counts > 0, total / np.maximum(counts, 1), np.nan)
            else:
                values = stacked.mean(axis=0)
            v = values[np.isfinite(values)]
            out[k] = (
                (float(np.percentile(v, 2.5)), float(np.percentile(v, 97.5)))
                if v.size
                else (math.nan, math.nan)
            )
        return out

    def to_json(self) -> dict[str, Any]:
        """The result as JSON-able data (what the cache stores)."""
        return {
            "label": self.label,
            "suite": self.suite,
            "split": self.split,
            "wall_s": self.wall_s,
            "env_steps": self.env_steps,
            "episodes": [e.__dict__ for e in self.episodes],
        }

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> Result:
        """The inverse of :meth:`to_json`."""
        return cls(
            data["label"],
            data["suite"],
            data["split"],
            [EpisodeResult(**e) for e in data["episodes"]],
            data.get("wall_s", 0.0),
            data.get("env_steps", 0),
        )


def _with_soil(scenario: Mapping[str, Any], soil: str | Mapping[str, Any] | None) -> dict[str, Any]:
    """``scenario`` with its base soil replaced by ``soil`` and no soil drawn per seed (the soil
    patches, as the soft patch's, stay)."""
    out = json.loads(json.dumps(scenario))
    if soil is None:
        return dict(out)
    spec = {"preset": soil} if isinstance(soil, str) else dict(soil)
    if "randomization" not in out:
        # A built-in's own ranges (the rough scenario's): start from them, less the soil's.
        base = resolve_scenario(out["base"]) if "base" in out else {}
        out["randomization"] = {"ranges": dict(base.get("randomization", {}).get("ranges", {}))}
    ranges = out["randomization"]["ranges"]
    out["randomization"]["ranges"] = {
        k: v for k, v in ranges.items() if not k.startswith("terrain.soil.")
    }
    out.setdefault("terrain", {})["soil"] = spec
    return dict(out)


def _merge(base: dict[str, Any], patch: Mapping[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for k, v in patch.items():
        out[k] = _merge(out[k], v) if isinstance(v, Mapping) and isinstance(out.get(k), dict) else v
    return out


class _Progress:
    """A progress bar (tqdm on stderr) over the tasks' simulated time, with the goals reached —
    or, with another ``unit``, over a trainer's iterations; ``update`` takes the amount done."""

    def __init__(self, label: str, total: float, enabled: bool, unit: str = "sim-s") -> None:
        self.bar = None
        if enabled:
            from tqdm import tqdm

            self.bar = tqdm(
                total=round(total),
                desc=f"{label:>24s}",
                unit=unit,
                file=sys.stderr,
                leave=True,
                dynamic_ncols=True,
                # Into a log file, a line every 10 s rather than every 0.1 s.
                mininterval=0.1 if sys.stderr.isatty() else 10.0,
            )

    def update(self, done: float, **postfix: Any) -> None:
        if self.bar is not None:
            self.bar.update(max(0, round(done) - self.bar.n))
            self.bar.set_postfix(postfix, refresh=False)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def run_episodes(
    policy: PolicySpec,
    task: Task,
    seeds: Sequence[int],
    *,
    soil: str | Mapping[str, Any] | None = None,
    num_threads: int = 0,
    on_step: Callable[[float, int, int, int], None] | None = None,
) -> tuple[list[EpisodeResult], int]:
    """The episodes of ``task`` reset with ``seeds`` (one sub-env each, on one
    :class:`~bekker.RoverVectorEnv` with ``DISABLED`` autoreset), driven by ``policy`` until every
    one has ended; returns them and the env steps taken. :func:`evaluate` runs each task's split
    through it, and :mod:`bekker.distributed` runs shards of it on other machines: an episode
    depends only on its task, seed and policy, not on the other sub-envs beside it.

    ``on_step(sim_s, goals, num_envs, env_steps)`` is called every 20 steps and at the end.
    """
    kwargs = dict(policy.env_kwargs)
    base_controller = kwargs.pop("base_controller", None)
    scenario = _merge(_with_soil(task.scenario, soil), kwargs)
    seeds = list(seeds)
    if not seeds:
        return [], 0
    env = RoverVectorEnv(
        scenario,
        len(seeds),
        num_threads=num_threads,
        autoreset_mode=AutoresetMode.DISABLED,
        base_controller=base_controller,
    )
    actor = policy.make(env)
    consecutive = seeds == list(range(seeds[0], seeds[0] + len(seeds)))
    obs, _ = env.reset(seed=seeds[0] if consecutive else seeds)
    done = np.zeros(env.num_envs, dtype=bool)
    infos: dict[str, Any] = {}
    steps = 0
    total_steps = 0
    while not done.all():
        actions = np.asarray(actor(obs), dtype=np.float64)
        obs, _, terminated, truncated, infos = env.step(actions)
        total_steps += int((~done).sum())
        done |= terminated | truncated
        steps += 1
        if on_step is not None and (steps % 20 == 0 or done.all()):
            goals = int((infos["end_reason"] == "goal").sum())
            on_step(float(np.max(infos["time_s"])), goals, env.num_envs, total_steps)
    episodes = [
        EpisodeResult(
            task=task.name,
            seed=int(seed),
            end_reason=str(infos["end_reason"][i]),
            episode_return=float(infos["episode_return"][i]),
            time_s=float(infos["time_s"][i]),
            furthest_m=float(infos["episode_furthest_m"][i]),
            energy_j=float(infos["episode_energy_j"][i]),
            slip_excess=float(infos["episode_slip_excess"][i]),
            slip_spread=float(infos["episode_slip_spread"][i]),
            peak_slip=float(np.max(infos["episode_peak_slip"][i])),
            mean_needed_slip=float(infos["episode_mean_needed_slip"][i]),
            obs_clipped=int(infos["episode_obs_clipped"][i]),
            reward_terms={
                k[len("episode_reward_") :]: float(infos[k][i])
                for k in infos
                if k.startswith("episode_reward_")
            },
        )
        for i, seed in enumerate(seeds)
    ]
    env.close()
    return episodes, total_steps


def evaluate(
    policy: Any,
    suite: str | Suite = TRACTION_V1,
    split: str = "test",
    *,
    tasks: Sequence[str] | None = None,
    num_threads: int = 0,
    label: str | None = None,
    progress: bool = True,
    soil: str | Mapping[str, Any] | None = None,
    **env_kwargs: Any,
) -> Result:
    """Evaluates ``policy`` (anything :func:`resolve_policy` takes) on every task of ``suite``
    (or those named in ``tasks``) over the seeds of ``split``, on the Rust vector env.

    ``env_kwargs`` are env options the policy needs (``observation``, ``control={"action_mode":
    "residual"}``, ``base_controller``); a policy file brings its own. ``soil`` (a preset name or
    a soil mapping) replaces every task's soil and its drawn soil ranges — a held-out soil for a
    policy trained on the suite's (e.g. ``"regolith-simulant"``).
    """
    spec = resolve_policy(policy, label=label, **env_kwargs)
    s = get_suite(suite)
    chosen = [s.task(t) for t in tasks] if tasks is not None else list(s.tasks)
    episodes: list[EpisodeResult] = []
    started = time.perf_counter()
    total_steps = 0
    total_time = sum(float(t.scenario["episode"]["time_limit_s"]) for t in chosen)
    bar = _Progress(spec.label, total_time, progress)
    elapsed_sim = 0.0
    for task in chosen:
        seeds = task.seeds(split)

        def on_step(
            sim: float,
            goals: int,
            n: int,
            steps_done: int,
            name: str = task.name,
            sim_before: float = elapsed_sim,
            steps_before: int = total_steps,
        ) -> None:
            rate = (steps_before + steps_done) / max(time.perf_counter() - started, 1e-9)
            bar.update(sim_before + sim, task=name, goals=f"{goals}/{n}", steps_per_s=f"{rate:.0f}")

        task_episodes, steps_done = run_episodes(
            spec, task, seeds, soil=soil, num_threads=num_threads, on_step=on_step
        )
        episodes += task_episodes
        total_steps += steps_done
        elapsed_sim += float(task.scenario["episode"]["time_limit_s"])
        bar.update(elapsed_sim)
    bar.close()
    return Result(spec.label, s.name, split, episodes, time.perf_counter() - started, total_steps)


# ------------------------------------------------------------------------------------------------
# the engineering score and the leaderboard

#: The resolutions of :func:`engineering_order`: goal rate (absolute), energy per metre
#: (relative), slip excess (absolute).
RESOLUTION = {"goal_rate": 0.02, "energy_per_m": 0.02, "slip_excess": 0.002}


def engineering_order(a: Mapping[str, float], b: Mapping[str, float]) -> int:
    """+1 if summary ``a`` is better than ``b`` by the engineering score, −1 if worse, 0 if they
    tie (see the module docstring): goal rate first, then energy per metre, then slip excess,
    each decided only by a difference above its resolution. An undefined energy per metre (no
    distance covered) counts as worse than any."""
    if abs(a["goal_rate"] - b["goal_rate"]) > RESOLUTION["goal_rate"]:
        return 1 if a["goal_rate"] > b["goal_rate"] else -1
    ea, eb = (math.inf if math.isnan(x) else x for x in (a["energy_per_m"], b["energy_per_m"]))
    if ea != eb and not (
        math.isfinite(ea)
        and math.isfinite(eb)
        and abs(ea - eb) <= RESOLUTION["energy_per_m"] * min(ea, eb)
    ):
        return 1 if ea < eb else -1
    if abs(a["slip_excess"] - b["slip_excess"]) > RESOLUTION["slip_excess"]:
        return 1 if a["slip_excess"] < b["slip_excess"] else -1
    return 0


def _fmt(value: float, spec: str) -> str:
    return "—" if value is None or not math.isfinite(value) else format(value, spec)


def leaderboard_markdown(results: Sequence[Result], *, per_task: bool = True) -> str:
    """The leaderboard: overall metrics with 95% intervals (rows ordered by mean return), then a
    per-task table of goal rate · J/m · slip excess."""
    rows = sorted(results, key=lambda r: -r.overall()["return"])
    head = ["policy", *(label for label, _ in METRICS.values()), "env steps", "wall s"]
    lines = [
        "| " + " | ".join(head) + " |",
        "|---|" + "---:|" * (len(head) - 1),
    ]
    for r in rows:
        o = r.overall()
        ci = r.confidence_intervals()
        cells = [r.label]
        for k, (_, spec) in METRICS.items():
            lo, hi = ci[k]
            cell = _fmt(o[k], spec)
            if k in ("goal_rate", "energy_per_m", "return") and math.isfinite(lo):
                cell += f" [{_fmt(lo, spec)}, {_fmt(hi, spec)}]"
            cells.append(cell)
        cells += [f"{r.env_steps:,}", f"{r.wall_s:.0f}"]
        lines.append("| " + " | ".join(cells) + " |")
    if per_task and rows:
        tasks = rows[0].tasks()
        lines += [
            "",
            "| policy | " + " | ".join(tasks) + " |",
            "|---|" + "---|" * len(tasks),
        ]
        for r in rows:
            cells = []
            for t in tasks:
                m = r.task_metrics(t)
                cells.append(
                    f"{_fmt(m['goal_rate'], '.2f')} · {_fmt(m['energy_per_m'], '.1f')} · "
                    f"{_fmt(m['slip_excess'], '.3f')}"
                )
            lines.append(f"| {r.label} | " + " | ".join(cells) + " |")
        headroom = _headroom(rows)
        if headroom:
            lines += ["", headroom]
    return "\n".join(lines)


def _headroom(results: Sequence[Result]) -> str:
    """One line: how much less energy per metre ``energy_optimal`` spends than the SMC, per task
    (empty unless both rows are there)."""
    by_label = {r.label: r for r in results}
    smc, best = by_label.get("smc"), by_label.get("energy_optimal")
    if smc is None or best is None:
        return ""
    parts = []
    for t in smc.tasks():
        a, b = smc.task_metrics(t)["energy_per_m"], best.task_metrics(t)["energy_per_m"]
        parts.append(f"{t} {_fmt(100 * (a - b) / a, '+.2f')}%")
    return "energy_optimal's headroom over the SMC (its saving in J/m): " + ", ".join(parts)


def write_leaderboard(
    results: Sequence[Result], out_dir: str | os.PathLike[str], *, plot: bool = True
) -> list[str]:
    """Writes ``leaderboard.md``, ``leaderboard.csv`` (every metric with its interval, per task
    and overall, per policy), ``episodes.csv`` and, with ``plot``, ``leaderboard.png`` into
    ``out_dir``; returns the paths."""
    out = os.fspath(out_dir)
    os.makedirs(out, exist_ok=True)
    paths = []
    md = os.path.join(out, "leaderboard.md")
    with open(md, "w", encoding="utf-8") as f:
        r0 = results[0]
        f.write(f"# {r0.suite}, {r0.split} split\n\n")
        f.write(leaderboard_markdown(results) + "\n")
    paths.append(md)
    summary = os.path.join(out, "leaderboard.csv")
    with open(summary, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        header = ["policy", "task"]
        for k in METRICS:
            header += [k, f"{k}_ci_low", f"{k}_ci_high"]
        w.writerow(header)
        for r in results:
            for t in [*r.tasks(), None]:
                m = r.overall() if t is None else r.task_metrics(t)
                ci = r.confidence_intervals(t)
                row: list[Any] = [r.label, t or "overall"]
                for k in METRICS:
                    row += [f"{m[k]:.6g}", f"{ci[k][0]:.6g}", f"{ci[k][1]:.6g}"]
                w.writerow(row)
    paths.append(summary)
    episodes = os.path.join(out, "episodes.csv")
    with open(episodes, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        fields = [k for k in EpisodeResult.__dataclass_fields__ if k != "reward_terms"]
        terms = sorted({k for r in results for e in r.episodes for k in e.reward_terms})
        w.writerow(["policy", *fields, "energy_per_m", *(f"reward_{k}" for k in terms)])
        for r in results:
            for e in r.episodes:
                w.writerow(
                    [r.label, *(getattr(e, k) for k in fields), f"{e.energy_per_m:.6g}"]
                    + [f"{e.reward_terms.get(k, math.nan):.6g}" for k in terms]
                )
    paths.append(episodes)
    if plot:
        png = os.path.join(out, "leaderboard.png")
        _plot(results, png)
        paths.append(png)
    return paths


def _plot(results: Sequence[Result], path: str) -> None:
    """Energy per metre against goal rate (overall, with 95% intervals, log scale), and each
    task's energy per metre relative to the SMC's (or the first row's)."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:  # pragma: no cover - matplotlib is a dev dependency and the plots extra
        raise ConfigError(
            "the plot needs matplotlib (pip install 'bekker[plots]'); or --no-plot"
        ) from None
    fig, (ax, bars) = plt.subplots(1, 2, figsize=(15, 6), layout="constrained")
    points = []
    for k, r in enumerate(results):
        o = r.overall()
        x, y = o["goal_rate"], o["energy_per_m"]
        if not (math.isfinite(x) and math.isfinite(y)):
            continue
        ci = r.confidence_intervals()
        color = f"C{k % 10}"
        ax.errorbar(
            x,
            y,
            xerr=[[x - ci["goal_rate"][0]], [ci["goal_rate"][1] - x]],
            yerr=[[y - ci["energy_per_m"][0]], [ci["energy_per_m"][1] - y]],
            fmt="o",
            capsize=3,
            color=color,
            label=r.label,
        )
        points.append((y, x, r.label, color))
    # Labels in a column at the right, linked to their points, so close points stay readable.
    points.sort(reverse=True)
    if points:
        ys = np.geomspace(max(p[0] for p in points), min(p[0] for p in points), len(points))
        for (y, x, label, color), ty in zip(points, ys, strict=True):
            ax.annotate(
                label,
                (x, y),
                xytext=(1.04, ty),
                textcoords=("axes fraction", "data"),
                fontsize=8,
                color=color,
                va="center",
                arrowprops={"arrowstyle": "-", "color": color, "lw": 0.5},
            )
    ax.set_yscale("log")
    ax.set_xlabel("goal rate (mean over tasks)")
    ax.set_ylabel("energy per metre, J/m (mean over tasks)")
    ax.set_title(f"{results[0].suite}, {results[0].split} split: better is down and right")
    ax.grid(alpha=0.3, which="both")
    tasks = results[0].tasks()
    reference = next((r for r in results if r.label == "smc"), results[0])
    ref = np.array([reference.task_metrics(t)["energy_per_m"] for t in tasks])
    width = 0.8 / max(len(results), 1)
    for k, r in enumerate(results):
        values = np.array([r.task_metrics(t)["energy_per_m"] for t in tasks]) / ref
        positions = np.arange(len(tasks)) + (k - (len(results) - 1) / 2) * width
        bars.bar(positions, np.minimum(values, 2.5), width, label=r.label, color=f"C{k % 10}")
    bars.axhline(1.0, color="k", lw=0.8)
    bars.set_ylim(0.3, 2.5)
    bars.set_xticks(np.arange(len(tasks)), tasks, rotation=30)
    bars.set_ylabel(f"energy per metre ÷ {reference.label}'s (bars cut at 2.5)")
    bars.set_title("per task")
    bars.legend(fontsize=7, ncols=2)
    bars.grid(alpha=0.3, axis="y")
    fig.savefig(path, dpi=110)
    plt.close(fig)


# ------------------------------------------------------------------------------------------------
# cached baseline rows and the command line

#: The rows a leaderboard shows beside a policy by default: the paper's controllers, the SMC on
#: sensors alone, the energy-optimal bound and the two prior-art controllers the paper cites.
DEFAULT_BASELINES: dict[str, Any] = {
    "velocity_pid": "velocity_pid",
    "velocity_pid_kn": "velocity_pid_kn",
    "smc": "smc",
    "smc[sensing=sensors]": {"kind": "smc", "sensing": "sensors"},
    "energy_optimal": "energy_optimal",
    "min_max_tn": "min_max_tn",
    "slip_tracking": "slip_tracking",
}


def _cache_key(spec: PolicySpec, suite: Suite, split: str, soil: Any = None) -> str | None:
    if spec.key is None:
        return None
    native = _native.__file__
    stamp = os.stat(native)
    text = json.dumps(
        [
            spec.key,
            spec.env_kwargs,
            suite.fingerprint(),
            split,
            soil,
            _native.__version__,
            stamp.st_size,
            stamp.st_mtime_ns,
        ],
        sort_keys=True,
    )
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def evaluate_cached(
    policy: Any,
    suite: Suite,
    split: str,
    cache_dir: str | None,
    runner: Callable[..., Result] | None = None,
    **kwargs: Any,
) -> Result:
    """:func:`evaluate` (or ``runner``, taking the same arguments), keeping the result of a
    cacheable policy (a baseline or reference) in ``cache_dir`` for the same suite, split,
    options and native build."""
    spec = resolve_policy(policy, label=kwargs.pop("label", None))
    key = _cache_key(spec, suite, split, kwargs.get("soil")) if cache_dir else None
    path = (
        os.path.join(cache_dir, f"{suite.name}-{split}-{key}.json") if key and cache_dir else None
    )
    if path and os.path.exists(path):
        with open(path, encoding="utf-8") as f:
            result = Result.from_json(json.load(f))
        result.label = spec.label
        return result
    result = (evaluate if runner is None else runner)(spec, suite, split, **kwargs)
    if path:
        os.makedirs(os.path.dirname(path), exist_ok=True)
        with open(path, "w", encoding="utf-8") as f:
            json.dump(result.to_json(), f)
    return result


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m bekker evaluate``: evaluate policies on a suite and write the leaderboard."""
    import argparse

    parser = argparse.ArgumentParser(
        prog="bekker evaluate",
        description="Evaluate policies on a benchmark suite's held-out seeds and write the "
        "leaderboard (Markdown, CSV, plot) with the baselines' rows beside them.",
    )
    parser.add_argument(
        "policies",
        nargs="*",
        help="what to evaluate: a controller name (smc, velocity_pid, energy_optimal, ...) or JSON "
        "config, a reference policy (zero_torque, full_torque, shuttle, overspeed), a .npz policy "
        "file, an SB3 .zip model",
    )
    parser.add_argument("--suite", default=TRACTION_V1.name, choices=sorted(SUITES))
    parser.add_argument("--split", default="test", choices=["validation", "test"])
    parser.add_argument("--out", default="results/benchmark", help="output folder")
    parser.add_argument(
        "--baselines",
        default="default",
        help="rows beside the policies: 'default' (the controllers), 'all' (and the reference "
        "policies), 'none', or a comma-separated list",
    )
    parser.add_argument("--threads", type=int, default=0, help="threads (default: one per core)")
    parser.add_argument("--tasks", help="comma-separated subset of the suite's tasks")
    parser.add_argument(
        "--soil",
        help="evaluate on this soil preset instead of the tasks' drawn soils (a held-out soil, "
        "e.g. regolith-simulant)",
    )
    parser.add_argument("--no-plot", action="store_true", help="skip leaderboard.png")
    parser.add_argument("--no-cache", action="store_true", help="re-run the baselines' rows")
    parser.add_argument("--quiet", action="store_true", help="no progress bars")
    parser.add_argument(
        "--ray",
        metavar="ADDRESS",
        help="shard the episodes over a Ray cluster: 'auto' (the one this machine joined), "
        "HOST:PORT of its head, or 'local' (a cluster of this machine); needs the ray extra; "
        "the numbers are the local run's",
    )
    args = parser.parse_args(argv)
    suite = get_suite(args.suite)
    runner: Callable[..., Result] | None = None
    if args.ray:
        try:
            from bekker import distributed
        except ImportError as exc:
            parser.error(str(exc))
        distributed.init(None if args.ray == "local" else args.ray)

        def runner(spec: Any, suite: Suite, split: str, **kwargs: Any) -> Result:
            kwargs.pop("num_threads", None)
            kwargs.pop("progress", None)
            return distributed.evaluate(spec, suite, split, **kwargs)

    rows: dict[str, Any] = {}
    if args.baselines in ("default", "all"):
        rows.update(DEFAULT_BASELINES)
    if args.baselines == "all":
        rows.update({name: name for name in REFERENCE_POLICIES})
    elif args.baselines not in ("default", "none"):
        rows.update({name: name for name in args.baselines.split(",") if name})
    given: set[str] = set()
    for p in args.policies:
        label = resolve_policy(p).label
        # A policy replaces the baseline row of its name; two policies of one name keep two rows.
        n = 2
        while label in given:
            label = f"{resolve_policy(p).label} ({n})"
            n += 1
        given.add(label)
        rows = {k: v for k, v in rows.items() if k != label}
        rows[label] = p
    if not rows:
        parser.error("nothing to evaluate: give a policy or --baselines")
    tasks = args.tasks.split(",") if args.tasks else None
    cache = None if args.no_cache else os.path.join(args.out, "cache")
    started = time.perf_counter()
    results = []
    for label, policy in rows.items():
        r = evaluate_cached(
            policy,
            suite,
            args.split,
            cache,
            runner,
            label=label,
            tasks=tasks,
            num_threads=args.threads,
            progress=not args.quiet,
            soil=args.soil,
        )
        results.append(r)
        o = r.overall()
        print(
            f"{label:>24s}: goal rate {o['goal_rate']:.2f}, {_fmt(o['energy_per_m'], '.1f')} J/m, "
            f"slip excess {o['slip_excess']:.3f}, return {o['return']:.0f} "
            f"({r.env_steps:,} env steps, {r.wall_s:.1f} s)"
        )
    paths = write_leaderboard(results, args.out, plot=not args.no_plot)
    print()
    print(leaderboard_markdown(results))
    print(
        f"\nwrote {', '.join(os.path.basename(p) for p in paths)} into {args.out}/ "
        f"({time.perf_counter() - started:.0f} s)"
    )
    return 0
