"""``python -m bekker <command>`` (``bekker`` once installed): the command line of
:mod:`bekker.cli`, whose docstring lists the commands."""

from __future__ import annotations

import sys

from bekker.cli import main
from bekker.cli.wheel_table import (
    DEFAULT_WHEEL_LOAD_N,
    REFERENCE_LOAD_N,
    REFERENCE_RADIUS_M,
    REFERENCE_ROWS,
    REFERENCE_WIDTH_M,
    reference_comparison,
    wheel_table,
)

__all__ = [
    "DEFAULT_WHEEL_LOAD_N",
    "REFERENCE_LOAD_N",
    "REFERENCE_RADIUS_M",
    "REFERENCE_ROWS",
    "REFERENCE_WIDTH_M",
    "main",
    "reference_comparison",
    "wheel_table",
]

if __name__ == "__main__":
    sys.exit(main())
