"""Can a controller without terrain knowledge climb traction-v2's step within the speed band?

    python scripts/step_bursts.py                 # the step's validation seeds, ≈ 1 min
    python scripts/step_bursts.py --split test

The planner ceiling climbs the step with full-torque bursts of 1–4 s on top of the SMC, timed from
the terrain it knows. This probe drives the SMC on the rover's state estimator (the residual base
of the learned policies) and adds a +1 burst on every wheel for a set time, started either at a
known distance (privileged: what foresight would give) or by a trigger on a sensed term a policy
could use: the front motor's measured torque, or the pitch rate. Each row prints the goals, the
goals within the band (at most a tenth of the steps above it) and the energy per metre.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence

import numpy as np
from gymnasium.vector import AutoresetMode

from bekker import RoverVectorEnv
from bekker._common import merged
from bekker.benchmark import TRACTION_V2

#: The control step, s.
DT = 0.05
#: A trigger re-arms this long after its burst ends, s.
REARM_S = 4.0
#: Observation components (docs/environments.md): the front motor's torque, the pitch rate.
TRIGGERS = {"front torque": 3, "pitch rate": 7}


def run(
    seeds: Sequence[int], trigger: str, threshold: float, burst_s: float
) -> tuple[int, int, float]:
    """(goals, goals within the band, J/m) of the estimator SMC with bursts on the step task.
    ``trigger``: ``none``, ``distance`` (once, at ``threshold`` m of path; privileged) or a key
    of :data:`TRIGGERS` (whenever the raw term exceeds ``threshold``, re-armed after
    :data:`REARM_S`)."""
    task = TRACTION_V2.task("step")
    env = RoverVectorEnv(
        merged(dict(task.scenario), {"control": {"action_mode": "residual"}}),
        len(seeds),
        autoreset_mode=AutoresetMode.DISABLED,
        base_controller={"kind": "smc", "sensing": "estimated"},
    )
    n = len(seeds)
    obs, _ = env.reset(seed=list(seeds))
    timer = np.full(n, -np.inf)  # > 0: bursting; the time since the burst ended, negated
    fired = np.zeros(n, dtype=bool)
    done = np.zeros(n, dtype=bool)
    distance = np.zeros(n)
    infos: dict = {}
    while not done.all():
        o = np.asarray(obs)
        if trigger == "none":
            start = np.zeros(n, dtype=bool)
        elif trigger == "distance":
            start = (distance >= threshold) & ~fired
        else:
            start = (o[:, TRIGGERS[trigger]] > threshold) & (timer < -REARM_S)
        fired |= start
        timer = np.where(start, burst_s, timer - DT)
        obs, _, terminated, truncated, infos = env.step(
            np.where(timer[:, None] > 0, 1.0, 0.0) * np.ones((n, 3))
        )
        done |= terminated | truncated
        distance = np.asarray(infos["distance_m"])
    goal = np.asarray(infos["end_reason"]) == "goal"
    in_band = goal & (np.asarray(infos["episode_cost"]) <= 0.1 * np.asarray(infos["episode_steps"]))
    energy = float(np.sum(infos["episode_energy_j"]) / np.sum(infos["episode_furthest_m"]))
    env.close()
    return int(goal.sum()), int(in_band.sum()), energy


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--split", default="validation", choices=["validation", "test"])
    args = parser.parse_args()
    seeds = list(TRACTION_V2.task("step").seeds(args.split))
    rows = [("none", 0.0, 0.0)]
    rows += [("distance", d, s) for d in (1.5, 1.6, 1.7) for s in (1.0, 2.0, 3.0)]
    rows += [("front torque", t, s) for t in (1.4, 1.7, 2.0) for s in (1.0, 2.0, 3.0)]
    rows += [("pitch rate", t, s) for t in (0.01, 0.02, 0.04) for s in (1.0, 2.0, 4.0)]
    print(f"the step, {args.split} seeds {seeds}: the estimator SMC with +1 bursts on every wheel")
    print("| trigger | threshold | burst s | goals | within the band | J/m |")
    print("|---|---:|---:|---:|---:|---:|")
    for trigger, threshold, burst in rows:
        goals, in_band, jm = run(seeds, trigger, threshold, burst)
        n = len(seeds)
        print(f"| {trigger} | {threshold:g} | {burst:g} | {goals}/{n} | {in_band}/{n} | {jm:.1f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
