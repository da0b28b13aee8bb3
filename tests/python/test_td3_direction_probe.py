"""bench/td3_direction_probe.py: the per-group weights of PCRL-TD3's direction, read from a checkpoint."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest
from tiny_configs import TINY_TD3

from pcrl.config import make_config
from pcrl.run import train

_PATH = Path(__file__).resolve().parents[2] / "bench" / "td3_direction_probe.py"
_SPEC = importlib.util.spec_from_file_location("td3_direction_probe", _PATH)
probe = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(probe)

TINY = {**TINY_TD3, "method": "preco"}


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    path = tmp_path_factory.mktemp("probe") / "run"
    train(make_config(**TINY), path, plots=False)
    return path


def test_ls_is_its_own_reference_and_shares_lie_between_uniform_and_one(run_dir):
    res = probe.probe(run_dir, batches=3, methods=["preco", "ls"], seed=0)
    info = res.pop("_")
    assert info["steps"] == 300 and info["actor_updates"] > 0
    # LS against itself: ratio 1, coefficients |p| in [1/sqrt(2), 1] for m = 2.
    assert res["ls"]["ratio"] == pytest.approx(1.0)
    assert 2**-0.5 - 1e-9 <= res["ls"]["c"] <= 1.0 + 1e-9
    for method in ("preco", "ls"):
        # The largest of the 4 groups takes at least the uniform 1/4 of |d|^2 and at most all of it.
        assert 0.25 - 1e-9 <= res[method]["top"] <= 1.0 + 1e-9, method
        assert res[method]["spread"] >= 1.0, method


def test_the_same_seed_gives_the_same_numbers(run_dir):
    assert probe.probe(run_dir, 2, ["preco"], 5) == probe.probe(run_dir, 2, ["preco"], 5)
