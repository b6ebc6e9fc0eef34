"""The trainers learn (a short ARS run improves its validation return), draw only train seeds,
are deterministic whatever the thread count, and write what the benchmark reads back."""

from __future__ import annotations

import json
import math
import pathlib
import subprocess
import sys

import numpy as np
import pytest

import bekker
from bekker import benchmark, train
from bekker.cli import train as cli_train

#: A small problem: torque mode from the zero policy (no torque: immobilised), traction-v1's flat
#: task.
SMALL = {
    "suite": "traction-v1",
    "action_mode": "torque",
    "tasks": ("flat",),
    "validation_tasks": ("flat",),
    "tasks_per_iteration": 1,
    "directions": 4,
    "top": 2,
    "noise": 0.1,
    "step_size": 0.02,
}


def test_a_short_ars_run_improves_its_validation_return() -> None:
    # The CI smoke test of learning (≈ 15 s): twelve ARS iterations from the zero policy, which
    # stands still and is immobilised (return ≈ −3700 on every validation episode). Seeds 0–3
    # gain 943, 3308, 3087 and 11424 here; when the plateau is left is chance, and a change of
    # the physics at the 1e-6 level has kept seed 0 on it for all twelve. Six iterations or the
    # residual recipe's step of 0.005 do not reliably leave the immobilised plateau.
    result = train.train(iterations=12, eval_every=4, seed=0, progress=False, **SMALL)
    assert result.initial_validation_return < -3000
    assert result.best_validation_return > result.initial_validation_return + 500
    # The kept policy is the best iterate, and evaluates to its validation return.
    again = benchmark.evaluate(
        result.policy, "traction-v1", split="validation", tasks=["flat"], progress=False
    ).overall()["return"]
    assert again == pytest.approx(result.best_validation_return, rel=1e-12)
    meta = result.policy.metadata
    assert meta["trainer"] == "ars"
    assert meta["env"]["control"]["action_mode"] == "torque"
    assert meta["env_steps"] == result.env_steps > 0


def test_runs_are_deterministic_whatever_the_thread_count() -> None:
    a = train.train(iterations=2, eval_every=2, seed=3, num_threads=1, progress=False, **SMALL)
    b = train.train(iterations=2, eval_every=2, seed=3, num_threads=2, progress=False, **SMALL)
    # The last iterates (the best may still be the zero start): two updates moved them.
    assert a.final_policy is not None
    assert b.final_policy is not None
    assert np.any(a.final_policy.layers[0][0] != 0)
    for (wa, ba), (wb, bb) in zip(a.final_policy.layers, b.final_policy.layers, strict=True):
        np.testing.assert_array_equal(wa, wb)
        np.testing.assert_array_equal(ba, bb)
    np.testing.assert_array_equal(a.final_policy.obs_mean, b.final_policy.obs_mean)
    np.testing.assert_array_equal(a.final_policy.obs_std, b.final_policy.obs_std)
    assert [r["train_return"] for r in a.curve] == [r["train_return"] for r in b.curve]
    assert a.env_steps == b.env_steps


def test_training_draws_only_train_seeds() -> None:
    cfg = train.TrainConfig(**SMALL)
    trainer = train.Trainer(cfg, candidates=2)
    held_out = {
        s
        for t in benchmark.TRACTION_V1.tasks
        for split in ("test", "validation")
        for s in t.seeds(split)
    }
    drawn = [seed for _ in range(200) for _, seed in trainer.episodes()]
    assert all(0 <= s < benchmark.TRAIN_LIMIT for s in drawn)
    assert not set(drawn) & held_out
    assert len(set(drawn)) > 190


def test_cma_es_and_an_mlp_run_and_residual_defaults_sense_nothing_privileged() -> None:
    pytest.importorskip("cma")
    result = train.train(
        algo="cmaes",
        policy="mlp",
        hidden=(4,),
        population=4,
        iterations=2,
        eval_every=2,
        progress=False,
        **SMALL,
    )
    assert result.policy.kind == "mlp"
    assert result.policy.metadata["trainer"] == "cmaes"
    assert np.isfinite(result.best_validation_return)
    # CMA-ES moved the mean from the zero start.
    assert result.final_policy is not None
    assert any(np.any(w != 0) for w, _ in result.final_policy.layers)
    # The sensor-only residual track adds to the SMC on the rover's state estimator where the
    # suite senses as a rover does (traction-v2, the default), to the SMC on sensors alone on
    # traction-v1's ideal sensing.
    kwargs = train.TrainConfig(action_mode="residual", observation="sensors").env_kwargs()
    assert kwargs["base_controller"] == {"kind": "smc", "sensing": "estimated"}
    assert "privileged" not in kwargs["observation"]
    v1 = train.TrainConfig(suite="traction-v1", action_mode="residual").env_kwargs()
    assert v1["base_controller"] == {"kind": "smc", "sensing": "sensors"}
    priv = train.TrainConfig(action_mode="residual", observation="privileged").env_kwargs()
    assert priv["base_controller"] == "smc"
    assert all(priv["observation"]["privileged"].values())


def test_the_command_line_writes_the_policy_and_its_curve(tmp_path: pathlib.Path) -> None:
    out = tmp_path / "run"
    cmd = [
        sys.executable,
        "-m",
        "bekker",
        "train",
        "--action-mode",
        "torque",
        "--tasks",
        "flat",
        "--validation-tasks",
        "flat",
        "--tasks-per-iteration",
        "1",
        "--directions",
        "2",
        "--top",
        "1",
        "--iterations",
        "2",
        "--eval-every",
        "1",
        "--cost-weight",
        "5",
        "--out",
        str(out),
        "--no-leaderboard",
        "--quiet",
    ]
    done = subprocess.run(cmd, capture_output=True, text=True, check=True, timeout=300)
    assert "validation return" in done.stdout
    for name in ("policy.npz", "learning_curve.csv", "learning_curve.png", "train.json"):
        assert (out / name).stat().st_size > 0, name
    summary = json.loads((out / "train.json").read_text())
    assert summary["iterations"] == 2
    rows = (out / "learning_curve.csv").read_text().splitlines()
    assert rows[0].startswith("iteration,env_steps,wall_s,train_return,validation_return")
    assert len(rows) == 3
    # The benchmark reads the file back with its env options.
    policy = bekker.load_policy(out / "policy.npz")
    assert policy.env_kwargs()["control"]["action_mode"] == "torque"
    # The price of a step above the band is recorded, in the config and in the command.
    assert policy.metadata["config"]["cost_weight"] == 5.0
    assert "--cost-weight 5.0" in policy.metadata["command"]


def test_the_sb3_suite_env_steps_every_task_from_train_seeds_only() -> None:
    pytest.importorskip("stable_baselines3")
    from bekker.sb3 import make_sb3_suite_vec_env

    venv = make_sb3_suite_vec_env(envs_per_task=2, observation={"normalize": True})
    assert venv.num_envs == 2 * len(benchmark.TRACTION_V1.tasks)
    with pytest.raises(bekker.InputError, match="not train seeds"):
        venv.seed(benchmark.TRAIN_LIMIT - 5)
    venv.seed(0)
    obs = venv.reset()
    assert obs.shape == (venv.num_envs, 14)
    for _ in range(3):
        obs, rewards, _, infos = venv.step(np.zeros((venv.num_envs, 3)))
    assert len(infos) == venv.num_envs
    assert rewards.dtype == np.float32


def test_the_exported_ppo_actor_is_sb3s_deterministic_action() -> None:
    # PPO's policies are written as numpy policy files, evaluated without torch: the export
    # must be the actor itself.
    pytest.importorskip("stable_baselines3")
    from stable_baselines3 import PPO

    from bekker.sb3 import make_sb3_suite_vec_env

    cfg = train.TrainConfig(algo="ppo", tasks=("flat",), policy="mlp", hidden=(8,))
    trainer = train.Trainer(cfg, 1)
    venv = make_sb3_suite_vec_env(
        tasks=["flat"],
        envs_per_task=2,
        observation={"normalize": True},
        control={"action_mode": "torque"},
    )
    model = PPO(
        "MlpPolicy",
        venv,
        policy_kwargs={"net_arch": {"pi": [8], "vf": [8]}},
        seed=0,
        device="cpu",
        n_steps=64,
        batch_size=64,
    )
    model.learn(256)
    actor = train.numpy_actor(model, trainer)
    obs = np.random.default_rng(0).normal(size=(50, 14)) * 5
    expected, _ = model.predict(obs, deterministic=True)
    np.testing.assert_allclose(actor(obs), expected, atol=1e-6)
    # Large weights: the actions saturate, and both clip them to the action space's [−1, 1].
    import torch

    with torch.no_grad():
        model.policy.action_net.weight.mul_(100.0)
    actor = train.numpy_actor(model, trainer)
    expected, _ = model.predict(obs, deterministic=True)
    assert np.mean(np.abs(expected) == 1.0) > 0.3
    np.testing.assert_allclose(actor(obs), expected, atol=1e-6)


def test_the_sb3_suite_env_reports_finished_episodes_as_monitor_does() -> None:
    # SB3 logs ep_rew_mean from info["episode"]; PPO's learning curve reads it too.
    pytest.importorskip("stable_baselines3")
    from bekker.sb3 import make_sb3_suite_vec_env

    venv = make_sb3_suite_vec_env(tasks=["flat"], envs_per_task=2, episode={"time_limit_s": 0.5})
    venv.seed(0)
    venv.reset()
    total = np.zeros(2)
    for step in range(1, 11):  # 0.5 s at 0.05 s per step: the tenth step truncates
        _, rewards, dones, infos = venv.step(np.full((2, 3), 0.5))
        total += rewards
        if step < 10:
            assert not dones.any()
            assert all("episode" not in i for i in infos)
    assert dones.all()
    for info, ret in zip(infos, total, strict=True):
        assert info["episode"]["l"] == 10
        assert info["episode"]["r"] == pytest.approx(ret, rel=1e-5)


def test_the_sb3_suite_env_reports_each_steps_cost() -> None:
    # Full torque on traction-v2's flat task is above the speed band within a second (≈ 0.3 m/s
    # against a top of 1.2 × 0.04–0.07 m/s): its steps cost 1 each, and the episode's cost is
    # their sum, which is what PPO's reward is priced by (cost_weight).
    pytest.importorskip("stable_baselines3")
    from bekker.sb3 import make_sb3_suite_vec_env

    venv = make_sb3_suite_vec_env("traction-v2", 2, tasks=["flat"], episode={"time_limit_s": 2.0})
    venv.seed(0)
    venv.reset()
    costs = np.zeros(2)
    dones = np.zeros(2, dtype=bool)
    while not dones.all():
        _, _, dones, infos = venv.step(np.ones((2, 3)))
        costs += [i["cost"] for i in infos]
    assert all(c > 20 for c in costs)
    assert [i["episode_cost"] for i in infos] == costs.tolist()


def _ppo_on_flat(**settings: object) -> train.TrainResult:
    """PPO in torque mode on traction-v1's flat task, 2 sub-envs (a rollout: 256 steps × 2)."""
    pytest.importorskip("stable_baselines3")
    return train.train(
        suite="traction-v1",
        algo="ppo",
        action_mode="torque",
        tasks=("flat",),
        validation_tasks=("flat",),
        ppo_envs_per_task=2,
        progress=False,
        **settings,  # type: ignore[arg-type]
    )


def test_ppo_through_train_writes_a_numpy_policy_with_its_curve(tmp_path: pathlib.Path) -> None:
    result = _ppo_on_flat(policy="mlp", hidden=(8,), ppo_steps=2 * 256 * 2, eval_every=1)
    assert result.env_steps == 1024
    assert [r["iteration"] for r in result.curve] == [1, 2]
    assert all(math.isfinite(r["validation_return"]) for r in result.curve)
    vals = [result.initial_validation_return] + [r["validation_return"] for r in result.curve]
    assert result.best_validation_return == max(vals)
    assert result.policy.metadata["trainer"] == "ppo"
    assert result.policy.metadata["env_steps"] == 1024
    train.write_outputs(result, str(tmp_path))
    again = benchmark.evaluate(
        bekker.load_policy(tmp_path / "policy.npz"),
        "traction-v1",
        split="validation",
        tasks=["flat"],
        progress=False,
    ).overall()["return"]
    assert again == pytest.approx(result.best_validation_return, rel=1e-12)


def test_ppo_stopped_by_its_time_budget_reports_the_steps_it_ran() -> None:
    result = _ppo_on_flat(ppo_steps=10**6, eval_every=5, time_budget_s=1e-3)
    # One rollout (256 steps × 2 sub-envs), then the first step of the next, where it stopped.
    assert result.env_steps == 2 * 256 + 2
    assert result.policy.metadata["env_steps"] == result.env_steps
    # Retraining runs the one rollout it trained on, not the step of the next it stopped in.
    assert "--ppo-steps 512 " in result.policy.metadata["retrain_command"] + " "
    assert result.curve[-1]["env_steps"] == result.env_steps
    assert math.isfinite(result.curve[-1]["validation_return"])


@pytest.mark.parametrize(
    ("setting", "match"),
    [
        ({"algo": "sgd"}, "algo"),
        ({"directions": 4, "top": 9}, "top = 9 exceeds directions = 4"),
        ({"tasks": ("moon",)}, "no task 'moon'"),
        ({"seed": -1}, "seed"),
        ({"seed": 1.5}, "seed"),
        ({"tasks_per_iteration": 0}, "tasks_per_iteration"),
        ({"hidden": 16, "policy": "mlp"}, "hidden"),
        ({"step_size": "0.1"}, "step_size"),
        ({"time_budget_s": math.inf}, "time_budget_s"),
        ({"tasks": ()}, "tasks"),
        ({"tasks": "flat"}, "tasks"),
        ({"history": (5, 10)}, "history = "),
        ({"history": (0, 10, 10)}, "history = "),
        ({"history": (0, 1000)}, "longest lag"),
        ({"algo": "ppo", "history": (0, 10)}, "PPO trains memoryless"),
        ({"cost_weight": -1.0}, "cost_weight"),
        ({"algo": "ppo", "init": "pretrained/ars-linear-torque-v2"}, "PPO starts from"),
        ({"init": ""}, "init = ''"),
        ({"cost_weight": math.nan}, "cost_weight"),
    ],
)
def test_bad_settings_are_named_before_any_work(setting: dict, match: str) -> None:
    with pytest.raises(bekker.InputError, match=match):
        train.train(progress=False, **setting)


def test_the_cli_names_a_bad_hidden_or_base_controller() -> None:
    with pytest.raises(bekker.InputError, match="--hidden"):
        cli_train.main(["--policy", "mlp", "--hidden", "16,x", "--quiet"])
    with pytest.raises(bekker.InputError, match="--base-controller"):
        cli_train.main(["--base-controller", "{bad", "--quiet"])
    with pytest.raises(bekker.InputError, match="--history"):
        cli_train.main(["--history", "0,x", "--quiet"])


def test_the_cost_weight_prices_the_steps_above_the_band_in_training_and_validation() -> None:
    # Full torque on traction-v2's flat task drives far above the band (≈ 1,500 m/h against
    # 150–250): every step of its episodes costs 1, so the score less 10 per step is below the
    # return alone by 10 × the mean episode cost, which is most of the episode's steps.
    result = benchmark.evaluate(
        "full_torque", "traction-v2", split="validation", tasks=["flat"], progress=False
    )
    episodes = result.by_task("flat")
    mean_cost = float(np.mean([e.cost for e in episodes]))
    assert mean_cost > 0.5 * float(np.mean([e.steps for e in episodes]))
    plain = train.validation_score(result)
    assert plain == result.overall()["return"]
    assert train.validation_score(result, 10.0) == pytest.approx(plain - 10.0 * mean_cost)
    # The trainers' objective: an iteration's scores are its returns less the cost's price; on
    # the same seed and iterate, priced and unpriced runs see the same returns.
    small = {**SMALL, "suite": "traction-v2", "standardise_per_task": False}
    a = train.Trainer(train.TrainConfig(**small), candidates=2)
    b = train.Trainer(train.TrainConfig(**small, cost_weight=10.0), candidates=2)
    # A linear policy's last three parameters are its biases: no torque, and full torque.
    thetas = np.zeros((2, a.layout.size))
    thetas[1, -3:] = 1.0
    score_a, total_a = a.rollout(thetas)
    score_b, total_b = b.rollout(thetas)
    np.testing.assert_array_equal(total_a, total_b)
    np.testing.assert_array_equal(score_a, total_a)
    assert score_b[1] < score_a[1] - 1000  # full torque drives above the band
    assert score_b[0] == score_a[0]  # no torque: never above it


def test_a_run_can_start_from_a_policy_that_fits_it() -> None:
    # Fine-tuning a shipped policy: the run starts on its weights and its normalisation, so its
    # initial validation is the shipped policy's own score on the same episodes (to rounding: the
    # normalisation's std is carried as a running variance).
    name = "pretrained/ars-linear-torque-v2"
    flat = {
        "action_mode": "torque",
        "tasks": ("flat",),
        "validation_tasks": ("flat",),
        "tasks_per_iteration": 1,
        "directions": 1,
        "top": 1,
        "noise": 0.02,
        "step_size": 0.01,
    }
    result = train.train(init=name, iterations=1, eval_every=1, progress=False, **flat)
    shipped = benchmark.evaluate(
        bekker.load_policy(name), "traction-v2", split="validation", tasks=["flat"], progress=False
    ).overall()["return"]
    assert result.initial_validation_return == pytest.approx(shipped, rel=1e-9)
    assert "--init pretrained/ars-linear-torque-v2" in result.policy.metadata["command"]
    # One that does not fit is named: another action mode, another layout, another history.
    with pytest.raises(bekker.InputError, match="it was trained with"):
        train.train(init=name, iterations=1, progress=False, **{**flat, "action_mode": "residual"})
    with pytest.raises(bekker.InputError, match="its layers"):
        train.train(init=name, iterations=1, progress=False, policy="mlp", hidden=(4,), **flat)
    with pytest.raises(bekker.InputError, match="its history"):
        train.train(init=name, iterations=1, progress=False, history=(0, 10), **flat)
