"""`python -m bekker bench` runs end to end (quick mode: short trials, so only sanity is checked,
never speed: the machines are shared and noisy)."""

from __future__ import annotations

import math

from bekker import bench


def test_a_quick_bench_measures_every_row() -> None:
    res = bench.run(quick=True, progress=None)
    assert res.single[bench.BEKKER_ID] > 0
    assert res.single["Pendulum-v1"] > 0
    assert all(rate > 0 for per in res.vector.values() for rate in per.values())
    assert {"bekker make_vec, 1 thread", "SyncVectorEnv of bekker envs"} <= set(res.vector)
    k = res.kernels
    # Positive and finite only: how they compare is a benchmark's question, not a test's.
    for name in ("wheel_forces_ns", "substep_ns", "substep_fresh_jacobian_ns"):
        assert 0 < k[name] < 1e9, name
    assert 0.0 <= res.outside_rust_fraction < 1.0
    assert res.memory_per_env_bytes > 0
    assert math.isfinite(res.memory_per_env_bytes)
    table = bench.markdown(res)
    assert "| target | wanted | measured | met |" in table
    assert "HalfCheetah-v5" in table  # measured, or listed as not measured
