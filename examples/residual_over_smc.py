"""Residual RL over the paper's SMC: ARS learns a linear correction added to the SMC's torques,
on traction-v2's rover-sensing observation, then the correction is compared with the SMC on
held-out seeds.

    python examples/residual_over_smc.py            # ≈ 3 min on 2 cores

The zero residual is the base controller itself, so training starts from the SMC and keeps the best
iterate by validation return (it can only match or beat its start on the validation split). Here
the base is the SMC on the rover's state estimator (``{"kind": "smc", "sensing": "estimated"}``,
the trainers' default on traction-v2), so nothing privileged is used; pass
``base_controller="smc"`` to learn over the privileged SMC instead.
"""

from __future__ import annotations

import os

from bekker import benchmark, train

TASKS = ("ditch", "step", "slope-8")

result = train.train(
    suite="traction-v2",
    action_mode="residual",
    observation="sensors",
    tasks=TASKS,
    validation_tasks=TASKS,
    tasks_per_iteration=len(TASKS),
    directions=8,
    top=4,
    step_size=0.01,
    noise=0.02,
    iterations=20,
    eval_every=5,
    seed=0,
)
os.makedirs("results", exist_ok=True)
result.policy.save("results/residual_over_smc.npz")  # python -m bekker evaluate reads it
print(
    f"validation return {result.initial_validation_return:.0f} → "
    f"{result.best_validation_return:.0f} ({result.env_steps:,} env steps, {result.wall_s:.0f} s)"
)
BASE = {"kind": "smc", "sensing": "estimated"}  # what the residual adds to
for policy, label in ((result.policy, "ARS residual"), (BASE, "the base SMC")):
    r = benchmark.evaluate(
        policy, "traction-v2", "test", tasks=list(TASKS), label=label, progress=False
    )
    o = r.overall()
    print(
        f"{label:>14s}: goal rate {o['goal_rate']:.2f}, {o['energy_per_m']:.1f} J/m, "
        f"return {o['return']:.0f}"
    )
