"""``python -m bekker config``: the scenario config's JSON Schema, or a scenario with every field
resolved (:mod:`bekker.config`)."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from typing import Any

from bekker.config import schema
from bekker.envs import resolve_scenario, scenario_names

__all__ = ["main"]


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m bekker config``: print the schema or a resolved scenario as JSON."""
    parser = argparse.ArgumentParser(
        prog="bekker config",
        description="Print the scenario config's JSON Schema, or a scenario with every field "
        "resolved (defaults filled in, overrides merged, validated).",
    )
    parser.add_argument(
        "scenario",
        nargs="?",
        help=f"a built-in ({', '.join(scenario_names())}) or a scenario JSON file",
    )
    parser.add_argument("--schema", action="store_true", help="print the JSON Schema")
    parser.add_argument(
        "--set",
        metavar="JSON",
        default="{}",
        help="a JSON object of overrides merged into the scenario",
    )
    args = parser.parse_args(argv)
    if args.schema == (args.scenario is not None):
        parser.error("give either --schema or a scenario")
    if args.schema:
        out: dict[str, Any] = schema()
    else:
        try:
            overrides = json.loads(args.set)
        except json.JSONDecodeError as exc:
            parser.error(f"--set is not JSON: {exc}")
        if not isinstance(overrides, dict):
            parser.error("--set must be a JSON object")
        out = resolve_scenario(args.scenario, **overrides)
    json.dump(out, sys.stdout, indent=2, ensure_ascii=False)
    sys.stdout.write("\n")
    return 0
