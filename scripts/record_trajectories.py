"""Records, or checks, a fingerprint of the env's behaviour: trajectories, rewards, infos and
saved-state bytes over the built-in scenarios and the benchmark suite's tasks.

The record (``tests/data/trajectory_record.json``) was made before a change that must not alter
behaviour (a move of code, a refactor); ``tests/test_bit_identity.py`` runs the same episodes and
compares each case's SHA-256 digest, bit for bit. Run ``python scripts/record_trajectories.py``
to rewrite it, only when a change is meant to move the numbers (and say so in its commit).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

import bekker
from bekker import baselines
from bekker.benchmark import TRACTION_V1, resolve_policy, run_episodes

RECORD = Path(__file__).resolve().parent.parent / "tests" / "data" / "trajectory_record.json"
STEPS = 120  # control steps per single-env episode (6 s at the default 0.05 s)
SEEDS = (0, 1)


class Digest:
    """SHA-256 over every value fed, each tagged with its name so a reordering shows."""

    def __init__(self) -> None:
        self.h = hashlib.sha256()

    def add(self, name: str, value: Any) -> None:
        self.h.update(name.encode())
        if isinstance(value, Mapping):
            for k in value:  # in the mapping's order: an info dict's key order is behaviour too
                self.add(f"{name}.{k}", value[k])
        elif isinstance(value, (str, bytes)):
            self.h.update(value.encode() if isinstance(value, str) else value)
        elif isinstance(value, (list, tuple)):
            for i, v in enumerate(value):
                self.add(f"{name}[{i}]", v)
        elif value is None:
            self.h.update(b"None")
        else:
            arr = np.asarray(value)
            if arr.dtype.kind in "OUS":
                self.h.update(repr(arr.tolist()).encode())
            else:
                self.h.update(str(arr.dtype).encode())
                self.h.update(np.ascontiguousarray(arr).tobytes())

    def hexdigest(self) -> str:
        return self.h.hexdigest()


def _actions(seed: int, n: int, width: int) -> np.ndarray:
    """Alternating stretches of a constant 0.9 and of uniform random actions in [−1, 1]."""
    rng = np.random.default_rng(1000 + seed)
    a = rng.uniform(-1.0, 1.0, size=(n, width))
    a[(np.arange(n) // 10) % 2 == 0] = 0.9
    return a


def single_env_case(scenario: Any, seed: int, **kwargs: Any) -> str:
    """One episode of STEPS steps (reset on an end), with a saved state taken, restored and
    stepped from halfway: every observation, reward, flag, info and state byte goes in."""
    env = bekker.RoverEnv(scenario, **kwargs)
    d = Digest()
    obs, info = env.reset(seed=seed)
    d.add("reset", (obs, info))
    actions = _actions(seed, STEPS, 3)
    saved = None
    for t in range(STEPS):
        out = env.step(actions[t])
        d.add(f"step{t}", out)
        if t == STEPS // 2:
            saved = env.get_state()
            d.add("state", saved.to_bytes())
        if out[2] or out[3]:
            d.add(f"reset{t}", env.reset())
    assert saved is not None
    env.set_state(saved)
    for t in range(STEPS // 2 + 1, STEPS // 2 + 11):
        d.add(f"restored{t}", env.step(actions[t]))
    d.add("final_state", env.get_state().to_bytes())
    env.close()
    return d.hexdigest()


def vector_case(scenario: Any, seed: int) -> str:
    """A 4-sub-env vector env (next-step autoreset) under the SMC for STEPS steps."""
    env = bekker.RoverVectorEnv(scenario, 4, episode={"time_limit_s": 3.0})
    policy = baselines.smc(env)
    d = Digest()
    obs, info = env.reset(seed=seed)
    d.add("reset", (obs, info))
    for t in range(STEPS):
        out = env.step(policy(obs))
        obs = out[0]
        d.add(f"step{t}", out)
    d.add("state0", env.get_state(0).to_bytes())
    env.close()
    return d.hexdigest()


def suite_case(task_name: str, policy: str) -> str:
    """The first two test seeds of a traction-v1 task under a baseline, to the episodes' ends."""
    task = TRACTION_V1.task(task_name)
    episodes, steps = run_episodes(resolve_policy(policy), task, list(task.seeds("test"))[:2])
    d = Digest()
    d.add("steps", steps)
    for e in episodes:
        d.add(f"episode{e.seed}", dict(vars(e)))
    return d.hexdigest()


def cases() -> dict[str, Any]:
    """Every case by name, as a thunk."""
    out: dict[str, Any] = {}
    for name in bekker.scenario_names():
        for seed in SEEDS:
            out[f"single/{name}/torque/{seed}"] = lambda n=name, s=seed: single_env_case(n, s)
        out[f"single/{name}/residual/0"] = lambda n=name: single_env_case(
            n, 0, control={"action_mode": "residual"}
        )
        out[f"vector/{name}"] = lambda n=name: vector_case(n, 7)
    for task in TRACTION_V1.tasks:
        out[f"suite/{task.name}/smc"] = lambda t=task.name: suite_case(t, "smc")
    out["suite/step/full_torque"] = lambda: suite_case("step", "full_torque")
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--check", action="store_true", help="compare with the record instead")
    args = p.parse_args(argv)
    digests = {name: fn() for name, fn in cases().items()}
    if args.check:
        record = json.loads(RECORD.read_text())["digests"]
        bad = [k for k in record if digests.get(k) != record[k]]
        print("identical" if not bad else f"differ: {bad}")
        return 1 if bad else 0
    RECORD.write_text(
        json.dumps(
            {
                "made_with": "scripts/record_trajectories.py",
                "bekker_version": bekker.__version__,
                "digests": digests,
            },
            indent=1,
        )
        + "\n"
    )
    print(f"wrote {len(digests)} digests to {RECORD}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
