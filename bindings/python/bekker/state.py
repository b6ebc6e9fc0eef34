"""Saved env states: :class:`EnvState`, what :meth:`bekker.RoverEnv.get_state` returns.

A state holds everything an episode's continuation depends on — the rover (pose, velocities,
time, energy and the simulator's cached partials), the episode (start, progress window,
statistics, end reason, last observation and info), the env's random generator, the episode's
drawn scenario and terrain seed when the scenario is randomised, and the base controller's internal
state in ``residual`` mode — so an env restored from it continues bit for bit as the original
would have. States are versioned and carry a fingerprint of their scenario: restoring one on an env
of another scenario, or one saved by an incompatible version, raises
:class:`~bekker.errors.InputError` and leaves the env unchanged.

Its serial form is UTF-8 JSON (``bytes(state)``); :meth:`EnvState.to_dict` is the same data as a
dict (every float exact), which :meth:`EnvState.from_dict` turns back into a state.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from typing import Any, Union

from bekker.errors import InputError

__all__ = ["EnvState", "StateLike"]


class EnvState:
    """A saved env state (immutable; compare with ``==``, serialise with ``bytes(state)``)."""

    __slots__ = ("_text",)

    def __init__(self, text: str) -> None:
        self._text = text

    @classmethod
    def from_bytes(cls, data: bytes) -> EnvState:
        """A state from its serial form (``bytes(state)``)."""
        if not isinstance(data, (bytes, bytearray, memoryview)):
            raise InputError(f"a state's bytes must be bytes, got {type(data).__name__}")
        try:
            return cls(bytes(data).decode("utf-8"))
        except UnicodeDecodeError as exc:
            raise InputError(f"not a saved env state: {exc}") from None

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> EnvState:
        """A state from its dict view (:meth:`to_dict`)."""
        try:
            return cls(json.dumps(dict(data), allow_nan=False))
        except (TypeError, ValueError, RecursionError) as exc:
            raise InputError(f"not a saved env state: {exc}") from None

    def to_bytes(self) -> bytes:
        """The serial form (UTF-8 JSON)."""
        return self._text.encode("utf-8")

    def __bytes__(self) -> bytes:
        return self.to_bytes()

    def to_dict(self) -> dict[str, Any]:
        """The state as a dict (a fresh copy; floats exact)."""
        result: dict[str, Any] = json.loads(self._text)
        return result

    @property
    def version(self) -> int:
        """The state format's version."""
        return int(self.to_dict()["version"])

    def _canonical(self) -> str:
        """The state's JSON with sorted keys: equal exactly when every value is the same bits
        (``0.0`` and ``-0.0``, ``1`` and ``1.0`` differ), whoever wrote it."""
        return json.dumps(self.to_dict(), sort_keys=True)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, EnvState):
            return NotImplemented
        return self._text == other._text or self._canonical() == other._canonical()

    def __hash__(self) -> int:
        return hash(self._canonical())

    def __repr__(self) -> str:
        d = self.to_dict()
        info = d.get("info", {})
        return (
            f"EnvState(version={d.get('version')}, scenario={d.get('scenario_fingerprint')}, "
            f"episode={d.get('episode_index')}, time_s={info.get('time_s')}, "
            f"end_reason={d.get('end_reason')!r})"
        )

    def __reduce__(self) -> tuple[Any, ...]:
        return (EnvState, (self._text,))


StateLike = Union[EnvState, bytes, Mapping[str, Any]]


def state_text(state: StateLike) -> str:
    """The JSON text of a state given as an :class:`EnvState`, its bytes or its dict view."""
    if isinstance(state, EnvState):
        return state._text
    if isinstance(state, (bytes, bytearray, memoryview)):
        return EnvState.from_bytes(bytes(state))._text
    if isinstance(state, Mapping):
        return EnvState.from_dict(state)._text
    raise InputError(
        f"a state must be an EnvState, its bytes or its dict view, got {type(state).__name__}"
    )
