"""docs/validation.md quotes the single-wheel validation tables exactly as
scripts/single_wheel_validation.py prints them from the installed model, and the multipass and
slip-sinkage tables as scripts/multipass.py and scripts/slip_sinkage.py print them (so a change
of the model that moves a number fails here until the page is regenerated)."""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))

import multipass  # noqa: E402
import single_wheel_validation as validation  # noqa: E402
import slip_sinkage  # noqa: E402


def test_the_validation_page_quotes_the_current_tables() -> None:
    page = (ROOT / "docs" / "validation.md").read_text()
    for name, lines in validation.tables().items():
        block = "\n".join(lines)
        assert block in page, f"docs/validation.md does not quote the current {name}:\n{block}"


def test_the_slip_sinkage_fit_reproduces_the_measured_ratio_it_was_fitted_to() -> None:
    # Fitted at a slip of 0.6 to Ding et al. 2011's smooth wheel (3.5 times the static sinkage,
    # inside Ding et al. 2010's published 3-7); the plain model stays near 1.
    n1, lines = validation.slip_sinkage_fit()
    assert 0.5 < n1 < 1.0
    last = lines[-1].split("|")
    assert last[1].strip() == "0.6"
    assert float(last[3]) < 1.1
    assert abs(float(last[5]) - 3.5) < 0.01


def test_the_validation_page_quotes_the_current_multipass_table() -> None:
    page = (ROOT / "docs" / "validation.md").read_text()
    block = multipass.table(multipass.rows())
    assert block in page, f"docs/validation.md does not quote the current multipass table:\n{block}"


def test_the_validation_page_quotes_the_current_slip_sinkage_table() -> None:
    page = (ROOT / "docs" / "validation.md").read_text()
    block = slip_sinkage.table(slip_sinkage.rows())
    assert block in page, (
        f"docs/validation.md does not quote the current slip-sinkage table:\n{block}"
    )
