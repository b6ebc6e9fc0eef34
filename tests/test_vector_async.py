"""The vector env's ecosystem interfaces (issue 16): EnvPool's asynchronous send / recv with a
batch smaller than the env, and Gymnasium's get_attr / set_attr / call for live scenario changes
applied at each sub-env's next reset."""

from __future__ import annotations

import copy
import pickle
import time

import numpy as np
import pytest

import bekker
from bekker.errors import ConfigError, InputError

SHORT = {"episode": {"time_limit_s": 0.5}}  # 10 steps of 0.05 s


def _action(i: int, t: int) -> np.ndarray:
    """Sub-env i's action at its own step t."""
    x = np.sin(0.3 * t + i)
    return np.array([x, 0.7 * abs(x), 1.0 - 0.4 * x])


def _sync(scenario: str, n: int, steps: int, **kw: object) -> list[list[tuple]]:
    """Each sub-env's (obs, reward, terminated, truncated) over the synchronous steps."""
    env = bekker.RoverVectorEnv(scenario, n, num_threads=1, **kw)  # type: ignore[arg-type]
    obs, _ = env.reset(seed=3)
    out: list[list[tuple]] = [[(obs[i].tobytes(), 0.0, False, False)] for i in range(n)]
    for t in range(steps):
        obs, rew, term, trunc, _ = env.step(np.stack([_action(i, t) for i in range(n)]))
        for i in range(n):
            out[i].append((obs[i].tobytes(), rew[i], term[i], trunc[i]))
    return out


def _async(
    scenario: str, n: int, steps: int, batch: int, threads: int, **kw: object
) -> tuple[list[list[tuple]], list[int]]:
    env = bekker.RoverVectorEnv(
        scenario,
        n,
        num_threads=threads,
        batch_size=batch,
        **kw,  # type: ignore[arg-type]
    )
    env.async_reset(seed=3)
    out: list[list[tuple]] = [[] for _ in range(n)]
    order: list[int] = []
    while any(len(r) <= steps for r in out):
        obs, rew, term, trunc, infos = env.recv()
        ids = infos["env_id"]
        assert obs.shape == (batch, env.single_observation_space.shape[0])
        assert infos["time_s"].shape == (batch,)
        for k, i in enumerate(ids):
            order.append(int(i))
            out[i].append((obs[k].tobytes(), rew[k], term[k], trunc[k]))
        env.send(np.stack([_action(int(i), len(out[i]) - 1) for i in ids]), ids)
    return [r[: steps + 1] for r in out], order


@pytest.mark.parametrize(
    ("scenario", "mode"), [("flat", "next_step"), ("rough", "same_step"), ("flat", "disabled")]
)
def test_async_trajectories_equal_the_synchronous_ones(scenario: str, mode: str) -> None:
    n, steps = 4, 22
    expected = _sync(scenario, n, steps, autoreset_mode=mode, **SHORT)
    for batch, threads in [(4, 1), (2, 2), (1, 3), (3, 2)]:
        got, order = _async(scenario, n, steps, batch, threads, autoreset_mode=mode, **SHORT)
        assert got == expected, (batch, threads)
        # The reset results come back by id.
        assert order[:n] == list(range(n))


def test_send_returns_at_once_and_the_order_is_the_send_order() -> None:
    env = bekker.RoverVectorEnv("rough", 8, batch_size=4, num_threads=1)
    env.async_reset(seed=0)
    _, _, _, _, infos = env.recv()
    assert infos["env_id"].tolist() == [0, 1, 2, 3]
    env.send(np.zeros((4, 3)), [3, 2, 1, 0])
    _, _, _, _, infos = env.recv()  # the other half's reset results, ready already
    assert infos["env_id"].tolist() == [4, 5, 6, 7]
    _, _, _, _, infos = env.recv()
    assert infos["env_id"].tolist() == [3, 2, 1, 0]


def test_send_returns_before_the_step_is_done() -> None:
    # 512 flat sub-envs on one thread step in several milliseconds; a send only queues them.
    # Best of five against best of five, so the shared machine's noise does not decide: a
    # send that stepped in the caller would take at least a step's time.
    n = 512
    sync = bekker.RoverVectorEnv("flat", n, num_threads=1)
    sync.reset(seed=0)
    actions = np.full((n, 3), 0.5)
    step_s = []
    for _ in range(5):
        started = time.perf_counter()
        sync.step(actions)
        step_s.append(time.perf_counter() - started)
    env = bekker.RoverVectorEnv("flat", n, num_threads=1)
    env.async_reset(seed=0)
    env.recv()
    send_s = []
    for _ in range(5):
        started = time.perf_counter()
        env.send(actions)
        send_s.append(time.perf_counter() - started)
        env.recv()
    assert min(send_s) < 0.3 * min(step_s), (send_s, step_s)


def test_bad_async_calls_raise_and_change_nothing() -> None:
    env = bekker.RoverVectorEnv("flat", 4, batch_size=2, **SHORT)
    with pytest.raises(InputError, match="async_reset"):
        env.send(np.zeros((1, 3)), [0])
    with pytest.raises(InputError, match="async_reset"):
        env.recv()
    env.async_reset(seed=1)
    with pytest.raises(InputError, match="in flight"):
        env.send(np.zeros((1, 3)), [0])
    env.recv()
    for actions, ids, what in [
        (np.zeros((1, 3)), [7], "out of range"),
        (np.zeros((1, 3)), [-1], "negative"),
        (np.zeros((2, 3)), [1, 1], "twice"),
        (np.zeros((2, 3)), [0], "shape"),
        (np.array([[0.0, np.nan, 0.0]]), [0], "finite"),
        (np.zeros((1, 3)), [2], "in flight"),
        (np.zeros((1, 3)), [0.5], "ints"),
    ]:
        with pytest.raises(InputError, match=what):
            env.send(actions, ids)
    assert env._env().outstanding == 2
    with pytest.raises(InputError, match="recv"):
        env.step(np.zeros((4, 3)))
    with pytest.raises(InputError, match="recv"):
        env.reset(seed=0)
    env.send(np.zeros((2, 3)), [1, 0])
    env.recv()
    env.recv()
    with pytest.raises(InputError, match="outstanding"):
        env.recv()
    # Everything received: the synchronous API works again, and pickling too.
    env.step(np.zeros((4, 3)))
    clone = pickle.loads(pickle.dumps(env))
    assert np.array_equal(clone.observations, env.observations)
    with pytest.raises(InputError, match="batch_size"):
        bekker.RoverVectorEnv("flat", 4, batch_size=5)


def test_set_attr_applies_at_the_next_reset_and_the_running_episode_is_unchanged() -> None:
    v = 200 / 3600
    live = bekker.RoverVectorEnv("flat", 2, **SHORT)
    plain = bekker.RoverVectorEnv("flat", 2, **SHORT)
    actions = np.full((2, 3), 0.6)
    for env in (live, plain):
        env.reset(seed=5)
        env.step(actions)
    live.set_attr("control.commanded_speed_m_s", [1.2 * v, v])
    assert live.get_attr("control.commanded_speed_m_s") == (1.2 * v, v)
    assert live.call("control.commanded_speed_m_s") == (1.2 * v, v)
    # Steps 1..9 finish the running episode exactly as without the change.
    for _ in range(9):
        a = live.step(actions)
        b = plain.step(actions)
        assert a[0].tobytes() == b[0].tobytes()
        assert np.array_equal(a[1], b[1])
    assert a[3].all()  # truncated at 0.5 s
    obs, *_ = live.step(actions)  # NEXT_STEP: the reset, with the new command
    speed = live.observation_names.index("commanded_speed")
    assert obs[:, speed].tolist() == pytest.approx([1.2 * v, v], rel=1e-6)
    assert [s["control"]["commanded_speed_m_s"] for s in live.call("episode_scenario")] == [
        1.2 * v,
        v,
    ]


def test_bad_set_attr_raises_config_error_and_changes_nothing() -> None:
    env = bekker.RoverVectorEnv("rough", 2)
    env.reset(seed=0)
    before = env.get_attr("scenario")
    with pytest.raises(ConfigError, match="the fields that can change"):
        env.set_attr("control.substeps", 5)
    with pytest.raises(ConfigError, match=r"terrain\.profile\.amplitude_m"):
        env.set_attr("terrain.profile.amplitude_m", -1.0)
    with pytest.raises(ConfigError, match="finite"):
        env.set_attr("reward.energy", float("nan"))
    with pytest.raises(InputError, match="num_envs"):
        env.set_attr("reward.energy", [1.0, 2.0, 3.0])
    with pytest.raises(InputError, match="not a field"):
        env.get_attr("reward.nope")
    assert env.get_attr("scenario") == before
    assert set(bekker.LIVE_FIELDS) >= {"control.commanded_speed_m_s", "terrain", "reward"}


def test_get_attr_of_a_range_that_names_no_field_raises_naming_the_ranges() -> None:
    # A typo in a range's key used to give (None, None): a range of no field reads as unset.
    env = bekker.RoverVectorEnv("rough", 2)
    ranges = env.get_attr("randomization.ranges.control.commanded_speed_m_s")
    assert ranges == ([150 / 3600, 250 / 3600],) * 2
    assert env.get_attr("randomization.ranges.start_x_m") == (None, None)  # a field, no range
    with pytest.raises(InputError) as err:
        env.get_attr("randomization.ranges.no_such_key")
    message = str(err.value)
    assert "randomization.ranges.no_such_key" in message
    assert "control.commanded_speed_m_s" in message  # the ranges set are named


def test_set_attr_is_much_cheaper_than_rebuilding_and_states_carry_the_change() -> None:
    env = bekker.RoverVectorEnv("rough", 64, **SHORT)
    env.reset(seed=0)
    started = time.perf_counter()
    env.set_attr("terrain.profile.amplitude_m", 0.03)
    env.set_attr("randomization.ranges.terrain.soil.cohesion_pa", [[600.0, 800.0]] * 64)
    took = time.perf_counter() - started
    started = time.perf_counter()
    bekker.RoverVectorEnv("rough", 64, **SHORT)
    rebuild = time.perf_counter() - started
    assert took < rebuild, (took, rebuild)
    for _ in range(11):  # past the NEXT_STEP reset at step 10
        env.step(np.full((64, 3), 0.5))
    drawn = env.call("episode_scenario")
    assert all(s["terrain"]["profile"]["amplitude_m"] == 0.03 for s in drawn)
    assert all(600.0 <= s["terrain"]["soil"]["cohesion_pa"] <= 800.0 for s in drawn)
    # A saved state restores the changed scenario on a fresh env, and a clone keeps it.
    state = env.get_state(3)
    fresh = bekker.RoverVectorEnv("rough", 1, **SHORT)
    fresh.set_state(0, state)
    assert fresh.get_attr("terrain.profile.amplitude_m") == (0.03,)
    twin = copy.deepcopy(env)
    a = env.step(np.full((64, 3), 0.5))
    b = twin.step(np.full((64, 3), 0.5))
    assert a[0].tobytes() == b[0].tobytes()


def test_set_attr_between_async_batches_keeps_the_asynchronous_mode() -> None:
    v = 200 / 3600
    env = bekker.RoverVectorEnv("flat", 4, batch_size=2, **SHORT)
    env.async_reset(seed=0)
    env.recv()
    with pytest.raises(InputError, match="outstanding"):
        env.set_attr("control.commanded_speed_m_s", 1.2 * v)
    env.recv()  # every result received
    env.set_attr("control.commanded_speed_m_s", 1.2 * v)
    speed = env.observation_names.index("commanded_speed")
    seen = []
    for _ in range(12):  # past every sub-env's NEXT_STEP reset at its step 10
        env.send(np.full((4, 3), 0.5))
        for _ in range(2):
            obs, *_ = env.recv()
            seen.append(obs[:, speed])
    assert seen[0].tolist() == pytest.approx([v, v], rel=1e-6)
    assert seen[-1].tolist() == pytest.approx([1.2 * v, 1.2 * v], rel=1e-6)
