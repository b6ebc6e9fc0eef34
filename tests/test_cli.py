"""`python -m bekker` (what `make demo` runs)."""

from __future__ import annotations

import csv
import subprocess
import sys
from collections import Counter

from bekker import reproduce
from bekker.__main__ import main


def test_wheel_table_prints_both_tables(capsys) -> None:  # type: ignore[no-untyped-def]
    assert main(["wheel-table"]) == 0
    out = capsys.readouterr().out
    assert "wheel r = 0.15 m, b = 0.15 m, load W = 32.40 N" in out
    assert "Reference: an independent Wong–Reece integration" in out
    # The reference table's 0.3-slip row, as we compute it.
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


def test_reproduce_writes_the_plots_csv_and_the_table(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / "results"
    assert main(["reproduce", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    for name in (
        "fig4a_slope_velocity_only.png",
        "fig4b_slope_smc.png",
        "fig5_ditch.png",
        "torques_energy.png",
        "timeseries.csv",
        "results.md",
    ):
        assert (out / name).stat().st_size > 1000, name
    # Progress lines while it runs, then the table with the paper's energies beside ours.
    runs = len(reproduce.EXPERIMENTS) * len(reproduce.RUNS)  # 2 experiments × 10 controllers
    assert runs == 20
    assert f"[ 1/{runs}] paper-slope" in printed
    table = (out / "results.md").read_text()
    assert "| paper-slope | velocity-only |" in table
    assert "139.80" in table
    assert "| paper-ditch | proposed (smc) |" in table
    assert "51.50" in table
    # Every control step of every run: the paper's pair runs the whole 70 s (1400 steps + the
    # reset's row); a run that reaches the 5 m goal earlier ends there.
    rows = (out / "timeseries.csv").read_text().splitlines()
    assert rows[0].startswith("experiment,controller,time_s,distance_m")
    per_run = Counter(tuple(row.split(",")[:2]) for row in rows[1:])
    assert len(per_run) == runs
    for experiment in ("paper-slope", "paper-ditch"):
        assert per_run[(experiment, "velocity-only")] == 1401
        assert per_run[(experiment, "proposed (smc)")] == 1401


def test_compare_prints_a_row_per_controller(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    assert main(["compare", "--rough-seeds", "2", "--out", str(tmp_path)]) == 0
    printed = capsys.readouterr().out
    assert "| proposed (smc) |" in printed
    assert "| smc cascade |" in printed
    assert "(2/2)" in printed or "(1/2)" in printed or "(0/2)" in printed
    assert " 1 episode," in printed
    assert " 2 episodes," in printed
    with open(tmp_path / "compare.csv", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    smc_rough = [r for r in rows if r["controller"] == "proposed (smc)" and r["terrain"] == "rough"]
    assert len(smc_rough) == 1
    assert smc_rough[0]["episodes"] == "2"
    assert (tmp_path / "compare.png").stat().st_size > 0
    assert (tmp_path / "compare.md").read_text(encoding="utf-8").startswith("| controller |")


def test_a_quick_bench_table_says_when_a_peer_is_missing() -> None:
    from bekker import bench

    res = bench.Results(single={bench.BEKKER_ID: 1.0})
    table = bench.markdown(res)
    assert "nan×" not in table
    assert "not measured (peer missing)" in table


def test_version_and_a_closed_pipe() -> None:
    done = subprocess.run(
        [sys.executable, "-m", "bekker", "--version"], capture_output=True, text=True, check=True
    )
    assert done.stdout.startswith("bekker ")
    # A reader that stops early (`| head -1`) ends the command without a traceback.
    with subprocess.Popen(
        [sys.executable, "-m", "bekker", "wheel-table", "--slips", *["0.1"] * 4000],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    ) as proc:
        assert proc.stdout is not None
        assert proc.stderr is not None
        proc.stdout.readline()
        proc.stdout.close()
        err = proc.stderr.read().decode()
        proc.wait(timeout=60)
    assert "Traceback" not in err, err
