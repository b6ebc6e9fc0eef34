"""RayVectorEnv: a Gymnasium vector env whose sub-envs live in Ray actors, with failure recovery."""

from __future__ import annotations

import itertools
import json
import os
import pickle
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
import numpy.typing as npt
import ray
from gymnasium.vector import AutoresetMode, VectorEnv

from bekker._common import (
    as_actions,
    check_index,
    check_seed,
    reset_mask,
    resolve_autoreset_mode,
)
from bekker.distributed._cluster import init
from bekker.envs import RoverVectorEnv, ScenarioLike
from bekker.errors import InputError, ResetNeeded
from bekker.state import EnvState, StateLike, state_text

#: How long a failed actor is given to come back restarted by Ray before it is replaced, s.
RESTART_WAIT_S = 10.0

__all__ = ["ActorFailure", "RayVectorEnv"]

#: One call an actor has run since its last checkpoint: (method name, arguments).
_Op = tuple[str, tuple[Any, ...]]


class _NeedsRestore(RuntimeError):
    """Raised by a shard that Ray restarted and that has not been restored yet."""


def _packed(result: tuple[Any, ...]) -> bytes:
    # One pickle of the whole result: Ray would otherwise serialise each of the infos' ~70
    # small arrays as a buffer of its own, several times slower per step.
    return pickle.dumps(result, protocol=pickle.HIGHEST_PROTOCOL)


class _Shard:
    """The actor: a :class:`~bekker.RoverVectorEnv` of one contiguous shard of the sub-envs."""

    def __init__(self, kwargs: dict[str, Any]) -> None:
        self.kwargs = kwargs
        self.env = RoverVectorEnv(**kwargs)
        # A fresh actor starts in the state the driver expects (not reset); one that Ray
        # re-created after a crash must first be restored from the driver's checkpoint.
        self.restored = not ray.get_runtime_context().was_current_actor_reconstructed

    def _check(self) -> None:
        if not self.restored:
            raise _NeedsRestore("this shard was restarted and awaits its checkpoint")

    def pid(self) -> int:
        """The actor's process id."""
        return os.getpid()

    def reset(
        self, seed: int | list[int] | None, mask: npt.NDArray[np.bool_] | None, checkpoint: bool
    ) -> tuple[Any, ...]:
        """``reset`` of the shard, and its checkpoint when asked."""
        self._check()
        options = None if mask is None else {"reset_mask": mask}
        obs, infos = self.env.reset(seed=seed, options=options)
        return _packed((obs, infos)), self.checkpoint() if checkpoint else None

    def step(self, actions: npt.NDArray[np.float64], checkpoint: bool) -> tuple[Any, ...]:
        """``step`` of the shard, and its checkpoint when asked."""
        self._check()
        result = self.env.step(actions)
        return _packed(result), self.checkpoint() if checkpoint else None

    def get_state(self, index: int) -> bytes:
        """Sub-env ``index``'s saved state (its bytes)."""
        self._check()
        return self.env.get_state(index).to_bytes()

    def set_state(self, index: int, state: bytes, checkpoint: bool) -> bytes | None:
        """Restores sub-env ``index``, and returns the shard's checkpoint when asked."""
        self._check()
        self.env.set_state(index, state)
        return self.checkpoint() if checkpoint else None

    def checkpoint(self) -> bytes:
        """The whole shard, pickled (its native saved state and the Python env's flags)."""
        return pickle.dumps(self.env)

    def restore(self, checkpoint: bytes | None, ops: list[_Op]) -> None:
        """Back to ``checkpoint`` (None: the env as constructed), then the calls since it."""
        self.env = RoverVectorEnv(**self.kwargs) if checkpoint is None else pickle.loads(checkpoint)
        self.restored = True
        for name, args in ops:
            getattr(self, name)(*args)


@dataclass(frozen=True)
class ActorFailure:
    """One actor failure the env recovered from."""

    #: The env step (counted from construction) the failure was noticed at; 0 before the first.
    step: int
    #: The actor's index and the sub-envs it holds (``range``).
    actor: int
    sub_envs: range
    #: How the actor came back: ``"restarted"`` (by Ray, ``max_restarts``) or ``"replaced"`` (a
    #: new actor, once Ray's restarts were spent or it did not come back).
    recovery: str
    #: The calls replayed from the checkpoint (steps since it, and the failed call itself).
    replayed: int
    error: str


class RayVectorEnv(VectorEnv[npt.NDArray[np.float32], npt.NDArray[np.float32], npt.NDArray[Any]]):
    """``num_envs`` rovers in ``num_actors`` Ray actors, each a Rust vector env of one shard.

    Sub-env i is sub-env ``i - start`` of the actor whose contiguous shard holds it (shards are
    as even as can be: ``shards[k]`` is actor k's ``range``); it is seeded ``seed + i`` as in
    :class:`~bekker.RoverVectorEnv`, so the observations, rewards, flags and infos are bit for
    bit those of a local ``RoverVectorEnv(scenario, num_envs)`` with the same seed, whatever
    ``num_actors``. Info entries where a ``_key`` mask is False are unspecified (Gymnasium's
    convention; the local env leaves the last final info there, this one zeros).

    Args:
        scenario: as for :class:`~bekker.RoverEnv`.
        num_envs: number of sub-envs.
        num_actors: number of Ray actors (1 ≤ num_actors ≤ num_envs).
        autoreset_mode: a :class:`gymnasium.vector.AutoresetMode` or its name; default NEXT_STEP.
        base_controller: as for :class:`~bekker.RoverEnv` (``residual`` mode).
        num_cpus_per_actor: CPUs Ray reserves for each actor, and the threads of its Rust pool
            (default 1).
        checkpoint_every: every this many steps each actor returns its pickled state with the
            step (and at every reset). A failed actor is restored from its last one and the steps
            since are replayed: the env is deterministic, so the trajectory goes on bit for bit.
            Larger means less overhead and a longer replay after a failure; 0 checkpoints only
            at resets. Default 100 (5 s of simulated time at the default 0.05 s step).
        max_restarts: how often Ray restarts each actor (``max_restarts`` of its options); after
            that (or if it does not come back within ``restart_timeout_s``) a new actor replaces
            it. Default 3.
        restart_timeout_s: how long to wait for a restarted actor, s (default 60).
        address: the cluster to join if Ray is not initialised (see
            :func:`bekker.distributed.init`); None with Ray initialised uses that.
        **overrides: scenario sections to merge in.

    Each step after which an actor was recovered has ``infos["actor_failed"]`` (True for the
    sub-envs of the recovered actors, with its all-True ``_actor_failed`` mask); the results
    are those the lost actor would have given. :attr:`failures` lists every recovery.
    """

    metadata: dict[str, Any] = {  # noqa: RUF012 (as in Gymnasium)
        "render_modes": [],
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }

    def __init__(
        self,
        scenario: ScenarioLike = "flat",
        num_envs: int = 1,
        *,
        num_actors: int = 1,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        base_controller: str | Mapping[str, Any] | None = None,
        num_cpus_per_actor: int = 1,
        checkpoint_every: int = 100,
        max_restarts: int = 3,
        restart_timeout_s: float = 60.0,
        address: str | None = None,
        **overrides: Any,
    ) -> None:
        for name, value, low in (
            ("num_envs", num_envs, 1),
            ("num_actors", num_actors, 1),
            ("num_cpus_per_actor", num_cpus_per_actor, 1),
            ("checkpoint_every", checkpoint_every, 0),
            ("max_restarts", max_restarts, 0),
        ):
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
                raise InputError(f"{name} must be an integer, got {value!r}")
            if not low <= value <= 1_000_000:
                raise InputError(f"{name} = {value} is out of range: allowed [{low}, 1000000]")
        if num_actors > num_envs:
            raise InputError(
                f"num_actors = {num_actors} exceeds num_envs = {num_envs}: each actor needs at "
                "least one sub-env"
            )
        if not (isinstance(restart_timeout_s, (int, float)) and restart_timeout_s > 0):
            raise InputError(
                f"restart_timeout_s must be a positive number, got {restart_timeout_s}"
            )
        mode = resolve_autoreset_mode(autoreset_mode)
        # A one-sub-env template on the driver validates the scenario (raising the local env's
        # errors here, not in an actor) and gives the spaces and specs.
        template = RoverVectorEnv(
            scenario, 1, num_threads=1, base_controller=base_controller, **overrides
        )
        self.scenario: dict[str, Any] = template.scenario
        self.base_controller: dict[str, Any] | None = template.base_controller
        self.num_envs = int(num_envs)
        self.num_actors = int(num_actors)
        self.single_observation_space = template.single_observation_space
        self.single_action_space = template.single_action_space
        self.observation_space = gym.vector.utils.batch_space(
            self.single_observation_space, self.num_envs
        )
        self.action_space = gym.vector.utils.batch_space(self.single_action_space, self.num_envs)
        self.observation_names = template.observation_names
        self.observation_units = template.observation_units
        self.observation_offset = template.observation_offset
        self.observation_scale = template.observation_scale
        self.control_dt: float = template.control_dt
        self.max_episode_steps: int = template.max_episode_steps
        self.metadata = {
            **self.metadata,
            "autoreset_mode": mode,
            "render_fps": template.metadata["render_fps"],
        }
        self.render_mode = None
        template.close()
        # As np.array_split: the first num_envs % num_actors shards hold one sub-env more.
        size, extra = divmod(self.num_envs, self.num_actors)
        starts = [k * size + min(k, extra) for k in range(self.num_actors + 1)]
        #: Actor k's sub-envs.
        self.shards: tuple[range, ...] = tuple(range(a, b) for a, b in itertools.pairwise(starts))
        self.checkpoint_every = int(checkpoint_every)
        self.restart_timeout_s = float(restart_timeout_s)
        self._max_restarts = int(max_restarts)
        self._num_cpus = int(num_cpus_per_actor)
        #: The recoveries so far.
        self.failures: list[ActorFailure] = []
        init(address)
        # Ray keeps actors that no node can place pending (with a warning), so a cluster short
        # of CPUs would block below for ever: refuse it here instead.
        need = self.num_actors * self._num_cpus
        have = float(ray.cluster_resources().get("CPU", 0.0))
        if need > have:
            raise InputError(
                f"num_actors × num_cpus_per_actor = {self.num_actors} × {self._num_cpus} = {need} "
                f"CPUs, but the Ray cluster has {have:g}: use fewer actors or CPUs per actor, "
                "or add nodes"
            )
        self._actors: list[Any] = [self._new_actor(k) for k in range(self.num_actors)]
        self._checkpoints: list[bytes | None] = [None] * self.num_actors
        self._logs: list[list[_Op]] = [[] for _ in range(self.num_actors)]
        self._pending: list[tuple[Any, _Op]] | None = None
        self._pending_kind = ""
        self._steps = 0
        self._needs_reset = True
        self._seeded = False
        # Wait for the actors here (they are placed: the CPUs were checked above).
        ray.get([a.pid.remote() for a in self._actors], timeout=self.restart_timeout_s)

    # -- actors -----------------------------------------------------------------------------

    def _new_actor(self, k: int) -> Any:
        kwargs = {
            "scenario": self.scenario,
            "num_envs": len(self.shards[k]),
            "num_threads": self._num_cpus,
            "autoreset_mode": self.metadata["autoreset_mode"],
            "base_controller": self.base_controller,
        }
        cls = ray.remote(_Shard).options(
            num_cpus=self._num_cpus,
            max_restarts=self._max_restarts,
            max_task_retries=0,
            scheduling_strategy="SPREAD",
        )
        return cls.remote(kwargs)

    @property
    def actors(self) -> tuple[Any, ...]:
        """The actors' handles (actor k holds :attr:`shards` [k])."""
        return tuple(self._actors)

    def _call(self, k: int, op: _Op) -> Any:
        return getattr(self._actors[k], op[0]).remote(*op[1])

    def _dispatch(self, kind: str, ops: list[_Op]) -> None:
        self._pending = [(self._call(k, op), op) for k, op in enumerate(ops)]
        self._pending_kind = kind

    def _gather(self, state_at: int) -> tuple[list[Any], list[int]]:
        """Every pending call's result, recovering failed actors; and the recovered actors.
        Each actor's checkpoint (item ``state_at`` of its result) is kept, or its call logged.
        An error of the env itself in one actor is raised once every other actor's call is in
        and recorded, so the driver's log stays true to each actor's state."""
        if self._pending is None:
            raise InputError("recv() without a send(): nothing is pending")
        pending, self._pending = self._pending, None
        results: list[Any] = []
        recovered: list[int] = []
        error: BaseException | None = None
        for k, (ref, op) in enumerate(pending):
            try:
                result, failed = self._get(k, ref, op)
            except Exception as exc:
                error = error or exc
                results.append(None)
                continue
            results.append(result)
            self._record(k, result[state_at], op)
            if failed:
                recovered.append(k)
        if error is not None:
            raise error
        return results, recovered

    def _get(self, k: int, ref: Any, op: _Op) -> tuple[Any, bool]:
        """The result of call ``op`` (``ref``) on actor k, and whether the actor had to be
        recovered for it. Errors of the env itself (bad input, a diverged solve) propagate."""
        try:
            return ray.get(ref), False
        except ray.exceptions.RayActorError as exc:
            return self._recover(k, op, exc), True
        except ray.exceptions.RayTaskError as exc:
            if isinstance(exc.cause, _NeedsRestore):
                return self._recover(k, op, exc), True
            raise

    def _recover(self, k: int, op: _Op, error: BaseException) -> Any:
        """Actor k, restarted (or replaced), back at its last checkpoint with the calls since
        replayed; then ``op`` run on it. Raises RuntimeError if no actor comes back."""
        ops = [*self._logs[k], op]
        last: BaseException = error
        # Ray restarts the actor in the background (a new worker process that imports bekker:
        # seconds on a loaded machine), so it is asked again for up to RESTART_WAIT_S before a
        # new actor replaces it; without restarts left (max_restarts = 0) it is replaced at once.
        wait_until = time.monotonic() + (RESTART_WAIT_S if self._max_restarts > 0 else 0.0)
        recoveries = itertools.chain(
            itertools.takewhile(
                lambda _: time.monotonic() < wait_until, itertools.repeat("restarted")
            ),
            ("replaced", "replaced"),
        )
        for recovery in recoveries:
            if recovery == "replaced":
                try:
                    ray.kill(self._actors[k], no_restart=True)
                except Exception:
                    pass
                self._actors[k] = self._new_actor(k)
            try:
                ref = self._actors[k].restore.remote(self._checkpoints[k], self._logs[k])
                ray.get(ref, timeout=self.restart_timeout_s)
                result = ray.get(self._call(k, op), timeout=self.restart_timeout_s)
            except (ray.exceptions.RayActorError, ray.exceptions.GetTimeoutError) as exc:
                last = exc
                time.sleep(0.5)
                continue
            except ray.exceptions.RayTaskError as exc:
                if not isinstance(exc.cause, _NeedsRestore):
                    raise
                last = exc
                continue
            self.failures.append(
                ActorFailure(self._steps, k, self.shards[k], recovery, len(ops), _first_line(error))
            )
            return result
        raise RuntimeError(
            f"actor {k} (sub-envs {self.shards[k].start}…{self.shards[k].stop - 1}) failed and "
            f"could not be recovered: {_first_line(last)}"
        )

    def _record(self, k: int, checkpoint: bytes | None, op: _Op) -> None:
        """Keeps actor k's new checkpoint, or logs the call it has run since its last one."""
        if checkpoint is not None:
            self._checkpoints[k] = checkpoint
            self._logs[k] = []
        else:
            self._logs[k].append(op)

    # -- the VectorEnv API ----------------------------------------------------------------------

    def reset(
        self,
        *,
        seed: int | Sequence[int] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[npt.NDArray[np.float32], dict[str, Any]]:
        """As :meth:`bekker.RoverVectorEnv.reset`: an int seed gives sub-env i ``seed + i``, a
        list one seed per sub-env, None continues each stream; ``options["reset_mask"]``
        resets only the masked sub-envs."""
        self._check_idle()
        base_seed, each = self._parse_seed(seed)
        mask = reset_mask(options, self.num_envs)
        if base_seed is not None:
            self._np_random, self._np_random_seed = gym.utils.seeding.np_random(base_seed)
        elif not self._seeded:
            # As the local env: a first reset without a seed draws one from fresh entropy.
            base_seed = int(self.np_random.integers(0, 2**63))
        ops: list[_Op] = []
        for shard in self.shards:
            shard_seed: int | list[int] | None
            if each is not None:
                shard_seed = each[shard.start : shard.stop]
            else:
                shard_seed = None if base_seed is None else base_seed + shard.start
            shard_mask = (
                None if mask is None else np.ascontiguousarray(mask[shard.start : shard.stop])
            )
            ops.append(("reset", (shard_seed, shard_mask, True)))
        self._dispatch("reset", ops)
        results, recovered = self._gather(1)
        self._seeded = True
        self._needs_reset = False
        parts = [pickle.loads(r[0]) for r in results]
        obs = np.concatenate([p[0] for p in parts])
        infos = _concat_infos([p[1] for p in parts], [len(s) for s in self.shards])
        self._mark(infos, recovered)
        return obs, infos

    def _parse_seed(self, seed: int | Sequence[int] | None) -> tuple[int | None, list[int] | None]:
        """(base seed, per-sub-env seeds), checked as the local env checks them."""
        if isinstance(seed, np.ndarray) and seed.ndim == 1:
            seed = seed.tolist()
        if (
            isinstance(seed, Sequence)
            and not isinstance(seed, str)
            and all(s is None for s in seed)
        ):
            seed = None
        if seed is None:
            return None, None
        if isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            base = check_seed(int(seed))
            if base + self.num_envs - 1 >= 2**64:
                last = base + self.num_envs - 1
                raise InputError(f"seed {base} gives the last sub-env seed {last} >= 2**64")
            return base, None
        if isinstance(seed, Sequence) and not isinstance(seed, str):
            if len(seed) != self.num_envs or any(s is None for s in seed):
                raise InputError(
                    f"a list of seeds must hold num_envs = {self.num_envs} ints (one per sub-env), "
                    f"got {len(seed)} entries"
                    + (" with some None" if any(s is None for s in seed) else "")
                )
            each = [check_seed(s) for s in seed]
            return each[0], each
        raise InputError(f"seed must be an int, a list of ints or None, got {seed!r}")

    def send(self, actions: npt.ArrayLike) -> None:
        """Dispatches a step (``actions`` of shape ``(num_envs, 3)``) to every actor without
        waiting; :meth:`recv` gathers it. Bad actions raise here, and nothing is sent."""
        self._check_idle()
        if self._needs_reset:
            raise ResetNeeded("call reset() before step()")
        a = as_actions(actions, (self.num_envs, 3), "actions")
        self._steps += 1
        checkpoint = self.checkpoint_every > 0 and self._steps % self.checkpoint_every == 0
        ops: list[_Op] = [
            ("step", (np.ascontiguousarray(a[s.start : s.stop]), checkpoint)) for s in self.shards
        ]
        self._dispatch("step", ops)

    def recv(
        self,
    ) -> tuple[
        npt.NDArray[np.float32],
        npt.NDArray[np.float64],
        npt.NDArray[np.bool_],
        npt.NDArray[np.bool_],
        dict[str, Any],
    ]:
        """The results of the step :meth:`send` dispatched (as :meth:`step` returns them)."""
        if self._pending is None or self._pending_kind != "step":
            raise InputError("recv() without a send(): nothing is pending")
        results, recovered = self._gather(1)
        parts = [pickle.loads(r[0]) for r in results]
        obs = np.concatenate([p[0] for p in parts])
        rewards = np.concatenate([p[1] for p in parts])
        terminated = np.concatenate([p[2] for p in parts])
        truncated = np.concatenate([p[3] for p in parts])
        infos = _concat_infos([p[4] for p in parts], [len(s) for s in self.shards])
        self._mark(infos, recovered)
        return obs, rewards, terminated, truncated, infos

    #: Gymnasium's AsyncVectorEnv names for :meth:`send` and :meth:`recv`.
    step_async = send
    step_wait = recv

    def step(
        self, actions: npt.ArrayLike
    ) -> tuple[
        npt.NDArray[np.float32],
        npt.NDArray[np.float64],
        npt.NDArray[np.bool_],
        npt.NDArray[np.bool_],
        dict[str, Any],
    ]:
        """Steps every sub-env with its row of ``actions`` (shape ``(num_envs, 3)``)."""
        self.send(actions)
        return self.recv()

    def _mark(self, infos: dict[str, Any], recovered: list[int]) -> None:
        if recovered:
            failed = np.zeros(self.num_envs, dtype=bool)
            for k in recovered:
                failed[self.shards[k].start : self.shards[k].stop] = True
            infos["actor_failed"] = failed
            infos["_actor_failed"] = np.ones(self.num_envs, dtype=bool)

    def _check_idle(self) -> None:
        if self._actors == []:
            raise InputError("the vector env is closed")
        if self._pending is not None:
            raise InputError(f"a {self._pending_kind} is pending: call recv() first")

    def _locate(self, index: int) -> tuple[int, int]:
        i = check_index(index, self.num_envs)
        for k, shard in enumerate(self.shards):
            if i in shard:
                return k, i - shard.start
        raise AssertionError("unreachable: the shards cover every index")

    def get_state(self, index: int) -> EnvState:
        """Sub-env ``index``'s saved state (as :meth:`bekker.RoverVectorEnv.get_state`)."""
        self._check_idle()
        k, j = self._locate(index)
        op: _Op = ("get_state", (j,))
        state, _ = self._get(k, self._call(k, op), op)
        return EnvState.from_bytes(state)

    def set_state(self, index: int, state: StateLike) -> None:
        """Restores sub-env ``index`` (as :meth:`bekker.RoverVectorEnv.set_state`); its actor
        checkpoints right after."""
        self._check_idle()
        k, j = self._locate(index)
        text = state_text(state)
        op: _Op = ("set_state", (j, text.encode("utf-8"), True))
        self._checkpoints[k], _ = self._get(k, self._call(k, op), op)
        self._logs[k] = []
        if json.loads(text).get("has_reset"):  # as the local env
            self._needs_reset = False
            self._seeded = True

    def close_extras(self, **kwargs: Any) -> None:
        """Ends the actors."""
        for actor in self._actors:
            try:
                ray.kill(actor, no_restart=True)
            except Exception:
                pass
        self._actors = []
        self._pending = None


def _first_line(error: BaseException) -> str:
    text = str(error).strip().splitlines()
    return f"{type(error).__name__}: {text[0] if text else ''}"


def _concat_infos(parts: list[dict[str, Any]], sizes: list[int]) -> dict[str, Any]:
    """The shards' info dicts as one: each key's arrays concatenated in shard order. A key some
    shards lack (``final_obs``, ``final_info``, ``error``: present only where a sub-env ended or
    failed) is filled for them as Gymnasium fills it: mask False, zeros, empty strings or None."""
    if len(parts) == 1:
        return parts[0]
    keys = list(dict.fromkeys(k for p in parts for k in p))
    out: dict[str, Any] = {}
    for key in keys:
        present = [p[key] for p in parts if key in p]
        template = present[0]
        if isinstance(template, dict):
            filled = [
                p.get(key) or _blank_dict(template, n) for p, n in zip(parts, sizes, strict=True)
            ]
            out[key] = _concat_infos(filled, sizes)
            continue
        if len(present) == len(parts):
            out[key] = np.concatenate(present)
            continue
        out[key] = np.concatenate(
            [
                p[key] if key in p else _blank(key, template, n)
                for p, n in zip(parts, sizes, strict=True)
            ]
        )
    return out


def _blank(key: str, like: npt.NDArray[Any], n: int) -> npt.NDArray[Any]:
    if like.dtype == object:
        return np.full(n, None, dtype=object)
    if like.dtype.kind == "U":
        return np.full(n, "", dtype=like.dtype)
    return np.zeros((n, *like.shape[1:]), dtype=like.dtype)


def _blank_dict(like: dict[str, Any], n: int) -> dict[str, Any]:
    return {k: _blank(k, v, n) for k, v in like.items()}
