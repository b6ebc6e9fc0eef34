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

import json
from typing import Any

from bekker import _native

__all__ = ["schema"]


def schema() -> dict[str, Any]:
    """The scenario config's JSON Schema (draft 2020-12) as a dict."""
    result: dict[str, Any] = json.loads(_native.config_schema())
    return result
