"""Training preferences on the simplex and its faces (``preference_sampling="faces"``, ``pcrl.preferences``)."""

from __future__ import annotations

import numpy as np
import pytest
from tiny_configs import TINY_TREE

import pcrl_core
from pcrl.algos import ppo
from pcrl.config import make_config
from pcrl.preferences import sample_preferences
from pcrl.seeding import derive_seed


def _round_prefs(monkeypatch, **settings) -> list[np.ndarray]:
    # The batch preferences of every update of round 0 and 1.
    seen = []
    real = ppo.update_direction

    def spy(config, batch, group_prefs, group_values, lam, **kw):
        seen.append(batch.prefs.numpy().copy())
        return real(config, batch, group_prefs, group_values, lam, **kw)

    monkeypatch.setattr(ppo, "update_direction", spy)
    trainer = ppo.Trainer(make_config(**{**TINY_TREE, "num_envs": 8, "timesteps_per_update": 24, **settings}))
    trainer.run_round(0)
    trainer.run_round(1)
    trainer.close()
    return seen


@pytest.mark.parametrize("sampling", ["simplex", "faces"])
def test_a_round_trains_on_the_preferences_of_its_sampler(monkeypatch, sampling):
    seen = _round_prefs(monkeypatch, reward_dim=4, preference_sampling=sampling, seed=3)
    assert seen
    # Each round's rows are the sampler's draw for that round (float32-rounded), one per env.
    expected = [
        sample_preferences(4, 8, derive_seed(3, r, 4), 0.1, faces=sampling == "faces").astype(np.float32)
        for r in (0, 1)
    ]
    rows = {tuple(row) for prefs in seen for row in prefs}
    assert rows == {tuple(row) for draw in expected for row in draw}
    on_faces = sum(int((np.asarray(row) == 0).any()) for row in rows)
    if sampling == "faces":
        # 71 % of the 4-objective test grid lies on faces: at least one of 16 draws does here.
        assert on_faces > 0
    else:
        assert on_faces == 0


def test_faces_keeps_the_uniform_draw_for_two_objectives():
    # With m = 2 the faces are the corners; the sampler stays uniform there.
    np.testing.assert_array_equal(
        sample_preferences(2, 50, 9, 0.1, faces=True), np.asarray(pcrl_core.sample_preferences(50, 2, 9))
    )


def test_faces_is_a_named_choice():
    with pytest.raises(ValueError, match="preference_sampling: expected simplex or faces or sphere-one-per-batch"):
        make_config(**TINY_TREE, preference_sampling="edges")
