"""bekker.distributed on a real two-node Ray cluster on this machine (no mocks): RayVectorEnv bit
for bit against the local vector env, recovery from killed actors, the sharded evaluate and
compare against the local ones, and a small tuning run."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
import ray
from ray.cluster_utils import Cluster

import bekker
from bekker import benchmark, reproduce
from bekker.distributed import RayVectorEnv, compare, evaluate, tune
from bekker.errors import InputError, ResetNeeded

# Short episodes, so a few dozen steps see several autoresets (time-limit truncations). The
# rough scenario draws its terrain, soil and commanded speed per seed, so a sub-env seeded
# wrongly shows.
SHORT = {"episode": {"time_limit_s": 0.6}}
MODES = ["next_step", "same_step", "disabled"]


def small_suite() -> benchmark.Suite:
    """traction-v1's flat task (speed and soil drawn per seed) cut to 1 m, 5 test seeds: the
    evaluations here take seconds, not minutes."""
    flat = benchmark.TRACTION_V1.task("flat")
    scenario = {**flat.scenario, "episode": {"goal_distance_m": 1.0, "time_limit_s": 40.0}}
    task = benchmark.Task("flat-1m", "1 m of flat ground", scenario, 5, 2)
    return benchmark.Suite("small-v1", "one short task", (task,))


@pytest.fixture(scope="module")
def cluster() -> Iterator[Cluster]:
    """A head and a second node, two CPUs each, on 127.0.0.1; Ray connected to it."""
    c = Cluster(initialize_head=True, head_node_args={"num_cpus": 2})
    c.add_node(num_cpus=2)
    c.wait_for_nodes()
    ray.init(address=c.address, logging_level="warning", log_to_driver=False)
    try:
        yield c
    finally:
        ray.shutdown()
        c.shutdown()


def assert_infos_equal(a: dict[str, Any], b: dict[str, Any], where: str = "infos") -> None:
    """Same keys, same masks, and bit-equal values wherever a key's mask is True."""
    assert a.keys() == b.keys(), f"{where}: keys {sorted(a.keys() ^ b.keys())} differ"
    for key, x in a.items():
        y = b[key]
        if isinstance(x, dict):
            assert_infos_equal(x, y, f"{where}[{key}]")
            continue
        mask = a.get(f"_{key}") if not key.startswith("_") else None
        if mask is not None:
            np.testing.assert_array_equal(mask, b[f"_{key}"])
            x, y = x[mask], y[mask]
        assert x.shape == y.shape, f"{where}[{key}]"
        if x.dtype == object:
            for u, v in zip(x, y, strict=True):
                assert (
                    (u is None and v is None)
                    or (isinstance(u, np.ndarray) and u.tobytes() == v.tobytes())
                    or u == v
                ), f"{where}[{key}]"
        else:
            assert x.dtype == y.dtype, f"{where}[{key}]: {x.dtype} vs {y.dtype}"
            assert x.tobytes() == y.tobytes(), f"{where}[{key}] differs"


def assert_step_equal(a: tuple[Any, ...], b: tuple[Any, ...], where: str) -> None:
    for name, x, y in zip(("obs", "rewards", "terminated", "truncated"), a[:4], b[:4], strict=True):
        assert x.dtype == y.dtype, f"{where}: {name}"
        assert x.shape == y.shape, f"{where}: {name}"
        assert x.tobytes() == y.tobytes(), f"{where}: {name} differs"
    assert_infos_equal(a[4], b[4], f"{where}: infos")


@pytest.mark.parametrize("num_actors", [1, 2])
@pytest.mark.parametrize("mode", MODES)
def test_matches_the_local_vector_env(cluster: Cluster, mode: str, num_actors: int) -> None:
    # 5 sub-envs: uneven shards (3 + 2) with two actors; 40 steps of 0.05 s over 0.6 s episodes.
    n = 5
    local = bekker.RoverVectorEnv("rough", n, autoreset_mode=mode, **SHORT)
    remote = RayVectorEnv("rough", n, num_actors=num_actors, autoreset_mode=mode, **SHORT)
    assert remote.shards == ((range(5),) if num_actors == 1 else (range(3), range(3, 5)))
    assert remote.observation_space == local.observation_space
    assert remote.action_space == local.action_space
    assert remote.metadata["autoreset_mode"] == local.metadata["autoreset_mode"]
    rng = np.random.default_rng(3)
    a, b = local.reset(seed=11), remote.reset(seed=11)
    assert a[0].tobytes() == b[0].tobytes()
    assert_infos_equal(a[1], b[1])
    ended = 0
    for t in range(40):
        actions = rng.uniform(-1, 1, (n, 3))
        sa, sb = local.step(actions), remote.step(actions)
        assert_step_equal(sa, sb, f"step {t}")
        ended += int((sa[2] | sa[3]).sum())
        if mode == "disabled" and (sa[2] | sa[3]).any():
            done = sa[2] | sa[3]
            ra = local.reset(options={"reset_mask": done})
            rb = remote.reset(options={"reset_mask": done})
            assert ra[0].tobytes() == rb[0].tobytes()
            assert_infos_equal(ra[1], rb[1])
    assert ended >= 2 * n  # the run did cross autoresets
    # A list of seeds, as the local env takes it.
    a, b = local.reset(seed=[5, 5, 9, 1, 2]), remote.reset(seed=[5, 5, 9, 1, 2])
    assert a[0].tobytes() == b[0].tobytes()
    remote.close()
    local.close()


def test_send_recv_and_bad_input_leave_the_env_unchanged(cluster: Cluster) -> None:
    n = 4
    local = bekker.RoverVectorEnv("flat", n, **SHORT)
    remote = RayVectorEnv("flat", n, num_actors=2, **SHORT)
    with pytest.raises(ResetNeeded):
        remote.step(np.zeros((n, 3)))
    local.reset(seed=0)
    remote.reset(seed=0)
    for bad in (np.zeros((n - 1, 3)), np.full((n, 3), np.nan), [["a"] * 3] * n):
        with pytest.raises(InputError):
            remote.step(bad)
    with pytest.raises(InputError, match="nothing is pending"):
        remote.recv()
    remote.send(np.full((n, 3), 0.5))
    with pytest.raises(InputError, match="pending"):
        remote.send(np.full((n, 3), 0.5))
    with pytest.raises(InputError, match="pending"):
        remote.reset(seed=1)
    # The bad calls changed nothing: the step sent now is the local env's first.
    assert_step_equal(local.step(np.full((n, 3), 0.5)), remote.recv(), "after bad input")
    state = remote.get_state(3)
    local_state = local.get_state(3)
    assert state.to_bytes() == local_state.to_bytes()
    remote.close()


def test_what_the_ray_env_lacks_is_what_the_readme_lists() -> None:
    # The README calls RayVectorEnv the local vector env on Ray and lists what it lacks; this
    # keeps the list true: what the local env has and the Ray env lacks is exactly the list.
    import inspect
    from pathlib import Path

    readme = (Path(__file__).resolve().parent.parent / "README.md").read_text(encoding="utf-8")
    text = " ".join(readme.split())
    listed = (
        "its `send` takes an action for every sub-env — no `env_ids`, `batch_size` or "
        "`async_reset` —, and it has no `get_attr`/`set_attr`/`call`, no `render`, no `clone` and "
        "no `observations`"
    )
    assert listed in text
    assert list(inspect.signature(RayVectorEnv.send).parameters) == ["self", "actions"]
    lacking = {
        name
        for name in vars(bekker.RoverVectorEnv)
        if not name.startswith("_") and name not in vars(RayVectorEnv)
    }
    assert lacking == {
        "async_reset",
        "call",
        "clone",
        "get_attr",
        "observations",
        "render",
        "set_attr",
    }, "RayVectorEnv's interface changed: update the README's list"


def test_rejects_bad_construction(cluster: Cluster) -> None:
    for kwargs, message in (
        ({"num_actors": 0}, "num_actors"),
        ({"num_actors": 5}, "exceeds num_envs"),
        ({"num_actors": True}, "integer"),
        ({"checkpoint_every": -1}, "checkpoint_every"),
        # the two-node cluster has 4 CPUs: Ray would keep these actors pending for ever
        ({"num_actors": 2, "num_cpus_per_actor": 3}, "CPUs, but the Ray cluster has 4"),
    ):
        with pytest.raises(InputError, match=message):
            RayVectorEnv("flat", 4, **kwargs)
    with pytest.raises(bekker.ConfigError):
        RayVectorEnv("flat", 4, episode={"no_such_key": 1})


@pytest.mark.parametrize(("how", "recovery"), [("ray.kill", "restarted"), ("replace", "replaced")])
def test_a_killed_actor_resumes_bit_for_bit(cluster: Cluster, how: str, recovery: str) -> None:
    n = 6
    local = bekker.RoverVectorEnv("rough", n, autoreset_mode="same_step", **SHORT)
    remote = RayVectorEnv(
        "rough",
        n,
        num_actors=2,
        autoreset_mode="same_step",
        checkpoint_every=5,
        max_restarts=0 if how == "replace" else 3,
        **SHORT,
    )
    rng = np.random.default_rng(0)
    local.reset(seed=42)
    remote.reset(seed=42)
    failed_steps = []
    for t in range(30):
        if t == 14:
            victim = remote.actors[1]
            if how == "ray.kill":
                ray.kill(victim, no_restart=False)
            else:
                os.kill(ray.get(victim.pid.remote()), signal.SIGKILL)
        actions = rng.uniform(-1, 1, (n, 3))
        sa, sb = local.step(actions), remote.step(actions)
        infos = dict(sb[4])
        if "actor_failed" in infos:
            failed_steps.append(t)
            np.testing.assert_array_equal(infos.pop("actor_failed"), [0, 0, 0, 1, 1, 1])
            assert infos.pop("_actor_failed").all()
        assert_step_equal(sa, (*sb[:4], infos), f"step {t}")
    # ray.kill is asynchronous: the step that notices may be a few after the kill.
    assert len(failed_steps) == 1, failed_steps
    assert 14 <= failed_steps[0] <= 19, failed_steps
    (failure,) = remote.failures
    assert failure.actor == 1
    assert failure.sub_envs == range(3, 6)
    assert failure.recovery == recovery
    # Checkpoints every 5 steps: the replay is the steps since the last one and the failed step.
    assert 1 <= failure.replayed <= 5
    remote.close()


def test_evaluate_matches_the_local_run(cluster: Cluster) -> None:
    suite = small_suite()
    local = benchmark.evaluate("smc", suite, progress=False, num_threads=1)
    sharded = evaluate("smc", suite, shard_size=2)  # 5 seeds: shards of 2 + 2 + 1
    assert len({e.end_reason for e in local.episodes} | {e.energy_j for e in local.episodes}) > 2
    assert sharded.episodes == local.episodes
    assert sharded.overall() == local.overall()
    assert sharded.env_steps == local.env_steps
    assert sharded.label == local.label
    assert sharded.split == "test"


def test_compare_matches_the_local_run(cluster: Cluster) -> None:
    runs, terrains = ["velocity-only", "proposed (smc)"], ["flat", "rough"]
    local = reproduce.compare(3, progress=None, runs=runs, terrains=terrains)
    assert compare(3, shard_size=2, progress=None, runs=runs, terrains=terrains) == local


def test_tune_writes_a_config_the_benchmark_takes(cluster: Cluster, tmp_path: Any) -> None:
    suite = small_suite()
    result = tune(
        "smc", num_samples=3, suite=suite, train_seeds=2, out_dir=tmp_path, max_concurrent=2
    )
    assert len(result.trials) == 3
    # The first trial runs the default gains, so the best is at least as good on the train split.
    assert result.best_train["return"] >= result.default_train["return"] - 1e-9
    path = tmp_path / "controller.json"
    config = json.loads(path.read_text())
    assert config == result.best_config
    assert config["kind"] == "smc"
    assert bekker.baselines.controller_config(config) == config
    again = benchmark.evaluate(str(path), suite, progress=False)
    assert again.episodes == result.tuned_test.episodes
    summary = json.loads((tmp_path / "tune.json").read_text())
    assert summary["tuned_test"] == result.tuned_test.overall()
    assert (tmp_path / "leaderboard.md").exists()


def test_bad_tune_arguments(cluster: Cluster, tmp_path: Any) -> None:
    with pytest.raises(InputError, match="cannot tune"):
        tune("energy_optimal", out_dir=tmp_path)
    with pytest.raises(InputError, match="not train seeds"):
        tune("smc", train_seeds=2_000_000, out_dir=tmp_path)


def test_import_bekker_does_not_import_ray() -> None:
    code = "import sys, bekker; assert 'ray' not in sys.modules, 'bekker imported ray'"
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)


def test_without_ray_the_import_error_names_the_extra() -> None:
    code = (
        "import sys; sys.modules['ray'] = None\n"
        "try:\n    import bekker.distributed\nexcept ImportError as e:\n    print(e)\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], check=True, timeout=120, capture_output=True, text=True
    ).stdout
    assert "pip install 'bekker[ray]'" in out
