"""Learned policies in numpy: linear and MLP policies with their observation normalisation, saved
as one ``.npz`` file (arrays plus JSON metadata) that :func:`load_policy`, the benchmark
(``python -m bekker evaluate policy.npz``) and the trainers read and write.

A policy maps an observation ``o`` (one ``(D,)`` row or an ``(N, D)`` batch) to actions in
[−1, 1]³: with the normalisation ``x = clip((o − mean)/std, −5, 5)``,

- ``linear``: ``a = clip(W x + b, −1, 1)``;
- ``mlp``: ``h = tanh(W₁ x + b₁)``, … through the hidden layers, then
  ``a = clip(W_L h + b_L, −1, 1)``.

A policy with memory has an observation history: ``lags`` (control steps, the first 0), and its
input is the normalised observations of those steps back, concatenated — ``[x_t, x_{t−l₁}, …]``
(before the episode's first step, its first observation). Such a policy is stateful: call
:meth:`NumpyPolicy.reset` at the start of each episode (the benchmark makes a fresh copy per run,
:meth:`NumpyPolicy.actor`). Sensing needs memory on the rover: visual odometry updates every 2 s,
so the last few updates are the only measure of the true speed.

The metadata records what the policy was trained for, so that it is evaluated on the same
observation and action: the ``env`` keyword overrides (``observation`` and ``control.action_mode``),
the ``base_controller`` of residual mode, the scenario or suite, the seed, the trainer and its
budget, and the bekker version. The file format: ``W{k}``/``b{k}`` for each layer k,
``obs_mean``/``obs_std``, ``lags`` (absent: memoryless) and ``metadata`` (a JSON string).

:func:`load_policy` also reads the pretrained policies shipped inside the package by name,
``load_policy("pretrained/NAME")`` (:mod:`bekker.pretrained`).
"""

from __future__ import annotations

import copy
import itertools
import json
import os
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from bekker import _native
from bekker.errors import ConfigError, InputError

__all__ = [
    "PRETRAINED_DIR",
    "History",
    "NumpyPolicy",
    "check_lags",
    "load_policy",
    "pretrained_file",
    "pretrained_name",
    "pretrained_names",
]

#: Bound of the normalised observation.
OBS_CLIP = 5.0
#: Longest lag of an observation history, control steps.
MAX_LAG = 400


def check_lags(lags: Sequence[int], what: str = "lags") -> tuple[int, ...]:
    """``lags`` as a tuple if they are an observation history's: increasing integers from 0 up
    to :data:`MAX_LAG` control steps; raises InputError (naming them ``what``) otherwise."""
    try:
        given = tuple(lags)
        out = tuple(int(v) for v in given)
        ok = all(int(v) == v and not isinstance(v, bool) for v in given)
    except (TypeError, ValueError, OverflowError):
        given, ok, out = (), False, ()
    if not ok or not out or out[0] != 0 or any(b <= a for a, b in itertools.pairwise(out)):
        raise InputError(
            f"{what} = {lags!r}: increasing whole numbers of control steps, the first 0 (e.g. "
            "0,10,20,40)"
        )
    if out[-1] > MAX_LAG:
        raise InputError(f"{what} = {lags!r}: the longest lag is {MAX_LAG} control steps")
    return out


#: The folder of the pretrained policies shipped with the package (:mod:`bekker.pretrained`).
PRETRAINED_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "pretrained")


def pretrained_names() -> list[str]:
    """The names of the shipped pretrained policies, sorted."""
    files = os.listdir(PRETRAINED_DIR) if os.path.isdir(PRETRAINED_DIR) else []
    return sorted(f[: -len(".npz")] for f in files if f.endswith(".npz"))


def pretrained_name(path: str | os.PathLike[str]) -> str | None:
    """The shipped policy's name a path names (``"pretrained/NAME"`` or ``"pretrained:NAME"``,
    unless a file of that path exists); None for any other path."""
    text = os.fspath(path)
    for prefix in ("pretrained/", "pretrained:"):
        if text.startswith(prefix) and not os.path.exists(text):
            return text[len(prefix) :]
    return None


def pretrained_file(name: str) -> str:
    """The file of the shipped policy ``name``.

    Raises:
        ConfigError: no shipped policy has that name (the message lists them).
    """
    file = os.path.join(PRETRAINED_DIR, f"{name}.npz")
    if "/" in name or os.sep in name or not os.path.isfile(file):
        known = ", ".join(pretrained_names()) or "none"
        raise ConfigError(f"no pretrained policy {name!r}; the shipped ones: {known}")
    return file


class History:
    """The last ``max(lags) + 1`` rows of N observation streams in a ring: :meth:`push` adds
    this step's (N, D) rows and returns the (N, D·len(lags)) history ``[x_t, x_{t−l₁}, …]``;
    before a stream's first push (and after :meth:`restart`) every slot holds its first row."""

    def __init__(self, lags: Sequence[int], n: int, dim: int) -> None:
        self.lags = check_lags(lags)
        self.depth = self.lags[-1] + 1
        self.buf = np.zeros((self.depth, n, dim))
        self.pos = 0
        #: The streams whose next row starts an episode.
        self.fresh = np.ones(n, dtype=bool)

    @property
    def num_streams(self) -> int:
        """N."""
        return int(self.buf.shape[1])

    def restart(self, mask: npt.ArrayLike) -> None:
        """Marks the streams of ``mask`` (N booleans) as starting a new episode at their next
        row."""
        m = np.asarray(mask, dtype=bool)
        if m.shape != self.fresh.shape:
            raise InputError(f"reset mask of shape {m.shape}; the history has {self.num_streams}")
        self.fresh |= m

    def push(self, x: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """Adds this step's rows; the history (see the class docstring)."""
        self.pos = (self.pos + 1) % self.depth
        self.buf[self.pos] = x
        if self.fresh.any():
            self.buf[:, self.fresh] = x[self.fresh]
            self.fresh[:] = False
        rows = [self.buf[(self.pos - lag) % self.depth] for lag in self.lags]
        return np.concatenate(rows, axis=1)


class NumpyPolicy:
    """A linear or MLP policy with its observation normalisation (see the module docstring).

    Args:
        layers: ``[(W, b), ...]``, W of shape (out, in); one layer is linear, more make an MLP
            with tanh hidden units. The last layer has 3 outputs.
        obs_mean, obs_std: the normalisation, shape (D,); std > 0.
        metadata: what the policy was trained for (see the module docstring).
        lags: the observation history, control steps (``(0,)``: memoryless); the first layer
            takes D·len(lags) inputs.
    """

    def __init__(
        self,
        layers: Sequence[tuple[npt.ArrayLike, npt.ArrayLike]],
        obs_mean: npt.ArrayLike,
        obs_std: npt.ArrayLike,
        metadata: Mapping[str, Any] | None = None,
        *,
        lags: Sequence[int] = (0,),
    ) -> None:
        self.lags = check_lags(lags)
        self._history: History | None = None
        self.layers = [
            (np.array(w, dtype=np.float64), np.array(b, dtype=np.float64)) for w, b in layers
        ]
        self.obs_mean = np.array(obs_mean, dtype=np.float64)
        self.obs_std = np.array(obs_std, dtype=np.float64)
        self.metadata: dict[str, Any] = dict(metadata or {})
        if not self.layers:
            raise InputError("a policy needs at least one layer")
        dim = self.obs_mean.shape
        if len(dim) != 1 or self.obs_std.shape != dim:
            raise InputError(
                f"obs_mean and obs_std must be vectors of one length, got {dim} and "
                f"{self.obs_std.shape}"
            )
        if not (np.isfinite(self.obs_std).all() and (self.obs_std > 0).all()):
            raise InputError("obs_std must be finite and positive")
        inputs = dim[0] * len(self.lags)
        for k, (w, b) in enumerate(self.layers):
            if w.ndim != 2 or w.shape[1] != inputs or b.shape != (w.shape[0],):
                raise InputError(
                    f"layer {k}: W {w.shape} and b {b.shape} do not take {inputs} inputs"
                )
            if not (np.isfinite(w).all() and np.isfinite(b).all()):
                raise InputError(f"layer {k} has non-finite weights")
            inputs = w.shape[0]
        if inputs != 3:
            raise InputError(f"the last layer has {inputs} outputs; a policy gives 3 torques")

    @property
    def kind(self) -> str:
        """``linear`` or ``mlp``."""
        return "linear" if len(self.layers) == 1 else "mlp"

    @property
    def observation_dim(self) -> int:
        """D, the observation length it takes."""
        return int(self.obs_mean.shape[0])

    @property
    def has_memory(self) -> bool:
        """Whether it keeps an observation history (:meth:`reset` it per episode)."""
        return self.lags != (0,)

    def reset(self, mask: npt.ArrayLike | None = None) -> None:
        """Forgets the observation history: of every episode (a new batch of episodes starts),
        or of those where ``mask`` (N booleans) is true, whose next observation starts a new
        episode — with an autoresetting vector env, ``reset(terminated | truncated)`` after a
        step whose ended sub-envs return their new episode's first observation (Gymnasium's
        ``SAME_STEP`` autoreset), or after the step that returns it (``NEXT_STEP``). Nothing
        for a memoryless policy."""
        if mask is None:
            self._history = None
        elif self._history is not None:
            self._history.restart(mask)

    def actor(self) -> NumpyPolicy:
        """A copy with a fresh history for a new run of episodes (the same weights): itself if
        memoryless."""
        if not self.has_memory:
            return self
        fresh = copy.copy(self)
        fresh._history = None
        return fresh

    def normalise(self, obs: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """The normalised, clipped observation(s)."""
        x = (np.asarray(obs, dtype=np.float64) - self.obs_mean) / self.obs_std
        return np.clip(x, -OBS_CLIP, OBS_CLIP)

    def __call__(self, obs: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """Actions for one (D,) observation or an (N, D) batch (with memory: this step's of
        each of N episodes, the same N every step until :meth:`reset`)."""
        o = np.asarray(obs, dtype=np.float64)
        if o.shape[-1:] != (self.observation_dim,) or o.ndim not in (1, 2):
            raise InputError(
                f"observation of shape {o.shape}; this policy takes ({self.observation_dim},) "
                f"or (N, {self.observation_dim})"
            )
        h = self.normalise(o)
        if self.has_memory:
            rows = h.reshape(-1, self.observation_dim)
            if self._history is None:
                self._history = History(self.lags, rows.shape[0], self.observation_dim)
            elif self._history.num_streams != rows.shape[0]:
                raise InputError(
                    f"{rows.shape[0]} observations after {self._history.num_streams} per step: "
                    "a policy with memory takes the same batch every step; reset() it first"
                )
            stacked = self._history.push(rows)
            h = stacked if o.ndim == 2 else stacked[0]
        for k, (w, b) in enumerate(self.layers):
            h = _affine(h, w, b)
            if k < len(self.layers) - 1:
                h = np.tanh(h)
        return np.clip(h, -1.0, 1.0)

    def env_kwargs(self) -> dict[str, Any]:
        """The env keyword overrides (and ``base_controller``) the policy was trained with."""
        kwargs: dict[str, Any] = dict(self.metadata.get("env", {}))
        if self.metadata.get("base_controller") is not None:
            kwargs["base_controller"] = self.metadata["base_controller"]
        return kwargs

    def save(self, path: str | os.PathLike[str]) -> None:
        """Writes the policy to ``path`` (``.npz``)."""
        arrays: dict[str, Any] = {"obs_mean": self.obs_mean, "obs_std": self.obs_std}
        if self.has_memory:
            arrays["lags"] = np.array(self.lags, dtype=np.int64)
        for k, (w, b) in enumerate(self.layers):
            arrays[f"W{k}"] = w
            arrays[f"b{k}"] = b
        meta = {"bekker_version": _native.__version__, **self.metadata}
        arrays["metadata"] = np.array(json.dumps(meta, allow_nan=False))
        with open(path, "wb") as f:
            np.savez(f, **arrays)

    def __repr__(self) -> str:
        sizes = [self.layers[0][0].shape[1]] + [w.shape[0] for w, _ in self.layers]
        memory = f", lags {list(self.lags)}" if self.has_memory else ""
        return f"NumpyPolicy({self.kind}, {' → '.join(map(str, sizes))}{memory})"


def _affine(h: npt.NDArray[np.float64], w: npt.NDArray[np.float64], b: Any) -> Any:
    """b + h Wᵀ summed input by input, in order: every product and sum is one correctly rounded
    elementwise operation, so the result is the same on every CPU. (``h @ w.T`` goes to BLAS,
    whose kernels, chosen per CPU, sum in different orders and with fused multiply-adds: a
    policy's score differed in the eighth digit between an Intel and an AMD machine.)"""
    out = np.broadcast_to(np.asarray(b, dtype=np.float64), (*h.shape[:-1], w.shape[0])).copy()
    for i in range(w.shape[1]):
        out += h[..., i, None] * w[:, i]
    return out


def load_policy(path: str | os.PathLike[str]) -> NumpyPolicy:
    """Reads a policy file written by :meth:`NumpyPolicy.save` (or the trainers), or a pretrained
    policy shipped with bekker by its name, ``"pretrained/NAME"`` (or ``"pretrained:NAME"``;
    :func:`bekker.pretrained.names` lists them).

    Raises:
        ConfigError: an unreadable file, one that is not a bekker policy, or an unknown
            pretrained name.
    """
    name = pretrained_name(path)
    if name is not None:
        policy = load_policy(pretrained_file(name))
        policy.metadata.setdefault("name", name)
        return policy
    try:
        with np.load(os.fspath(path), allow_pickle=False) as data:
            files = set(data.files)
            count = sum(1 for name in files if name.startswith("W"))
            if not {"obs_mean", "obs_std", "metadata"} <= files or count == 0:
                raise ConfigError(
                    f"{os.fspath(path)!r} is not a bekker policy file (it holds {sorted(files)})"
                )
            layers = [(data[f"W{k}"], data[f"b{k}"]) for k in range(count)]
            meta = json.loads(str(data["metadata"]))
            lags = check_lags(np.atleast_1d(data["lags"]).tolist()) if "lags" in files else (0,)
            return NumpyPolicy(layers, data["obs_mean"], data["obs_std"], meta, lags=lags)
    except (OSError, ValueError, KeyError, TypeError, InputError) as exc:
        if isinstance(exc, ConfigError):
            raise
        raise ConfigError(f"cannot read policy file {os.fspath(path)!r}: {exc}") from None
