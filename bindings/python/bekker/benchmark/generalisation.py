"""Generalisation: a policy scored on the test split of conditions its training never saw.

- ``held-out soil``: every task on ``regolith-simulant`` (Ishigami et al.'s simulant: cohesion
  800 Pa, friction angle 37.2°, n = 1), none of it drawn (:func:`~bekker.benchmark.with_soil`);
- ``held-out family``: :func:`rolling_task`, rolling ground — the ``profile`` terrain family,
  which no task of the suites uses: swells 10 cm from trough to crest every 1 m from 1.5 m on
  (up and down slopes of up to 17°; the wheels, 0.5 m apart, on different slopes), the flat
  task's soil and speed ranges, 16 test seeds. The privileged SMC and ``velocity_pid_kn`` reach
  every goal within the band; the SMC on the state estimator reaches every goal, none of them
  within it (its speed error 0.22: the speed swings between visual odometry's updates);
- ``2× sensing noise``: every noise, bias and gain error of the rover's sensors doubled
  (:func:`~bekker.benchmark.noisier_sensors`; visual odometry's timing unchanged).

:func:`evaluate_generalisation` scores a policy on the suite's test split and on each of the
three; the pretrained policies carry these figures in their metadata (:mod:`bekker.pretrained`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from bekker._common import merged
from bekker.benchmark.results import Result
from bekker.benchmark.run import evaluate
from bekker.benchmark.suite import TRACTION_V2, Suite, Task, get_suite
from bekker.errors import InputError

__all__ = [
    "CONDITIONS",
    "HELD_OUT_SOIL",
    "evaluate_generalisation",
    "generalisation_results",
    "rolling_task",
    "summary",
]

#: The held-out soil preset.
HELD_OUT_SOIL = "regolith-simulant"
#: The conditions :func:`evaluate_generalisation` reports, in order.
CONDITIONS = ("test split", "held-out soil", "held-out family", "2× sensing noise")

#: Rolling ground: half the swells' height (trough to crest), their wavelength, their start and
#: end and the sampling, m.
_ROLL_AMPLITUDE_M = 0.05
_ROLL_WAVELENGTH_M = 1.0
_ROLL_START_M = 1.5
_ROLL_END_M = 9.0
_ROLL_STEP_M = 0.05


def _rolling_points() -> list[list[float]]:
    """The (x, h) polyline of rolling ground: h = A (1 − cos(2π (x − x₀)/λ)) from x₀ (so it
    starts level and tangent; crests 2A high, slopes up to atan(2πA/λ)), sampled every 5 cm to
    9 m."""
    n = round((_ROLL_END_M - _ROLL_START_M) / _ROLL_STEP_M)
    points = []
    for k in range(n + 1):
        x = _ROLL_START_M + k * _ROLL_STEP_M
        phase = 2.0 * math.pi * (x - _ROLL_START_M) / _ROLL_WAVELENGTH_M
        points.append([round(x, 6), round(_ROLL_AMPLITUDE_M * (1.0 - math.cos(phase)), 9)])
    return points


def rolling_task(suite: str | Suite = TRACTION_V2) -> Task:
    """The held-out terrain family's task on ``suite``: its ``flat`` task (reward, slip check,
    sensing, soil and speed ranges, and on traction-v3 its physics) on rolling ground."""
    flat = get_suite(suite).task("flat")
    patch = {"terrain": {"profile": {"family": "profile", "points": _rolling_points()}}}
    return Task(
        "rolling",
        "rolling ground (the profile family): 10 cm swells every 1 m from 1.5 m, slopes to 17°",
        merged(dict(flat.scenario), patch),
        test_seeds=16,
        validation_seeds=4,
    )


def summary(result: Result) -> dict[str, float]:
    """The figures a generalisation row reports: goal rate, goal rate in band, J/m, speed error
    and mean return (the test split's overall means)."""
    o = result.overall()
    keys = ("goal_rate", "goal_in_band", "energy_per_m", "speed_error", "return")
    return {k: float(o[k]) for k in keys}


def evaluate_generalisation(
    policy: Any,
    suite: str | Suite = TRACTION_V2,
    *,
    num_threads: int = 0,
    progress: bool = False,
    **env_kwargs: Any,
) -> dict[str, Mapping[str, float]]:
    """``policy``'s :func:`summary` on the suite's test split and on each held-out condition
    (:data:`CONDITIONS`; the module docstring describes them)."""
    runs = generalisation_results(
        policy, suite, num_threads=num_threads, progress=progress, **env_kwargs
    )
    return {k: summary(v) for k, v in runs.items()}


def generalisation_results(
    policy: Any,
    suite: str | Suite = TRACTION_V2,
    *,
    num_threads: int = 0,
    progress: bool = False,
    **env_kwargs: Any,
) -> dict[str, Result]:
    """The :class:`~bekker.benchmark.Result` of ``policy`` under each of :data:`CONDITIONS`
    (what :func:`evaluate_generalisation` summarises)."""
    clash = {"soil", "sensing_noise", "tasks", "split"} & set(env_kwargs)
    if clash:
        raise InputError(f"{', '.join(sorted(clash))}: set by the held-out conditions themselves")
    s = get_suite(suite)
    rolling = Suite(f"{s.name}-rolling", "the held-out terrain family", (rolling_task(s),))
    common: dict[str, Any] = {"num_threads": num_threads, "progress": progress, **env_kwargs}
    return {
        "test split": evaluate(policy, s, "test", **common),
        "held-out soil": evaluate(policy, s, "test", soil=HELD_OUT_SOIL, **common),
        "held-out family": evaluate(policy, rolling, "test", **common),
        "2× sensing noise": evaluate(policy, s, "test", sensing_noise=2.0, **common),
    }
