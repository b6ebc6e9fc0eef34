"""`python -m bekker bench` runs end to end (quick mode: short trials, so only sanity is checked,
never speed: the machines are shared and noisy)."""

from __future__ import annotations

import math

import pytest

from bekker import bench


@pytest.fixture(scope="module")
def quick() -> bench.Results:
    return bench.run(quick=True, progress=None)


def test_a_quick_bench_measures_every_row(quick: bench.Results) -> None:
    res = quick
    assert res.single[bench.BEKKER_ID] > 0
    assert res.single["Pendulum-v1"] > 0
    assert all(rate > 0 for per in res.vector.values() for rate in per.values())
    assert {"bekker make_vec, 1 thread", "SyncVectorEnv of bekker envs"} <= set(res.vector)
    k = res.kernels
    # Positive and finite only: how they compare is a benchmark's question, not a test's.
    for name in (
        "wheel_forces_ns",
        "wheel_forces_partials_ns",
        "substep_ns",
        "substep_reused_jacobian_ns",
    ):
        assert 0 < k[name] < 1e9, name
    assert 0.0 <= res.outside_rust_fraction < 1.0
    assert res.memory_per_env_bytes > 0
    assert math.isfinite(res.memory_per_env_bytes)
    table = bench.markdown(res)
    assert "| target | wanted | measured | met |" in table
    assert "HalfCheetah-v5" in table  # measured, or listed as not measured


def test_a_quick_bench_measures_envpool_at_bekkers_n_and_threads(quick: bench.Results) -> None:
    pytest.importorskip("envpool")
    res = quick
    assert set(res.envpool) == set(bench.ENVPOOL_PEERS)
    for task_id, per in res.envpool.items():
        assert set(per) == set(bench.ENVPOOL_THREADS), task_id
        assert all(rate > 0 and math.isfinite(rate) for rate in per.values()), task_id
    n = res.envpool_n
    for threads in bench.ENVPOOL_THREADS:
        assert res.vector[f"bekker make_vec, {bench._threads(threads)}"][n] > 0
    table = bench.markdown(res)
    assert f"N = {n}, sub-env steps/s | 1 thread | 2 threads |" in table
    for task_id in bench.ENVPOOL_PEERS:
        assert f"| EnvPool {task_id} | " in table
    assert "| bekker ÷ EnvPool HalfCheetah-v5, same threads | " in table
    assert "envpool not installed" not in table


def test_without_envpool_its_rows_say_so(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(bench, "_has_envpool", lambda: False)
    res = bench.run(quick=True, progress=None)
    assert res.envpool == {}
    assert any("envpool not installed" in m for m in res.missing)
    table = bench.markdown(res)
    for task_id in bench.ENVPOOL_PEERS:
        assert f"| EnvPool {task_id} | envpool not installed | envpool not installed |" in table
    assert "envpool 1." not in table  # no version claimed for what was not measured
