"""Shared fixtures of the Python suite."""

from __future__ import annotations

# SPEC.md §3 reference table (independent Wong–Reece integration; r = b = 0.1 m, W = 32 N,
# lunar-nominal soil, theta2 = 0): (slip, sinkage mm, DP N, torque N·m).
SPEC_TABLE = [
    (0.1, 14.92, -2.892, 0.555),
    (0.2, 14.96, -0.731, 0.774),
    (0.3, 15.03, 1.003, 0.952),
    (0.4, 15.13, 2.400, 1.098),
    (0.5, 15.25, 3.530, 1.219),
    (0.6, 15.40, 4.443, 1.319),
]
