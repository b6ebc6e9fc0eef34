"""The scenario config's JSON Schema and resolved scenarios, for the docs, editors and the CLI.

The schema is derived in the Rust core from the same types and serde attributes that parse a
scenario (``schemars``), so it describes exactly what :func:`bekker.resolve_scenario` accepts:
every section and field with its description (meaning, unit, default, allowed range), its
default, and ``additionalProperties: false`` wherever unknown keys are rejected. Point an editor's
JSON Schema support at the output of ``python -m bekker config --schema`` to get completion and
checking of scenario files.

Command line::

    python -m bekker config --schema                   # the JSON Schema
    python -m bekker config paper-slope                # a built-in scenario, every field resolved
    python -m bekker config examples/scenarios/soft-patch.json
    python -m bekker config rough --set '{"episode": {"time_limit_s": 60}}'
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from typing import Any

from bekker import _native
from bekker.envs import resolve_scenario, scenario_names

__all__ = ["main", "schema"]


def schema() -> dict[str, Any]:
    """The scenario config's JSON Schema (draft 2020-12) as a dict."""
    result: dict[str, Any] = json.loads(_native.config_schema())
    return result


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
