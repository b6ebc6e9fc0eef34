"""An adapter to Stable-Baselines3's ``VecEnv`` interface over bekker's Rust vector env.

Stable-Baselines3 is optional (``pip install 'bekker[sb3]'``) and imported only when an adapter
is made. The adapter uses same-step autoreset, as SB3 expects: when a sub-env's episode ends,
``dones[i]`` is true, the returned observation is already the next episode's first one, and
``infos[i]`` holds ``"terminal_observation"`` (the final observation) and
``"TimeLimit.truncated"`` (true when the episode was cut by the time limit, not terminated).

- :func:`make_sb3_vec_env`: N rovers of one scenario, one Rust batch.
- :func:`make_sb3_suite_vec_env`: the tasks of a benchmark suite side by side (one Rust batch per
  task), seeded from the suite's **train split** only — what training for the suite needs.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from bekker import _native
from bekker._common import (
    ObservationSpec,
    as_actions,
    dumps_or_none,
    merged,
    resolve_base_controller,
)
from bekker.benchmark.suite import TRAIN_LIMIT, check_train_seeds, get_suite
from bekker.envs import ScenarioLike, resolve_scenario
from bekker.errors import InputError

__all__ = ["make_sb3_suite_vec_env", "make_sb3_vec_env"]


def make_sb3_vec_env(
    scenario: ScenarioLike = "flat",
    num_envs: int = 8,
    *,
    num_threads: int = 0,
    base_controller: str | Mapping[str, Any] | None = None,
    **overrides: Any,
) -> Any:
    """A Stable-Baselines3 ``VecEnv`` of ``num_envs`` rovers stepped in one Rust batch.

    ``base_controller`` and ``overrides`` are as for :class:`bekker.RoverVectorEnv` (residual mode
    attaches the SMC unless told otherwise). Each step's ``infos[i]`` also carries the reward terms
    (``reward_*``), the step's ``cost`` (1 above the speed band) and, at an episode's end, its
    ``episode_*`` statistics.

    Raises:
        ImportError: Stable-Baselines3 is not installed.
    """
    return _make(
        [(resolve_scenario(scenario, **overrides), int(num_envs))],
        num_threads,
        base_controller,
        train_only=False,
    )


def make_sb3_suite_vec_env(
    suite: Any = "traction-v1",
    envs_per_task: int = 4,
    *,
    tasks: Sequence[str] | None = None,
    num_threads: int = 0,
    base_controller: str | Mapping[str, Any] | None = None,
    **overrides: Any,
) -> Any:
    """A Stable-Baselines3 ``VecEnv`` of every task of a benchmark suite (or those named), with
    ``envs_per_task`` sub-envs each, side by side; ``overrides`` apply to every task (e.g.
    ``observation={"normalize": True}``, ``control={"action_mode": "residual"}``).

    Its seeds are the suite's train split: ``env.seed(s)`` gives sub-env j the seed s + j, and
    every one must be below 1 000 000 (:func:`bekker.benchmark.check_train_seeds`); unseeded, it
    draws s from fresh entropy within that range.
    """
    s = get_suite(suite)
    chosen = [s.task(t) for t in tasks] if tasks is not None else list(s.tasks)
    parts = [
        (resolve_scenario(merged(dict(t.scenario), overrides)), int(envs_per_task)) for t in chosen
    ]
    return _make(parts, num_threads, base_controller, train_only=True)


def _make(
    parts: list[tuple[dict[str, Any], int]],
    num_threads: int,
    base_controller: str | Mapping[str, Any] | None,
    *,
    train_only: bool,
) -> Any:
    """The adapter over one Rust batch per (scenario, sub-envs) part; ``train_only`` confines its
    seeds to the benchmark's train split."""
    try:
        from stable_baselines3.common.vec_env.base_vec_env import (  # type: ignore[import-not-found]
            VecEnv,
        )
    except ImportError as exc:  # pragma: no cover - exercised only without SB3
        raise ImportError("bekker.sb3 needs Stable-Baselines3: pip install 'bekker[sb3]'") from exc
    import gymnasium as gym

    class RoverSB3VecEnv(VecEnv):  # type: ignore[misc]
        """bekker's vector envs (one per scenario) behind SB3's ``VecEnv`` interface."""

        def __init__(self) -> None:
            self.scenarios = [sc for sc, _ in parts]
            self.scenario = self.scenarios[0]
            self.base_controller = resolve_base_controller(self.scenario, base_controller)
            self._sizes = [n for _, n in parts]
            self._natives: list[_native.VecEnv] | None = [
                _native.VecEnv(
                    json.dumps(sc),
                    n,
                    int(num_threads),
                    "same-step",
                    dumps_or_none(resolve_base_controller(sc, base_controller)),
                )
                for sc, n in parts
            ]
            spec = ObservationSpec(self._envs()[0].observation_spec())
            for other in self._envs()[1:]:
                if len(other.observation_spec()) != len(spec.names):
                    raise InputError("every scenario must have the same observation layout")
            obs_space, self.observation_names = spec.box, spec.names
            act_space = gym.spaces.Box(-1.0, 1.0, shape=(3,), dtype=np.float32)
            self.render_mode: str | None = None  # SB3's constructor asks for it
            super().__init__(sum(self._sizes), obs_space, act_space)
            self._base_seed: int | None = None
            self._seeded = False
            self._actions = np.zeros((self.num_envs, 3))

        def _envs(self) -> list[_native.VecEnv]:
            if self._natives is None:
                raise InputError("the vector env is closed")
            return self._natives

        def seed(self, seed: int | None = None) -> Sequence[int | None]:
            if seed is not None and train_only:
                check_train_seeds(seed, self.num_envs)
            self._base_seed = seed
            return [None if seed is None else seed + i for i in range(self.num_envs)]

        def reset(self) -> np.ndarray:
            seed = self._base_seed
            if seed is None and not self._seeded:
                # Unseeded: fresh entropy, so separate runs and processes differ (within the
                # train split when there is one).
                draw = int(np.random.SeedSequence().generate_state(1, np.uint64)[0] >> 1)
                seed = draw % (TRAIN_LIMIT - self.num_envs) if train_only else draw
            offset, obs = 0, []
            for env, n in zip(self._envs(), self._sizes, strict=True):
                obs.append(env.reset(None if seed is None else seed + offset))
                offset += n
            self._seeded = True
            self._base_seed = None
            self.reset_infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
            return np.concatenate(obs)

        def step_async(self, actions: np.ndarray) -> None:
            self._actions = as_actions(actions, (self.num_envs, 3), "actions")

        def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
            offset = 0
            obs, rewards, dones, infos = [], [], [], []
            for env, n in zip(self._envs(), self._sizes, strict=True):
                o, r, d, i = _step(env, self._actions[offset : offset + n])
                obs.append(o)
                rewards.append(r)
                dones.append(d)
                infos += i
                offset += n
            return np.concatenate(obs), np.concatenate(rewards), np.concatenate(dones), infos

        def close(self) -> None:
            self._natives = None

        def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
            return [getattr(self, attr_name) for _ in self._indices(indices)]

        def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
            setattr(self, attr_name, value)

        def env_method(
            self, method_name: str, *method_args: Any, indices: Any = None, **method_kwargs: Any
        ) -> list[Any]:
            raise NotImplementedError(
                "the sub-envs live in Rust batches and have no Python methods to call"
            )

        def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
            return [False for _ in self._indices(indices)]

        def _indices(self, indices: Any) -> Iterable[int]:
            if indices is None:
                return range(self.num_envs)
            if isinstance(indices, int):
                return [indices]
            return list(indices)

    return RoverSB3VecEnv()


def _step(
    env: _native.VecEnv, actions: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
    """One SAME_STEP batch step in SB3's terms."""
    obs, rewards, terminated, truncated = env.step(np.ascontiguousarray(actions))
    vector_infos = env.infos()
    n = len(rewards)
    terms = [k for k in vector_infos if k.startswith("reward_")]
    cost = vector_infos["cost"]
    infos: list[dict[str, Any]] = [
        {"end_reason": str(vector_infos["end_reason"][i]), "cost": float(cost[i])}
        | {k: float(vector_infos[k][i]) for k in terms}
        for i in range(n)
    ]
    dones = terminated | truncated
    if dones.any():
        final_obs = vector_infos["final_obs"]
        final_info = vector_infos["final_info"]
        stats = [k for k in final_info if k.startswith("episode_") and k[0] != "_"]
        for i in np.flatnonzero(dones):
            infos[i]["terminal_observation"] = np.asarray(final_obs[i])
            infos[i]["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
            infos[i]["end_reason"] = str(final_info["end_reason"][i])
            infos[i]["cost"] = float(final_info["cost"][i])
            for k in terms:
                infos[i][k] = float(final_info[k][i])
            for k in stats:
                infos[i][k] = np.asarray(final_info[k][i]).tolist()
            # Monitor's convention, which SB3 logs as ep_rew_mean / ep_len_mean.
            if "episode_return" in final_info and "episode_steps" in final_info:
                infos[i]["episode"] = {
                    "r": float(final_info["episode_return"][i]),
                    "l": int(final_info["episode_steps"][i]),
                }
    return obs, rewards.astype(np.float32), dones, infos
