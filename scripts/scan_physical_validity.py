"""The scan of issue 14, finding 6: configs inside the validated ranges, scaled 0.1–10× around the
built-in scenarios, each either refused with a ConfigError or run without a SimulationError.

    python scripts/scan_physical_validity.py [configs] [steps] [fields per config]

Each config takes one of the four built-in scenarios in turn, picks ``fields`` of its numeric
fields at random (every nonzero number outside ``randomization`` and ``name``) and multiplies each
by 10^U(−1, 1) (integer fields rounded, at least 1). It is built (a ConfigError counts as refused),
reset with seed 0 and stepped ``steps`` env steps twice: full forward torque, and torque reversed
at every step (±1), the input that makes a stiff scheme chatter. A SimulationError, or a
non-finite reward, is a failure. The generator's seed is fixed, so the scan is the same every run.
"""

from __future__ import annotations

import math
import random
import sys
from dataclasses import dataclass, field
from typing import Any

import numpy as np

import bekker

INTEGER_FIELDS = ("substeps", "quadrature_points", "jacobian_interval")


@dataclass
class ScanResult:
    """What the scan found: counts, and a line per failing config."""

    configs: int = 0
    refused: int = 0
    ran: int = 0
    failures: list[str] = field(default_factory=list)


def _leaves(value: Any, path: str, out: list[tuple[str, float]]) -> None:
    if isinstance(value, dict):
        for key, item in value.items():
            if key in ("randomization", "name"):
                continue
            _leaves(item, f"{path}.{key}" if path else key, out)
    elif isinstance(value, (int, float)) and not isinstance(value, bool) and value != 0:
        out.append((path, float(value)))


def _set(config: dict[str, Any], path: str, value: Any) -> None:
    *parents, last = path.split(".")
    for key in parents:
        config = config[key]
    config[last] = value


def _run(env: bekker.RoverEnv, alternate: bool, steps: int) -> str | None:
    env.reset(seed=0)
    for k in range(steps):
        sign = -1.0 if alternate and k % 2 else 1.0
        action = np.full(3, sign, dtype=np.float32)
        try:
            _, reward, terminated, truncated, _ = env.step(action)
        except bekker.SimulationError as e:
            return f"step {k}: {e}"
        if not math.isfinite(reward):
            return f"step {k}: reward {reward}"
        if terminated or truncated:
            break
    return None


def scan(configs: int = 2054, steps: int = 400, fields: int = 3, seed: int = 14) -> ScanResult:
    """Runs the scan (see the module docstring)."""
    rng = random.Random(seed)
    names = ("flat", "paper-slope", "paper-ditch", "rough")
    result = ScanResult()
    for i in range(configs):
        base = names[i % len(names)]
        config = bekker.resolve_scenario(base)
        leaves: list[tuple[str, float]] = []
        _leaves(config, "", leaves)
        changes = []
        for _ in range(fields):
            path, value = rng.choice(leaves)
            factor = 10.0 ** rng.uniform(-1.0, 1.0)
            if path.rsplit(".", 1)[-1] in INTEGER_FIELDS:
                new: Any = max(1, round(value * factor))
            else:
                new = value * factor
            _set(config, path, new)
            changes.append(f"{path}={new:.6g}")
        result.configs += 1
        try:
            env = bekker.RoverEnv(config)
        except bekker.ConfigError:
            result.refused += 1
            continue
        result.ran += 1
        for alternate in (False, True):
            failure = _run(env, alternate, steps)
            if failure is not None:
                mode = "alternating" if alternate else "full"
                result.failures.append(f"{base} {' '.join(changes)} ({mode}): {failure}")
        env.close()
    return result


def main(argv: list[str]) -> int:
    configs, steps, fields = (int(a) for a in (argv + ["2054", "400", "3"][len(argv) :])[:3])
    result = scan(configs, steps, fields)
    for line in result.failures:
        print("FAIL", line)
    print(
        f"{result.configs} configs: {result.refused} refused (ConfigError), {result.ran} ran, "
        f"{len(result.failures)} failing runs"
    )
    return 1 if result.failures else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
