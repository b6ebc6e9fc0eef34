"""bekker: a Gymnasium-compatible environment of a rocker-bogie lunar rover on deformable soil.

The physics lives in a Rust core (``bekker._native``); this package is its Python face.

- :mod:`bekker.terramechanics`: the Wong–Reece wheel–soil model, vectorised over numpy arrays.
- :mod:`bekker.errors`: the exception classes.
"""

from __future__ import annotations

from bekker import terramechanics
from bekker._native import __version__
from bekker.errors import (
    BekkerError,
    ConfigError,
    ConvergenceError,
    InputError,
    NoSolutionError,
    SimulationError,
)

__all__ = [
    "BekkerError",
    "ConfigError",
    "ConvergenceError",
    "InputError",
    "NoSolutionError",
    "SimulationError",
    "__version__",
    "terramechanics",
]
