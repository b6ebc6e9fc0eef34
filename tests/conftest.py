"""Shared fixtures of the Python suite."""

from __future__ import annotations

# The reference table of docs/simulator.md (an independent Wong–Reece integration; r = b = 0.1 m,
# W = 32 N, lunar-nominal soil, theta2 = 0): (slip, sinkage mm, DP N, torque N·m). The package's
# CLI prints it beside our numbers, so the one Python copy lives there.
from bekker.__main__ import REFERENCE_ROWS as REFERENCE_TABLE

__all__ = ["REFERENCE_TABLE"]
