"""Evaluating a policy of your own on the traction-v1 suite's test split, beside the SMC.

    python examples/evaluate_my_policy.py        # ≈ 30 s

Any callable that maps an observation (or an (N, D) batch) to actions in [−1, 1]³ will do; so does
a saved policy file (``python -m bekker evaluate my_policy.npz``) or a Stable-Baselines3 model.
This one is a proportional speed hold with the torque split by the bogie angle (no privileged
state), written in a few lines of numpy.
"""

from __future__ import annotations

import numpy as np

from bekker import benchmark


def speed_hold(obs: np.ndarray) -> np.ndarray:
    """Full torque in proportion to the speed deficit; a little more on the wheels the bogie
    angle loads (observation components: 8 bogie angle, 9 speed estimate, 13 commanded speed)."""
    obs = np.atleast_2d(obs)
    u = np.clip(40.0 * (obs[:, 13] - obs[:, 9]) + 0.3, 0.0, 1.0)
    tilt = np.clip(obs[:, 8], -0.2, 0.2)
    return np.clip(u[:, None] * np.stack([1 - tilt, 1 + tilt, 1 + tilt], axis=1), -1.0, 1.0)


results = [
    benchmark.evaluate(speed_hold, label="speed_hold"),
    benchmark.evaluate("smc", label="smc"),
]
print(benchmark.leaderboard_markdown(results))
benchmark.write_leaderboard(results, "results/my_policy")
