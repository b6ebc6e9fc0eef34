"""Tuning a baseline's gains with Ray Tune and Optuna on the benchmark suite's train split."""

from __future__ import annotations

import csv
import json
import math
import os
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from ray import tune as ray_tune

from bekker.baselines import controller_config
from bekker.benchmark.leaderboard import leaderboard_markdown, write_leaderboard
from bekker.benchmark.policies import resolve_policy
from bekker.benchmark.results import Result
from bekker.benchmark.run import run_episodes
from bekker.benchmark.suite import TRACTION_V1, Suite, get_suite
from bekker.distributed._cluster import cluster_cpus, init
from bekker.distributed._evaluate import evaluate, split_seeds
from bekker.errors import InputError

__all__ = ["SEARCH_SPACES", "TuneResult", "tune"]

#: Each tunable baseline's gains: (option path, low, high), searched log-uniformly. The ranges
#: span about 4× either side of the defaults (SMC: ε 2, k 4, Δ 0.02, r1 1, r2 1; PID: kp 100,
#: ki 40), kd from 0.01 (the default 0 is kept by the default trial) to 40.
SEARCH_SPACES: dict[str, tuple[tuple[str, float, float], ...]] = {
    "smc": (
        ("epsilon", 0.5, 8.0),
        ("k", 1.0, 16.0),
        ("boundary_layer", 0.005, 0.08),
        ("r1", 0.25, 4.0),
        ("r2", 0.25, 4.0),
    ),
    "velocity_pid": (("pid.kp", 25.0, 400.0), ("pid.ki", 10.0, 160.0), ("pid.kd", 0.01, 40.0)),
    "velocity_pid_kn": (("pid.kp", 25.0, 400.0), ("pid.ki", 10.0, 160.0), ("pid.kd", 0.01, 40.0)),
}

#: The objective: the suite's headline metric, the mean return over its tasks (the leaderboard's
#: order; the v1 reward orders the reference policies as the engineering score does).
METRIC = "return"


@dataclass
class TuneResult:
    """What :func:`tune` found: the best config, every trial, and both configs on the test split."""

    baseline: str
    #: The tuned and the default controller configs (every option filled in).
    best_config: dict[str, Any]
    default_config: dict[str, Any]
    #: Each trial's gains and train-split metrics, in the order they finished.
    trials: list[dict[str, Any]]
    #: Train-split overall metrics of the best trial and of the default.
    best_train: dict[str, float]
    default_train: dict[str, float]
    #: Test-split results of the tuned and the default config.
    tuned_test: Result
    default_test: Result
    wall_s: float
    #: The files written.
    paths: list[str] = field(default_factory=list)

    def markdown(self) -> str:
        """The tuned and default configs' test-split leaderboard, with the gains and trials."""
        gains = ", ".join(
            f"{path} {_get(self.default_config, path):.4g} → {_get(self.best_config, path):.4g}"
            for path, _, _ in SEARCH_SPACES[self.baseline]
        )
        return (
            f"{self.baseline}: {len(self.trials)} trials on the train split "
            f"(mean return {self.default_train[METRIC]:.1f} default → "
            f"{self.best_train[METRIC]:.1f} tuned), {self.wall_s / 60:.1f} min\n\n"
            f"gains: {gains}\n\n" + leaderboard_markdown([self.default_test, self.tuned_test])
        )


def _get(config: Mapping[str, Any], path: str) -> float:
    value: Any = config
    for part in path.split("."):
        value = value[part]
    return float(value)


def _with_gains(config: Mapping[str, Any], gains: Mapping[str, float]) -> dict[str, Any]:
    out: dict[str, Any] = json.loads(json.dumps(config))
    for path, value in gains.items():
        *head, last = path.split(".")
        node = out
        for part in head:
            node = node[part]
        node[last] = float(value)
    return out


def _trial(
    params: dict[str, float],
    base: dict[str, Any],
    suite: Suite,
    tasks: list[str],
    train_seeds: int | None,
) -> None:
    """One trial: the config with ``params`` on the train split of each task, on one CPU."""
    spec = resolve_policy(controller_config(_with_gains(base, _unflat(params))))
    episodes = []
    for name in tasks:
        task = suite.task(name)
        got, _ = run_episodes(spec, task, split_seeds(task, "train", train_seeds), num_threads=1)
        episodes += got
    overall = Result(spec.label, suite.name, "train", episodes).overall()
    ray_tune.report({k: v if math.isfinite(v) else -1e9 for k, v in overall.items()})


def _flat(path: str) -> str:
    # Tune's param_space nests on dicts; flat keys with "/" keep each gain one parameter.
    return path.replace(".", "/")


def _unflat(params: Mapping[str, float]) -> dict[str, float]:
    return {k.replace("/", "."): float(v) for k, v in params.items()}


def tune(
    baseline: str = "smc",
    *,
    num_samples: int = 32,
    max_concurrent: int | None = None,
    seed: int = 0,
    suite: str | Suite = TRACTION_V1,
    tasks: Sequence[str] | None = None,
    train_seeds: int | None = 4,
    base_config: Mapping[str, Any] | None = None,
    out_dir: str | os.PathLike[str] = "results/tune",
    time_budget_s: float | None = None,
    address: str | None = None,
) -> TuneResult:
    """Searches ``baseline``'s gains (:data:`SEARCH_SPACES`) with Ray Tune and Optuna's TPE
    sampler (``OptunaSearch(seed=seed)``), the first trial being the default gains. Each trial
    runs the suite's ``tasks`` (all by default) on their first ``train_seeds`` train seeds (None:
    as many as the test split has) and scores the mean return over the tasks (the leaderboard's
    order). The best config and the default are then evaluated on the test split (sharded over
    the cluster) and written into ``out_dir``: ``controller.json`` (the tuned config, which
    ``bekker.benchmark.evaluate``, ``python -m bekker evaluate controller.json`` and the
    baselines take), ``tune.json`` (trials, train and test metrics), ``trials.csv`` and the
    leaderboard files.

    With ``max_concurrent=1`` the search is reproducible for a seed (TPE then sees the trials in
    order); with more (default: the cluster's CPUs) trials finish in a varying order.
    """
    if baseline not in SEARCH_SPACES:
        raise InputError(
            f"cannot tune {baseline!r}: tunable baselines are {', '.join(SEARCH_SPACES)}"
        )
    if isinstance(num_samples, bool) or not isinstance(num_samples, int) or num_samples < 1:
        raise InputError(f"num_samples must be a positive integer, got {num_samples!r}")
    from ray.tune.search import ConcurrencyLimiter
    from ray.tune.search.optuna import OptunaSearch

    s = get_suite(suite)
    names = [s.task(t).name for t in tasks] if tasks is not None else [t.name for t in s.tasks]
    for name in names:
        split_seeds(s.task(name), "train", train_seeds)  # checks the count before any trial
    default = controller_config(baseline if base_config is None else {**base_config})
    if default["kind"] != baseline:
        raise InputError(f"base_config is a {default['kind']}, not a {baseline}")
    space = SEARCH_SPACES[baseline]
    init(address)
    concurrent = cluster_cpus() if max_concurrent is None else int(max_concurrent)
    out = os.path.abspath(os.fspath(out_dir))
    os.makedirs(out, exist_ok=True)
    started = time.perf_counter()
    first = {_flat(p): max(lo, min(hi, _get(default, p))) for p, lo, hi in space}
    searcher = ConcurrencyLimiter(
        OptunaSearch(metric=METRIC, mode="max", seed=seed, points_to_evaluate=[first]),
        max_concurrent=concurrent,
    )
    trainable = ray_tune.with_resources(
        ray_tune.with_parameters(
            _trial, base=default, suite=s, tasks=names, train_seeds=train_seeds
        ),
        {"cpu": 1},
    )
    tuner = ray_tune.Tuner(
        trainable,
        param_space={_flat(p): ray_tune.loguniform(lo, hi) for p, lo, hi in space},
        tune_config=ray_tune.TuneConfig(
            search_alg=searcher,
            num_samples=num_samples,
            time_budget_s=time_budget_s,
        ),
        run_config=ray_tune.RunConfig(
            name=f"bekker-tune-{baseline}", storage_path=os.path.join(out, "ray"), verbose=0
        ),
    )
    grid = tuner.fit()
    trials = []
    for r in grid:
        if r.error is None and r.metrics and METRIC in r.metrics:
            trials.append(
                {
                    **_unflat(r.config),
                    **{k: float(r.metrics[k]) for k in ("return", "goal_rate", "energy_per_m")},
                }
            )
    if not trials:
        raise RuntimeError(f"no tuning trial finished (see {out}/ray for the trials' logs)")
    best = grid.get_best_result(metric=METRIC, mode="max")
    best_config = controller_config(_with_gains(default, _unflat(best.config)))
    # The default's own train numbers: the first trial ran its gains (clipped into the space).
    default_spec = resolve_policy(default, label=baseline)
    default_train = evaluate(
        default_spec, s, "train", tasks=names, train_seeds=train_seeds
    ).overall()
    best_train = {k: float(best.metrics[k]) for k in ("return", "goal_rate", "energy_per_m")}
    tuned_test = evaluate(best_config, s, "test", tasks=names, label=f"{baseline} (tuned)")
    default_test = evaluate(default_spec, s, "test", tasks=names)
    result = TuneResult(
        baseline,
        best_config,
        default,
        trials,
        best_train,
        default_train,
        tuned_test,
        default_test,
        time.perf_counter() - started,
    )
    result.paths = _write(result, out, seed, train_seeds, names)
    return result


def _write(
    result: TuneResult, out: str, seed: int, train_seeds: int | None, tasks: list[str]
) -> list[str]:
    paths = []
    controller = os.path.join(out, "controller.json")
    with open(controller, "w", encoding="utf-8") as f:
        json.dump(result.best_config, f, indent=2)
        f.write("\n")
    paths.append(controller)
    summary = os.path.join(out, "tune.json")
    with open(summary, "w", encoding="utf-8") as f:
        json.dump(
            {
                "baseline": result.baseline,
                "search_space": {p: [lo, hi] for p, lo, hi in SEARCH_SPACES[result.baseline]},
                "metric": f"mean {METRIC} over the tasks (train split)",
                "seed": seed,
                "train_seeds_per_task": train_seeds,
                "tasks": tasks,
                "trials": result.trials,
                "best_config": result.best_config,
                "default_config": result.default_config,
                "best_train": result.best_train,
                "default_train": result.default_train,
                "tuned_test": result.tuned_test.overall(),
                "default_test": result.default_test.overall(),
                "wall_s": result.wall_s,
            },
            f,
            indent=2,
        )
        f.write("\n")
    paths.append(summary)
    trials = os.path.join(out, "trials.csv")
    with open(trials, "w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, fieldnames=list(result.trials[0]))
        w.writeheader()
        w.writerows(result.trials)
    paths.append(trials)
    paths += write_leaderboard([result.default_test, result.tuned_test], out, plot=False)
    return paths
