"""Behaviour pinned bit for bit: trajectories, rewards, infos and saved-state bytes over the
built-in scenarios (single env in torque and residual mode, with a saved state restored; the
vector env under the SMC) and every task of the traction-v1 suite, against the record in
``tests/data/trajectory_record.json``.

The record was made by ``scripts/record_trajectories.py`` before the code was reorganised into
layers; a refactor must leave every digest as it is. A change meant to move the numbers rewrites
the record with that script and says so in its commit.
"""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import numpy as np
import pytest

_SCRIPT = Path(__file__).resolve().parent.parent / "scripts" / "record_trajectories.py"
_spec = importlib.util.spec_from_file_location("record_trajectories", _SCRIPT)
assert _spec is not None
assert _spec.loader is not None
rec = importlib.util.module_from_spec(_spec)
sys.modules["record_trajectories"] = rec
_spec.loader.exec_module(rec)

RECORD = json.loads(rec.RECORD.read_text())["digests"]
CASES = rec.cases()


def test_the_record_covers_every_case() -> None:
    assert sorted(RECORD) == sorted(CASES)


@pytest.mark.parametrize("name", sorted(RECORD))
def test_behaviour_is_bit_identical_to_the_record(name: str) -> None:
    assert CASES[name]() == RECORD[name], f"{name}: the trajectory differs from the record"


def test_the_digest_sees_a_one_ulp_change() -> None:
    """The digest covers the values' bits: a reward one ulp away gives another digest."""
    a, b = rec.Digest(), rec.Digest()
    a.add("r", 1.0)
    b.add("r", float(np.nextafter(1.0, 2.0)))
    assert a.hexdigest() != b.hexdigest()
