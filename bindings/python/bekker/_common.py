"""What several of the package's modules share (internal: not part of the public API).

Layer 1 of the package (see ``tests/test_layers.py``): it imports only :mod:`bekker.errors` and
the native core, so every module above may use it. Its names are public here so that their users
import them openly; none is re-exported by :mod:`bekker`.

- JSON and merging: :func:`json_scalar`, :func:`merge_into` (in place), :func:`merged` (a copy);
- controllers: :func:`resolve_controller`, :func:`resolve_base_controller`, :func:`dumps_or_none`;
- argument checks: :func:`check_seed`, :func:`check_index`, :func:`as_actions`,
  :func:`reset_mask`, :func:`resolve_autoreset_mode`;
- :class:`ObservationSpec`: an observation layout from the core's spec;
- :class:`Progress`: the progress bar of the evaluator and the trainers.
"""

from __future__ import annotations

import json
import math
import sys
from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np
import numpy.typing as npt
from gymnasium.vector import AutoresetMode

from bekker import _native
from bekker.errors import ConfigError, InputError

__all__ = [
    "ObservationSpec",
    "Progress",
    "as_actions",
    "check_index",
    "check_seed",
    "dumps_or_none",
    "json_scalar",
    "merge_into",
    "merged",
    "reset_mask",
    "resolve_autoreset_mode",
    "resolve_base_controller",
    "resolve_controller",
]

# ------------------------------------------------------------------------------------------------
# JSON and merging


def json_scalar(value: Any) -> Any:
    """numpy scalars (np.int64, np.float32, np.bool_) as their Python values, for json.dumps."""
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"{type(value).__name__} is not JSON serializable")


def merge_into(base: dict[str, Any], patch: Mapping[str, Any]) -> None:
    """Merges ``patch`` into ``base`` in place, key by key: a mapping merges into a dict already
    there, anything else replaces the value (a mapping as a dict copy of it)."""
    for key, value in patch.items():
        if isinstance(value, Mapping) and isinstance(base.get(key), dict):
            merge_into(base[key], value)
        else:
            base[key] = dict(value) if isinstance(value, Mapping) else value


def merged(base: dict[str, Any], patch: Mapping[str, Any]) -> dict[str, Any]:
    """A new dict: ``base`` with ``patch`` merged in key by key (a mapping merges into a dict
    already there, anything else replaces the value); ``base`` is not changed."""
    out = dict(base)
    for k, v in patch.items():
        out[k] = merged(out[k], v) if isinstance(v, Mapping) and isinstance(out.get(k), dict) else v
    return out


# ------------------------------------------------------------------------------------------------
# controllers


def resolve_controller(controller: str | Mapping[str, Any], what: str) -> dict[str, Any]:
    """A controller's full config from its name or a config mapping, every default filled in.
    ``what`` names the argument in the errors (ConfigError for a bad config, InputError for a
    value that is neither)."""
    if isinstance(controller, str):
        text = controller
    elif isinstance(controller, Mapping):
        try:
            text = json.dumps(dict(controller), allow_nan=False, default=json_scalar)
        except RecursionError:
            raise ConfigError(f"{what} is nested too deeply") from None
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"{what} must hold finite JSON values: {exc}") from None
    else:
        raise InputError(f"{what} must be a name or a mapping, got {type(controller).__name__}")
    result: dict[str, Any] = json.loads(_native.controller_json(text))
    return result


def resolve_base_controller(
    scenario: Mapping[str, Any], controller: str | Mapping[str, Any] | None
) -> dict[str, Any] | None:
    """The resolved base controller of a residual scenario (default the SMC); None in torque
    mode, where giving one is a ConfigError."""
    if scenario["control"]["action_mode"] != "residual":
        if controller is not None:
            raise ConfigError(
                'base_controller is only used in "residual" mode (control.action_mode)'
            )
        return None
    return resolve_controller("smc" if controller is None else controller, "base_controller")


def dumps_or_none(value: dict[str, Any] | None) -> str | None:
    """``value`` as JSON text, None as None."""
    return None if value is None else json.dumps(value)


# ------------------------------------------------------------------------------------------------
# argument checks


def check_seed(seed: int) -> int:
    """A seed as an int, checked to lie in [0, 2**64)."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= seed < 2**64:
        raise InputError(f"seed must be an integer in [0, 2**64) or None, got {seed!r}")
    return int(seed)


def check_index(index: int, num_envs: int) -> int:
    """A sub-env index as an int, checked to lie in [0, num_envs)."""
    if isinstance(index, bool) or not isinstance(index, (int, np.integer)):
        raise InputError(f"a sub-env index must be an integer, got {index!r}")
    if not 0 <= index < num_envs:
        raise InputError(f"sub-env index {index} is out of range [0, {num_envs})")
    return int(index)


def as_actions(value: npt.ArrayLike, shape: tuple[int, ...], name: str) -> npt.NDArray[np.float64]:
    """``value`` as a contiguous float64 array of ``shape``, checked to be real and finite
    (``name`` names it in the errors)."""
    # The common case first (a float array of the right shape, e.g. `action_space.sample()` or a
    # policy's output): a few numpy calls cost more than the rest of the Python step.
    if (
        type(value) is np.ndarray
        and value.shape == shape
        and value.dtype.kind == "f"
        and value.dtype.itemsize <= 8
    ):
        array = value.astype(np.float64, copy=False)
        if value.size <= 8:
            finite = all(map(math.isfinite, array.reshape(-1).tolist()))
        else:
            finite = bool(np.isfinite(array).all())
        if finite:
            return np.ascontiguousarray(array)
    if np.iscomplexobj(value):
        raise InputError(f"`{name}` must be real, got a complex value")
    kind = np.asarray(value).dtype.kind
    if kind not in "iuf":
        raise InputError(f"`{name}` must be real numbers (int or float), got dtype kind {kind!r}")
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputError(f"`{name}` must be numbers convertible to float64: {exc}") from None
    if array.shape != shape:
        raise InputError(f"`{name}` must have shape {shape}, got {array.shape}")
    if not np.isfinite(array).all():
        bad = np.argwhere(~np.isfinite(array))[0].tolist()
        raise InputError(f"`{name}` must be finite: element {bad} is {array[tuple(bad)]}")
    return np.ascontiguousarray(array)


def reset_mask(options: Mapping[str, Any] | None, num_envs: int) -> npt.NDArray[np.bool_] | None:
    """A vector reset's ``options["reset_mask"]`` (a bool array of length ``num_envs``), or None
    for every sub-env; any other option is an :class:`InputError`."""
    unknown = set(options or {}) - {"reset_mask"}
    if unknown:
        raise InputError(f"unknown reset options {sorted(unknown)}; supported: reset_mask")
    if not options or "reset_mask" not in options:
        return None
    mask = np.asarray(options["reset_mask"])
    if mask.dtype != np.bool_ or mask.shape != (num_envs,):
        raise InputError(
            f"options['reset_mask'] must be a bool array of shape ({num_envs},), "
            f"got dtype {mask.dtype} shape {mask.shape}"
        )
    return mask


_AUTORESET_MODES = {m.name.replace("_", "").lower(): m for m in AutoresetMode}


def resolve_autoreset_mode(value: AutoresetMode | str) -> AutoresetMode:
    """An autoreset mode from the enum or any spelling of its name or value ("SAME_STEP",
    "same_step", "same-step", "SameStep")."""
    if isinstance(value, AutoresetMode):
        return value
    if isinstance(value, str):
        key = value.replace("_", "").replace("-", "").lower()
        if key in _AUTORESET_MODES:
            return _AUTORESET_MODES[key]
    names = ", ".join(m.name for m in AutoresetMode)
    raise InputError(f"autoreset_mode must be an AutoresetMode or one of {names}, got {value!r}")


# ------------------------------------------------------------------------------------------------
# the observation layout


class ObservationSpec:
    """An observation layout from the core's spec: the Box, the names, units and normalisation."""

    def __init__(self, specs: list[dict[str, Any]]) -> None:
        low = np.array([c["low"] for c in specs], dtype=np.float32)
        high = np.array([c["high"] for c in specs], dtype=np.float32)
        self.box = gym.spaces.Box(low=low, high=high, dtype=np.float32)
        self.names: tuple[str, ...] = tuple(c["name"] for c in specs)
        self.units: tuple[str, ...] = tuple(c["unit"] for c in specs)
        self.offset = np.array([c["offset"] for c in specs], dtype=np.float64)
        self.scale = np.array([c["scale"] for c in specs], dtype=np.float64)


# ------------------------------------------------------------------------------------------------
# the progress bar


class Progress:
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
