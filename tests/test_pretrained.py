"""The pretrained policies shipped in the package: each loads by name, still scores the row the
README and its own metadata give it (the same build is deterministic), and retraining it with its
recorded command starts on the same iterates; policies with memory behave as documented."""

from __future__ import annotations

import csv
import pathlib
import shlex

import numpy as np
import pytest

import bekker
from bekker import pretrained
from bekker.benchmark import evaluate, get_suite
from bekker.benchmark.generalisation import summary
from bekker.cli import evaluate as cli_evaluate
from bekker.cli import train as cli_train
from bekker.errors import ConfigError, InputError
from bekker.policies import History, NumpyPolicy

ROOT = pathlib.Path(__file__).resolve().parents[1]
NAMES = pretrained.names()


def test_the_package_ships_pretrained_policies_with_their_records() -> None:
    assert NAMES, "no pretrained policy is shipped"
    for name in NAMES:
        meta = pretrained.describe(name)
        assert meta["name"] == name
        assert meta["command"].startswith("python -m bekker train ")
        for key in ("seed", "suite", "bekker_version", "env_steps", "wall_s", "machine"):
            assert key in meta, (name, key)
        # Trained on the suite as it is now (its definition unchanged since).
        assert meta["suite_fingerprint"] == get_suite(meta["suite"]).fingerprint(), name
        assert set(meta["generalisation"]) >= {"held-out soil", "held-out family"}


@pytest.mark.parametrize("name", NAMES)
def test_each_pretrained_policy_still_scores_its_readme_row(name: str) -> None:
    policy = bekker.load_policy(f"pretrained/{name}")
    meta = policy.metadata
    # The numbers the README prints for it, from its metadata (the test split, one run).
    row = meta["test"]
    result = evaluate(f"pretrained:{name}", meta["suite"], "test", progress=False)
    got = summary(result)
    for key in ("goal_rate", "goal_in_band", "energy_per_m", "speed_error", "return"):
        assert got[key] == pytest.approx(row[key], rel=1e-9, abs=1e-9), key
    readme = (ROOT / "README.md").read_text(encoding="utf-8").splitlines()
    at = next((i for i, ln in enumerate(readme) if f"`pretrained/{name}`" in ln), None)
    assert at is not None, f"the README has no row of pretrained/{name}"
    # The row's columns by its table's header.
    top = at
    while readme[top - 1].startswith("|"):
        top -= 1
    header = [c.strip() for c in readme[top].strip("|").split("|")]
    cells = dict(zip(header, (c.strip() for c in readme[at].strip("|").split("|")), strict=True))
    assert cells["goal rate"] == f"{row['goal_rate']:.2f}"
    assert cells["goal in band"] == f"{row['goal_in_band']:.2f}"
    assert cells["speed error"] == f"{row['speed_error']:.2f}"
    assert cells["J/m"] == f"{row['energy_per_m']:.1f}"
    assert cells["return"] == f"{row['return']:.0f}"


@pytest.mark.parametrize("name", NAMES)
def test_retraining_with_the_recorded_command_starts_on_the_same_iterates(
    name: str, tmp_path: pathlib.Path
) -> None:
    meta = pretrained.describe(name)
    assert len(meta["first_iterates"]) >= 2
    # The first two of the recorded iterates (an iteration of the band policy's recipe, nine
    # tasks, takes 20 s on the 2-core VM).
    first = meta["first_iterates"][:2]
    args = shlex.split(meta["command"])[len(shlex.split("python -m bekker train")) :]
    n = len(first)
    out = tmp_path / "retrain"
    # Every core, whatever the run used: the iterates do not depend on the thread count; nor on
    # the validation (it draws nothing from the run's generator), so one task of it will do.
    args += ["--iterations", str(n), "--eval-every", str(n), "--threads", "0"]
    args += ["--validation-tasks", "flat", "--out", str(out)]
    assert cli_train.main([*args, "--no-leaderboard", "--quiet"]) == 0
    with open(out / "learning_curve.csv", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    assert [int(r["env_steps"]) for r in rows] == [r["env_steps"] for r in first]
    # The same iterates, so the same returns to the last bit (the csv holds the repr).
    assert [float(r["train_return"]) for r in rows] == [r["train_return"] for r in first]
    # The exact command: the iterations the run made, no time budget.
    exact = shlex.split(meta["retrain_command"])
    assert exact[exact.index("--iterations") + 1] == str(meta["iterations"])
    assert "--minutes" not in exact


def test_pretrained_names_load_both_ways_and_an_unknown_one_is_named() -> None:
    name = NAMES[0]
    a = bekker.load_policy(f"pretrained/{name}")
    b = bekker.load_policy(f"pretrained:{name}")
    for (wa, ba), (wb, bb) in zip(a.layers, b.layers, strict=True):
        np.testing.assert_array_equal(wa, wb)
        np.testing.assert_array_equal(ba, bb)
    with pytest.raises(ConfigError, match=f"no pretrained policy 'nope'.*{name}"):
        bekker.load_policy("pretrained/nope")
    with pytest.raises(ConfigError, match="no pretrained policy"):
        pretrained.path("../policies")


def test_the_command_line_evaluates_a_pretrained_policy(
    tmp_path: pathlib.Path, capsys: pytest.CaptureFixture[str]
) -> None:
    name = NAMES[0]
    argv = [f"pretrained:{name}", "--tasks", "flat", "--baselines", "none", "--quiet"]
    assert cli_evaluate.main([*argv, "--out", str(tmp_path), "--no-plot"]) == 0
    assert f"{name}:" in capsys.readouterr().out
    assert name in (tmp_path / "leaderboard.md").read_text(encoding="utf-8")


def test_a_history_holds_its_lags_and_starts_from_the_first_observation() -> None:
    h = History((0, 1, 3), n=2, dim=1)
    rows = [h.push(np.array([[t], [10.0 + t]])) for t in range(5)]
    # Step 0: every slot is the first observation.
    np.testing.assert_array_equal(rows[0], [[0, 0, 0], [10, 10, 10]])
    np.testing.assert_array_equal(rows[2], [[2, 1, 0], [12, 11, 10]])
    np.testing.assert_array_equal(rows[4], [[4, 3, 1], [14, 13, 11]])
    # A stream restarted (an autoreset episode) starts afresh; the other keeps its history.
    h.restart([False, True])
    np.testing.assert_array_equal(h.push(np.array([[5.0], [50.0]])), [[5, 4, 2], [50, 50, 50]])
    np.testing.assert_array_equal(h.push(np.array([[6.0], [60.0]])), [[6, 5, 3], [60, 50, 50]])
    with pytest.raises(InputError, match="reset mask"):
        h.restart([True])


def test_a_policy_with_memory_starts_each_task_afresh() -> None:
    # The benchmark runs each task with a fresh copy: a task's episodes are the same whether
    # another task ran before it in the same call or not.
    name = next(n for n in NAMES if bekker.load_policy(f"pretrained/{n}").has_memory)
    both = evaluate(
        f"pretrained:{name}", "traction-v2", "validation", tasks=["flat", "slope-4"], progress=False
    )
    alone = evaluate(
        f"pretrained:{name}", "traction-v2", "validation", tasks=["slope-4"], progress=False
    )
    assert [e.episode_return for e in both.by_task("slope-4")] == [
        e.episode_return for e in alone.by_task("slope-4")
    ]


def test_twice_the_sensing_noise_needs_the_rovers_sensors() -> None:
    from bekker.benchmark import TRACTION_V1, TRACTION_V2, noisier_sensors

    scaled = noisier_sensors(TRACTION_V2.task("flat").scenario, 2.0)["observation"]
    sensors = scaled["rover_sensors"]
    assert sensors["vo_noise_fraction"] == pytest.approx(0.04)
    assert sensors["vo_period_s"] == 2.0  # the timing unchanged
    with pytest.raises(InputError, match="sensing is 'ideal'"):
        noisier_sensors(TRACTION_V1.task("flat").scenario, 2.0)


def test_a_policy_with_memory_is_reset_per_episode_and_saved_with_its_lags(
    tmp_path: pathlib.Path,
) -> None:
    rng = np.random.default_rng(0)
    lags = (0, 2)
    w = rng.normal(size=(3, 4 * len(lags)))
    policy = NumpyPolicy([(w, np.zeros(3))], np.zeros(4), np.ones(4), lags=lags)
    assert policy.has_memory
    obs = rng.normal(size=(3, 4)) * 0.1
    first = policy(obs[0])
    # The history is the first observation repeated: W acts on [x, x].
    np.testing.assert_allclose(first, np.clip(w @ np.concatenate([obs[0], obs[0]]), -1, 1))
    policy(obs[1])
    third = policy(obs[2])
    np.testing.assert_allclose(third, np.clip(w @ np.concatenate([obs[2], obs[0]]), -1, 1))
    policy.reset()
    np.testing.assert_array_equal(policy(obs[0]), first)
    # The batch must stay the same size until a reset.
    with pytest.raises(InputError, match="same batch every step"):
        policy(obs[:2])
    fresh = policy.actor()
    assert fresh is not policy
    np.testing.assert_array_equal(fresh(obs[0]), first)
    path = tmp_path / "memory.npz"
    policy.save(path)
    loaded = bekker.load_policy(path)
    assert loaded.lags == lags
    np.testing.assert_array_equal(loaded(obs[0]), first)
    with pytest.raises(InputError, match="lags"):
        NumpyPolicy([(w, np.zeros(3))], np.zeros(4), np.ones(4), lags=(1, 2))
    with pytest.raises(InputError, match="do not take 4 inputs"):
        NumpyPolicy([(w, np.zeros(3))], np.zeros(4), np.ones(4))
