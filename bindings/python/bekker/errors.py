"""The exceptions bekker raises.

Every error from the native core arrives as one of these. Each subclasses :class:`BekkerError` and
the builtin a caller would catch anyway: bad configuration and bad arguments are ``ValueError`` s.
"""

from __future__ import annotations

import gymnasium as gym

__all__ = [
    "BekkerError",
    "ConfigError",
    "ConvergenceError",
    "EnvBusyError",
    "InputError",
    "NoSolutionError",
    "ResetNeeded",
    "SimulationError",
]


class BekkerError(Exception):
    """Base class of every bekker error."""


class ConfigError(BekkerError, ValueError):
    """A configuration field is unknown, unparsable, or outside its allowed range (the message
    names the field's path and the range)."""


class InputError(BekkerError, ValueError):
    """A call argument is invalid: wrong shape or type, NaN or inf, outside the model's domain."""


class NoSolutionError(BekkerError, ValueError):
    """A well-formed problem has no solution, e.g. no sinkage below the wheel radius carries the
    requested load."""


class ConvergenceError(BekkerError, RuntimeError):
    """An iterative solver failed to converge (a bug worth reporting)."""


class SimulationError(BekkerError, RuntimeError):
    """The simulation left its valid domain (a runaway or non-finite state); the state is left as
    it was before the failing step."""


class EnvBusyError(BekkerError, RuntimeError):
    """A call on an env that another thread's call is using: the long calls (step, reset, saved
    states, recv, …) release the GIL, so two threads can reach one env at once, and an env serves
    one call at a time. Give each thread its own env (``env.clone()`` copies one), or serialise the
    calls with a lock."""


class ResetNeeded(BekkerError, gym.error.ResetNeeded):
    """A step before the first reset (Gymnasium's ``ResetNeeded``, which it subclasses)."""
