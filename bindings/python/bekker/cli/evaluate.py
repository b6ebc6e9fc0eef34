"""``python -m bekker evaluate``: policies on a benchmark suite's held-out seeds, and the
leaderboard beside the baselines (:mod:`bekker.benchmark`)."""

from __future__ import annotations

import argparse
import os
import time
from collections.abc import Callable, Sequence
from typing import Any

from bekker import pretrained
from bekker.benchmark.leaderboard import (
    DEFAULT_BASELINES,
    format_metric,
    leaderboard_markdown,
    write_leaderboard,
)
from bekker.benchmark.policies import REFERENCE_POLICIES, PolicySpec, resolve_policy
from bekker.benchmark.results import Result
from bekker.benchmark.run import evaluate_cached
from bekker.benchmark.suite import SUITES, TRACTION_V2, Suite, get_suite
from bekker.errors import ConfigError
from bekker.planner import METHODS, planner_spec

__all__ = ["main"]


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m bekker evaluate``: evaluate policies on a suite and write the leaderboard."""
    parser = argparse.ArgumentParser(
        prog="bekker evaluate",
        description="Evaluate policies on a benchmark suite's held-out seeds and write the "
        "leaderboard (Markdown, CSV, plot) with the baselines' rows beside them.",
    )
    parser.add_argument(
        "policies",
        nargs="*",
        help="what to evaluate: a controller name (smc, velocity_pid, energy_optimal, ...) or JSON "
        "config, a reference policy (zero_torque, full_torque, shuttle, overspeed), the privileged "
        "planner ceiling (planner, or planner:<method> with method cem, mppi or beam), a .npz "
        "policy file, a pretrained policy shipped with bekker (pretrained:NAME), an SB3 .zip "
        "model",
    )
    parser.add_argument("--suite", default=TRACTION_V2.name, choices=sorted(SUITES))
    parser.add_argument("--split", default="test", choices=["validation", "test"])
    parser.add_argument("--out", default="results/benchmark", help="output folder")
    parser.add_argument(
        "--baselines",
        default="default",
        help="rows beside the policies: 'default' (the controllers), 'all' (and the reference "
        "policies, the planner ceiling and the pretrained policies trained on the suite), "
        "'none', or a comma-separated list",
    )
    parser.add_argument("--threads", type=int, default=0, help="threads (default: one per core)")
    parser.add_argument("--tasks", help="comma-separated subset of the suite's tasks")
    parser.add_argument(
        "--soil",
        help="evaluate on this soil preset instead of the tasks' drawn soils (a held-out soil, "
        "e.g. regolith-simulant)",
    )
    parser.add_argument(
        "--sensing-noise",
        type=float,
        default=1.0,
        help="scale every noise of the rover's sensors (2: twice the default; held-out sensing)",
    )
    parser.add_argument("--no-plot", action="store_true", help="skip leaderboard.png")
    parser.add_argument("--no-cache", action="store_true", help="re-run the baselines' rows")
    parser.add_argument("--quiet", action="store_true", help="no progress bars")
    parser.add_argument(
        "--ray",
        metavar="ADDRESS",
        help="shard the episodes over a Ray cluster: 'auto' (the one this machine joined), "
        "HOST:PORT of its head, or 'local' (a cluster of this machine); needs the ray extra; "
        "the numbers are the local run's",
    )
    args = parser.parse_args(argv)
    suite = get_suite(args.suite)
    runner: Callable[..., Result] | None = None
    if args.ray and args.sensing_noise != 1.0:
        parser.error("--sensing-noise runs locally only (not with --ray)")
    if args.ray:
        try:
            from bekker import distributed
        except ImportError as exc:
            parser.error(str(exc))
        distributed.init(None if args.ray == "local" else args.ray)

        def runner(spec: Any, suite: Suite, split: str, **kwargs: Any) -> Result:
            kwargs.pop("num_threads", None)
            kwargs.pop("progress", None)
            return distributed.evaluate(spec, suite, split, **kwargs)

    rows: dict[str, Any] = {}
    if args.baselines in ("default", "all"):
        rows.update(DEFAULT_BASELINES)
    if args.baselines == "all":
        rows.update({name: name for name in REFERENCE_POLICIES})
        rows["planner"] = "planner"  # keyed by its label below
        rows.update({name: f"pretrained:{name}" for name in pretrained.names(suite.name)})
    elif args.baselines not in ("default", "none"):
        rows.update({name: name for name in args.baselines.split(",") if name})
    try:
        # A ready-made spec (the planner) keys its row by its own label.
        specs = {k: _policy(v) for k, v in rows.items()}
        rows = {(v.label if isinstance(v, PolicySpec) else k): v for k, v in specs.items()}
        policies = [_policy(p) for p in args.policies]
    except ConfigError as exc:
        parser.error(str(exc))
    given: set[str] = set()
    for p in policies:
        label = resolve_policy(p).label
        # A policy replaces the baseline row of its name; two policies of one name keep two rows.
        n = 2
        while label in given:
            label = f"{resolve_policy(p).label} ({n})"
            n += 1
        given.add(label)
        rows = {k: v for k, v in rows.items() if k != label}
        rows[label] = p
    if not rows:
        parser.error("nothing to evaluate: give a policy or --baselines")
    tasks = args.tasks.split(",") if args.tasks else None
    cache = None if args.no_cache else os.path.join(args.out, "cache")
    started = time.perf_counter()
    results = []
    for label, policy in rows.items():
        r = evaluate_cached(
            policy,
            suite,
            args.split,
            cache,
            runner,
            label=label,
            tasks=tasks,
            num_threads=args.threads,
            progress=not args.quiet,
            soil=args.soil,
            **({} if args.sensing_noise == 1.0 else {"sensing_noise": args.sensing_noise}),
        )
        results.append(r)
        o = r.overall()
        print(
            f"{label:>24s}: goal rate {o['goal_rate']:.2f}, "
            f"{format_metric(o['energy_per_m'], '.1f')} J/m, "
            f"slip excess {o['slip_excess']:.3f}, return {o['return']:.0f} "
            f"({r.env_steps:,} env steps, {r.wall_s:.1f} s, "
            f"{r.wall_s / max(len(r.episodes), 1):.2f} s per episode)"
        )
    paths = write_leaderboard(results, args.out, plot=not args.no_plot)
    print()
    print(leaderboard_markdown(results))
    print(
        f"\nwrote {', '.join(os.path.basename(p) for p in paths)} into {args.out}/ "
        f"({time.perf_counter() - started:.0f} s)"
    )
    return 0


def _policy(name: Any) -> Any:
    """A command-line policy: ``planner`` or ``planner:<method>`` is the planner ceiling
    (:func:`bekker.planner.planner_spec`, its defaults); anything else as given (for
    :func:`~bekker.benchmark.resolve_policy`)."""
    if not isinstance(name, str) or not (name == "planner" or name.startswith("planner:")):
        return name
    method = name.partition(":")[2] or None
    if method is not None and method not in METHODS:
        raise ConfigError(f"planner method {method!r} is not one of {list(METHODS)}")
    return planner_spec() if method is None else planner_spec(method)
