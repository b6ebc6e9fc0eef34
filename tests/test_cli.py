"""`python -m bekker` (what `make demo` runs)."""

from __future__ import annotations

import subprocess
import sys

from bekker.__main__ import main


def test_wheel_table_prints_both_tables(capsys) -> None:  # type: ignore[no-untyped-def]
    assert main(["wheel-table"]) == 0
    out = capsys.readouterr().out
    assert "wheel r = 0.15 m, b = 0.15 m, load W = 32.40 N" in out
    assert "SPEC.md §3 reference" in out
    # The SPEC's 0.3-slip row, as we compute it.
    assert "  0.30   15.035   15.03    1.003   1.003   0.952  0.952" in out


def test_bad_arguments_exit_with_a_message(capsys) -> None:  # type: ignore[no-untyped-def]
    assert main(["wheel-table", "--width", "-1", "--no-reference"]) == 2
    assert "wheel.width_m" in capsys.readouterr().err


def test_module_entry_point_runs() -> None:
    done = subprocess.run(
        [sys.executable, "-m", "bekker", "wheel-table", "--slips", "0.2", "--no-reference"],
        capture_output=True,
        text=True,
        check=True,
    )
    assert "0.20" in done.stdout
