"""Can a controller without terrain knowledge climb traction-v2's step within the speed band?

    python scripts/step_bursts.py                 # the step's validation seeds, ≈ 1 min
    python scripts/step_bursts.py --split test
    python scripts/step_bursts.py --policy pretrained/ars-linear-torque-band-v2 --train-seeds 16

The planner ceiling climbs the step with full-torque bursts of 1–4 s on top of the SMC, timed from
the terrain it knows. This probe drives the SMC on the rover's state estimator (the residual base
of the learned policies) and adds a +1 burst on every wheel for a set time, started either at a
known distance (privileged: what foresight would give) or by a trigger on a sensed term a policy
could use: the front motor's measured torque, the pitch rate, or the measured bogie angle (a gate:
the burst lasts while the bogie is tilted beyond the threshold, and the set time after). Each row
prints the goals, the goals within the band (at most a tenth of the steps above it) and the energy
per metre.

With ``--policy`` (a torque-mode policy file or ``pretrained/NAME``) the bursts are full torque on
every wheel in place of that policy's action, and ``--train-seeds N`` runs N of the step's train
seeds, from 100 (100, 101, …), instead of a held-out split. Thresholds are in the sensed units (rad,
rad/s, N·m) whatever the policy's observation normalisation.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence

import numpy as np
from gymnasium.vector import AutoresetMode

from bekker import RoverVectorEnv, load_policy
from bekker._common import merged
from bekker.benchmark import TRACTION_V2
from bekker.benchmark.results import IN_BAND_TOLERANCE

#: The control step, s.
DT = 0.05
#: A trigger re-arms this long after its burst ends, s.
REARM_S = 4.0
#: Observation components (docs/environments.md): the front motor's torque, the pitch rate, the
#: bogie angle (the bogie carries the middle and rear wheels; relative to the rocker, positive
#: when the middle wheel is above the rear one — the bogie tilted back, as it is when the front
#: and middle wheels are up the step and the rear is not).
TRIGGERS = {"front torque": 3, "pitch rate": 7, "bogie": 8}
#: Triggers that gate: they fire at every step their term is beyond the threshold (no re-arming).
GATES = {"bogie"}


def run(
    seeds: Sequence[int], trigger: str, threshold: float, burst_s: float, policy: str | None = None
) -> tuple[int, int, float]:
    """(goals, goals within the band, J/m) of the estimator SMC (or ``policy``, a torque-mode
    policy: the bursts replace its action) with bursts on the step task.
    ``trigger``: ``none``, ``distance`` (once, at ``threshold`` m of path; privileged) or a key
    of :data:`TRIGGERS` (whenever the sensed term exceeds ``threshold``, re-armed after
    :data:`REARM_S`; a gate of :data:`GATES` at every such step, ``burst_s`` its hold after)."""
    task = TRACTION_V2.task("step")
    actor = load_policy(policy).actor() if policy is not None else None
    if actor is None:
        env = RoverVectorEnv(
            merged(dict(task.scenario), {"control": {"action_mode": "residual"}}),
            len(seeds),
            autoreset_mode=AutoresetMode.DISABLED,
            base_controller={"kind": "smc", "sensing": "estimated"},
        )
    else:
        kwargs = actor.env_kwargs()
        if kwargs.get("control", {}).get("action_mode") != "torque":
            raise SystemExit(f"{policy}: a torque-mode policy, please (its env: {kwargs})")
        env = RoverVectorEnv(
            merged(dict(task.scenario), kwargs), len(seeds), autoreset_mode=AutoresetMode.DISABLED
        )
    n = len(seeds)
    obs, _ = env.reset(seed=list(seeds))
    timer = np.full(n, -np.inf)  # > 0: bursting; the time since the burst ended, negated
    fired = np.zeros(n, dtype=bool)
    done = np.zeros(n, dtype=bool)
    distance = np.zeros(n)
    infos: dict = {}
    while not done.all():
        # In sensed units whatever the normalisation (offset + scale · x; without it 0 and 1).
        o = env.observation_offset + env.observation_scale * np.asarray(obs, dtype=np.float64)
        if trigger == "none":
            start = np.zeros(n, dtype=bool)
        elif trigger == "distance":
            start = (distance >= threshold) & ~fired
        else:
            armed = (timer < -REARM_S) | (trigger in GATES)
            start = (o[:, TRIGGERS[trigger]] > threshold) & armed
        fired |= start
        # A burst of burst_s from this step (a gate's hold: at least this step).
        timer = np.where(start, max(burst_s, DT / 2), timer - DT)
        base = np.zeros((n, 3)) if actor is None else actor(obs)
        obs, _, terminated, truncated, infos = env.step(np.where(timer[:, None] > 0, 1.0, base))
        done |= terminated | truncated
        distance = np.asarray(infos["distance_m"])
    goal = np.asarray(infos["end_reason"]) == "goal"
    # The benchmark's "within the band" (EpisodeResult.goal_in_band); an ended episode has steps.
    above = np.asarray(infos["episode_cost"]) / np.asarray(infos["episode_steps"])
    in_band = goal & (above <= IN_BAND_TOLERANCE)
    energy = float(np.sum(infos["episode_energy_j"]) / np.sum(infos["episode_furthest_m"]))
    env.close()
    return int(goal.sum()), int(in_band.sum()), energy


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--split", choices=["validation", "test"], help="(default: validation)")
    parser.add_argument("--policy", help="a torque-mode policy to burst on (default: the SMC)")
    parser.add_argument("--train-seeds", type=int, help="N train seeds from 100 (100, 101, …)")
    parser.add_argument(
        "--triggers",
        help="comma-separated rows to run: none, distance, 'front torque', 'pitch rate', bogie "
        "(default: all)",
    )
    args = parser.parse_args()
    if args.train_seeds is not None:
        if args.train_seeds < 1 or args.split is not None:
            parser.error("--train-seeds takes N ≥ 1, and no --split")
        seeds, where = list(range(100, 100 + args.train_seeds)), "train"
    else:
        where = args.split or "validation"
        seeds = list(TRACTION_V2.task("step").seeds(where))
    rows = [("none", 0.0, 0.0)]
    rows += [("distance", d, s) for d in (1.5, 1.6, 1.7) for s in (1.0, 2.0, 3.0)]
    rows += [("front torque", t, s) for t in (1.4, 1.7, 2.0) for s in (1.0, 2.0, 3.0)]
    rows += [("pitch rate", t, s) for t in (0.01, 0.02, 0.04) for s in (1.0, 2.0, 4.0)]
    rows += [("bogie", t, s) for t in (0.02, 0.03, 0.04) for s in (0.0, 0.5, 1.0)]
    if args.triggers:
        chosen = [name.strip() for name in args.triggers.split(",")]
        unknown = set(chosen) - {row[0] for row in rows}
        if unknown:
            parser.error(f"--triggers: unknown {sorted(unknown)}")
        rows = [row for row in rows if row[0] in chosen]
    what = "the estimator SMC with +1" if args.policy is None else f"{args.policy} with full-torque"
    print(f"the step, {where} seeds {seeds}: {what} bursts on every wheel")
    print("| trigger | threshold | burst s | goals | within the band | J/m |")
    print("|---|---:|---:|---:|---:|---:|")
    for trigger, threshold, burst in rows:
        goals, in_band, jm = run(seeds, trigger, threshold, burst, args.policy)
        n = len(seeds)
        print(f"| {trigger} | {threshold:g} | {burst:g} | {goals}/{n} | {in_band}/{n} | {jm:.1f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
