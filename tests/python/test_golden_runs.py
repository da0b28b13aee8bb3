"""Training results are pinned bit for bit: short runs of every method against tests/python/data/golden_runs.json.

The golden file was recorded before the run layer existed (the PPO trainer owned its run directory
then); the same settings and seed must give the same round records, final evaluation and selection.
"""

from __future__ import annotations

import json

import pytest
from golden_runs import CASES, DATA, run_case

GOLDEN = json.loads(DATA.read_text())


def test_every_case_has_a_golden_record():
    assert sorted(GOLDEN) == sorted(CASES)


@pytest.mark.parametrize("name", sorted(CASES))
def test_run_repeats_its_golden_record(name, tmp_path):
    got = run_case(CASES[name], tmp_path / name)
    want = GOLDEN[name]
    assert got["train"] == want["train"], f"{name}: round records differ"
    assert got["select"] == want["select"], f"{name}: selection records differ"
    assert got["eval"] == want["eval"], f"{name}: final evaluation differs"
    assert got.get("best") == want.get("best"), f"{name}: best.json differs"
