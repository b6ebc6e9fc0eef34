"""Running the episodes: :func:`run_episodes` (one task's seeds on one vector env),
:func:`evaluate` (a policy on a suite's split) and :func:`evaluate_cached` (the same, keeping the
results of cacheable policies)."""

from __future__ import annotations

import hashlib
import json
import os
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode

from bekker import _native
from bekker._common import Progress, merged
from bekker.benchmark.policies import PolicySpec, resolve_policy
from bekker.benchmark.results import EpisodeResult, Result
from bekker.benchmark.suite import TRACTION_V2, Suite, Task, get_suite
from bekker.envs import RoverVectorEnv, resolve_scenario
from bekker.errors import InputError

__all__ = ["evaluate", "evaluate_cached", "noisier_sensors", "run_episodes", "with_soil"]

#: The rover sensors' fields that are not noises (the visual odometry's timing).
_SENSOR_TIMING = ("vo_period_s", "vo_latency_s")


def noisier_sensors(scenario: Mapping[str, Any], scale: float) -> dict[str, Any]:
    """The ``observation.rover_sensors`` override that multiplies every noise, bias and gain
    error of ``scenario``'s rover sensors by ``scale`` (their timing unchanged): the held-out
    sensing of a policy trained on the defaults (``scale`` 2: twice the default noise)."""
    if not (isinstance(scale, (int, float)) and np.isfinite(scale) and scale >= 0):
        raise InputError(f"sensing_noise = {scale!r} must be a finite scale ≥ 0")
    observation = resolve_scenario(scenario)["observation"]
    if observation["sensing"] != "rover":
        raise InputError(
            f"sensing_noise scales the rover's sensors; this scenario's sensing is "
            f"{observation['sensing']!r} (its noise is observation.noise)"
        )
    sensors = observation["rover_sensors"]
    scaled = {k: (v if k in _SENSOR_TIMING else scale * v) for k, v in sensors.items()}
    return {"observation": {"rover_sensors": scaled}}


def with_soil(scenario: Mapping[str, Any], soil: str | Mapping[str, Any] | None) -> dict[str, Any]:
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


def run_episodes(
    policy: PolicySpec,
    task: Task,
    seeds: Sequence[int],
    *,
    soil: str | Mapping[str, Any] | None = None,
    num_threads: int = 0,
    on_step: Callable[[float, int, int, int], None] | None = None,
    sensing_noise: float = 1.0,
) -> tuple[list[EpisodeResult], int]:
    """The episodes of ``task`` reset with ``seeds`` (one sub-env each, on one
    :class:`~bekker.RoverVectorEnv` with ``DISABLED`` autoreset), driven by ``policy`` until every
    one has ended; returns them and the env steps taken. :func:`evaluate` runs each task's split
    through it, and :mod:`bekker.distributed` runs shards of it on other machines: an episode
    depends only on its task, seed and policy, not on the other sub-envs beside it.

    ``on_step(sim_s, goals, num_envs, env_steps)`` is called every 20 steps and at the end.
    ``sensing_noise`` scales the rover sensors' noises (:func:`noisier_sensors`).
    """
    kwargs = dict(policy.env_kwargs)
    base_controller = kwargs.pop("base_controller", None)
    scenario = merged(with_soil(task.scenario, soil), kwargs)
    if sensing_noise != 1.0:
        scenario = merged(scenario, noisier_sensors(scenario, sensing_noise))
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
            steps=int(infos["episode_steps"][i]),
            speed_error=float(infos["episode_speed_error"][i]),
            cost=float(infos["episode_cost"][i]),
            below_band_steps=int(infos["episode_below_band_steps"][i]),
        )
        for i, seed in enumerate(seeds)
    ]
    env.close()
    return episodes, total_steps


def evaluate(
    policy: Any,
    suite: str | Suite = TRACTION_V2,
    split: str = "test",
    *,
    tasks: Sequence[str] | None = None,
    num_threads: int = 0,
    label: str | None = None,
    progress: bool = True,
    soil: str | Mapping[str, Any] | None = None,
    sensing_noise: float = 1.0,
    **env_kwargs: Any,
) -> Result:
    """Evaluates ``policy`` (anything :func:`resolve_policy` takes) on every task of ``suite``
    (or those named in ``tasks``) over the seeds of ``split``, on the Rust vector env.

    ``env_kwargs`` are env options the policy needs (``observation``, ``control={"action_mode":
    "residual"}``, ``base_controller``); a policy file brings its own. ``soil`` (a preset name or
    a soil mapping) replaces every task's soil and its drawn soil ranges — a held-out soil for a
    policy trained on the suite's (e.g. ``"regolith-simulant"``); ``sensing_noise`` scales the
    rover sensors' noises (2: twice the default, :func:`noisier_sensors`).
    """
    spec = resolve_policy(policy, label=label, **env_kwargs)
    s = get_suite(suite)
    chosen = [s.task(t) for t in tasks] if tasks is not None else list(s.tasks)
    episodes: list[EpisodeResult] = []
    started = time.perf_counter()
    total_steps = 0
    total_time = sum(float(t.scenario["episode"]["time_limit_s"]) for t in chosen)
    bar = Progress(spec.label, total_time, progress)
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
            spec,
            task,
            seeds,
            soil=soil,
            num_threads=num_threads,
            on_step=on_step,
            sensing_noise=sensing_noise,
        )
        episodes += task_episodes
        total_steps += steps_done
        elapsed_sim += float(task.scenario["episode"]["time_limit_s"])
        bar.update(elapsed_sim)
    bar.close()
    return Result(spec.label, s.name, split, episodes, time.perf_counter() - started, total_steps)


def _cache_key(
    spec: PolicySpec,
    suite: Suite,
    split: str,
    soil: Any = None,
    tasks: Any = None,
    sensing_noise: float = 1.0,
) -> str | None:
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
            # The tasks run (all of them: None): a subset's result is not the suite's.
            None if tasks is None else list(tasks),
            # Absent at the default, so the keys of the results cached before it stay valid.
            *([] if sensing_noise == 1.0 else [{"sensing_noise": sensing_noise}]),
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
    if runner is not None and kwargs.get("sensing_noise", 1.0) != 1.0:
        raise InputError("sensing_noise runs locally only (not through another runner)")
    key = (
        _cache_key(
            spec,
            suite,
            split,
            kwargs.get("soil"),
            kwargs.get("tasks"),
            kwargs.get("sensing_noise", 1.0),
        )
        if cache_dir
        else None
    )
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
