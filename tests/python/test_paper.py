"""The paper's numbers as data: keys, units converted to plain numbers, agreement across tables."""

from __future__ import annotations

import numpy as np
import pytest

import pcrl_core
from pcrl import paper
from pcrl.envs.profiles import PROFILES
from pcrl.registry import METHOD_NAMES

KEYS = {"hypervolume", "hypervolume_std", "cosine_similarity", "cosine_similarity_std", "source"}


@pytest.mark.parametrize("env,k,method", paper.paper_settings())
def test_every_entry_is_plain_numbers_of_a_known_setting(env, k, method):
    result = paper.paper_result(env, k, method)
    assert result is not None
    assert set(result) <= KEYS and result["source"].startswith("Table ")
    # Settings are pcrl's: a profile's env and reward_dim, a registered method (or the random agent).
    assert env in PROFILES and k in PROFILES[env].reward_dims
    assert method in METHOD_NAMES or method == "random"
    # CS is a cosine; a std is non-negative and below its mean.
    assert 0.0 < result["cosine_similarity"] <= 1.0
    for key in ("hypervolume", "cosine_similarity"):
        if key + "_std" in result:
            assert 0.0 <= result[key + "_std"] < result[key]


def test_units_are_converted_from_the_printed_scale():
    # Table 1 prints 15.61 in units of 1e3; Table 7 prints 6.85 in units of 1e6.
    assert paper.paper_result("fruit-tree", 6, "preco")["hypervolume"] == pytest.approx(15610.0)
    assert paper.paper_result("fruit-tree", 6, "preco")["hypervolume_std"] == pytest.approx(750.0)
    assert paper.paper_result("mo-ant-2obj", 2, "preco")["hypervolume"] == pytest.approx(6.85e6)
    assert paper.paper_result("fruit-tree", 3, "preco")["cosine_similarity"] == pytest.approx(0.84)


def test_tables_1_and_2_agree_where_they_overlap():
    # Table 2 repeats Table 1's 6-objective LS, EPO and PreCo rows; the data holds them once, so
    # the 6D Table 1 entries must sit beside Table 2's MORL methods at the same scale.
    six = {m: paper.paper_result("fruit-tree", 6, m) for m in ("ls", "epo", "preco", "capql-style", "pdmorl-style")}
    assert {r["source"] for r in six.values()} == {"Table 1", "Table 2"}
    # Table 2's order as printed: LS < CAPQL < PDMORL < EPO < PreCo in HV.
    order = ["ls", "capql-style", "pdmorl-style", "epo", "preco"]
    hvs = [six[m]["hypervolume"] for m in order]
    assert hvs == sorted(hvs)


def test_fruit_tree_hv_against_the_leaf_maximum():
    # Read at the right scale, every 3-objective HV lies below the depth-6 leaf maximum and the
    # 6-objective EPO and PreCo ones above it (the paper's evaluation samples actions; RESULTS.md).
    cases = [(3, m, True) for m in ("ls", "sdmgrad", "epo", "cagrad", "preco")]
    cases += [(6, "epo", False), (6, "preco", False), (6, "ls", True)]
    for k, method, below in cases:
        env = pcrl_core.FruitTreeEnv(depth=6, reward_dim=k)
        leaves = np.asarray(env.leaf_returns(1.0), dtype=np.float64)
        leaf_max = pcrl_core.hypervolume(leaves, np.zeros(k))
        hv = paper.paper_result("fruit-tree", k, method)["hypervolume"]
        assert (hv < leaf_max) == below, (k, method, hv, leaf_max)


def test_unreadable_or_unreported_settings_give_none():
    # Table 1's 4D cells of EPO, CAGrad and PreCo did not survive the extraction; Table 9 (MO-Hopper)
    # has no numbers; MGDA and 2-objective Fruit-Tree are not in the paper.
    for method in ("epo", "cagrad", "preco"):
        assert paper.paper_result("fruit-tree", 4, method) is None
    assert paper.paper_result("fruit-tree", 4, "ls") is not None
    assert paper.paper_result("mo-hopper-2obj", 2, "preco") is None
    assert paper.paper_result("fruit-tree", 6, "mgda") is None
    assert paper.paper_result("mo-ant", 3, "preco") is None
    assert paper.paper_result("no-such-env", 6, "preco") is None


def test_notes_name_the_reference_point_caveat():
    assert "reference point" in paper.paper_note("mo-reacher")
    assert paper.paper_note("mo-hopper") is None


def test_paper_result_for_a_run_config_checks_the_papers_settings():
    from pcrl.config import make_config

    assert paper.paper_result_for(make_config(reward_dim=5, method="preco")) == paper.paper_result(
        "fruit-tree", 5, "preco"
    )
    # The paper's Fruit-Tree is depth 6: a depth-5 run has no paper number.
    assert paper.paper_result_for(make_config(reward_dim=5, depth=5, method="preco")) is None
    # Nor has a run at a tenth of the paper's budget, or a run of another algorithm.
    assert paper.paper_result_for(make_config(reward_dim=5, method="preco", num_preference_samples=300)) is None
    full = make_config(env="mo-ant-2obj", reward_dim=2, method="preco")
    assert paper.paper_result_for(full) == paper.paper_result("mo-ant-2obj", 2, "preco")
    short = make_config(env="mo-ant-2obj", reward_dim=2, method="preco", total_steps=20_000)
    assert paper.paper_result_for(short) is None
    # The nested to_dict() form the sweep report reads gives the same answers.
    from types import SimpleNamespace

    for config in (full, short):
        assert paper.paper_result_for(SimpleNamespace(**config.to_dict())) == paper.paper_result_for(config)
