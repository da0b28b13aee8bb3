"""Calibration (App. H): the GP and eq. 42's solver (pcrl.calibration), and a run's calibration (pcrl.calibrate)."""

from __future__ import annotations

import json

import numpy as np
import pytest

import pcrl
import pcrl_core
from pcrl import cli
from pcrl.calibration import (
    CalibratedAgent,
    CalibrationModel,
    SolverSettings,
    cosine_batch,
    psi_batch,
    resolve_candidates,
)


def _squared_direction(p: np.ndarray, radius: float = 10.0) -> np.ndarray:
    """A synthetic agent: for input p it reaches radius * p^2 / ||p^2||, a known distortion of the ray along p."""
    q = np.asarray(p, dtype=np.float64) ** 2
    return radius * q / np.linalg.norm(q, axis=-1, keepdims=True)


def _samples(m: int, n: int, seed: int = 1) -> np.ndarray:
    """The corners and n uniform preferences."""
    return np.concatenate([np.eye(m), np.asarray(pcrl_core.sample_preferences(n, m, seed))])


def _cs(prefs: np.ndarray, values: np.ndarray) -> float:
    """Mean cosine similarity, as the evaluation computes it."""
    return float(np.mean([pcrl_core.cosine_similarity(p, v) for p, v in zip(prefs, values)]))


@pytest.fixture(scope="module")
def synthetic3() -> CalibrationModel:
    """A model of the synthetic agent with 3 objectives (grid candidates)."""
    prefs = _samples(3, 60)
    return CalibrationModel.fit(
        prefs, _squared_direction(prefs), restarts=1, seed=0, solver=SolverSettings(candidates="grid")
    )


def test_batched_similarities_equal_the_core_row_by_row():
    rng = np.random.default_rng(7)
    for m in (2, 3, 5):
        grid = np.asarray(pcrl_core.preference_grid(m, 0.25))
        prefs = grid[rng.integers(0, len(grid), 200)]  # many rows with zero entries
        values = rng.normal(size=(200, m)) * 5
        values[:5] = 0.0
        psi = psi_batch(prefs, values)
        cos = cosine_batch(prefs, values)
        for i in range(200):
            assert psi[i] == pytest.approx(pcrl_core.psi(prefs[i], values[i]), rel=1e-12, abs=1e-12), (m, i)
            assert cos[i] == pytest.approx(pcrl_core.cosine_similarity(prefs[i], values[i]), rel=1e-12, abs=1e-15)


@pytest.mark.parametrize("m,similarity", [(2, "cosine"), (2, "psi"), (3, "cosine")])
def test_calibration_recovers_the_inverse_of_a_known_distortion(m, similarity, synthetic3):
    # The agent reaches p^2 / ||p^2||: the input that reaches the ray along p is sqrt(p) / sum(sqrt(p)).
    if m == 3 and similarity == "cosine":
        model = synthetic3
    else:
        prefs = _samples(m, 40)
        model = CalibrationModel.fit(
            prefs,
            _squared_direction(prefs),
            restarts=1,
            seed=0,
            solver=SolverSettings(similarity=similarity, candidates="grid"),
        )
    grid = np.asarray(pcrl_core.preference_grid(m, 0.1))
    solution = model.solve(grid)
    before, after = _cs(grid, _squared_direction(grid)), _cs(grid, _squared_direction(solution.inputs))
    assert before < 0.99 and after > 0.9995, (before, after)
    inverse = np.sqrt(grid) / np.sqrt(grid).sum(axis=1, keepdims=True)
    interior = np.all(grid > 0, axis=1)
    assert np.max(np.abs(solution.inputs[interior] - inverse[interior])) < 0.03
    # Every p' is on the simplex and scores at least what p itself scores under the model.
    assert np.all(solution.inputs >= 0) and np.allclose(solution.inputs.sum(axis=1), 1.0, atol=1e-12)
    assert np.all(solution.expected_similarity >= solution.identity_similarity)


def test_samples_candidates_keep_to_the_sampled_inputs(synthetic3):
    model = CalibrationModel.from_dict(
        {**synthetic3.to_dict(), "solver": {**synthetic3.to_dict()["solver"], "candidates": "samples"}}
    )
    grid = np.asarray(pcrl_core.preference_grid(3, 0.1))
    inputs = model.solve(grid).inputs
    sampled = {tuple(row) for row in np.round(model.prefs, 12)} | {tuple(row) for row in np.round(grid, 12)}
    assert all(tuple(row) in sampled for row in np.round(inputs, 12))
    # Coarser than the grid's search, still far better than no calibration.
    assert _cs(grid, _squared_direction(inputs)) > 0.99


def test_auto_candidates_follow_the_number_of_distinct_outcomes():
    prefs = _samples(3, 40)
    smooth = resolve_candidates(SolverSettings(), _squared_direction(prefs))
    leaves = np.where(prefs[:, :1] > 0.5, [[9.0, 1.0, 1.0]], [[1.0, 5.0, 8.0]])
    assert smooth.candidates == "grid"
    assert resolve_candidates(SolverSettings(), leaves).candidates == "samples"
    assert resolve_candidates(SolverSettings(candidates="grid"), leaves).candidates == "grid"


#: The outcomes of the discrete synthetic agent, and the one it reaches only when p_0 = 0.
_LEAVES = np.array([[9.0, 1.0, 1.0], [1.0, 9.0, 1.0], [1.0, 1.0, 9.0], [5.0, 5.0, 5.0], [6.0, 3.0, 0.5]])
_FACE_LEAF = np.array([0.5, 7.0, 7.0])


def _leaf_agent(p: np.ndarray) -> np.ndarray:
    """A synthetic greedy agent with discrete outcomes: the leaf with the highest p . leaf.

    With zero weight on objective 0 it also considers a leaf that ignores that objective, as a
    Fruit-Tree agent reaches outcomes on a face of the simplex that no interior input reaches.
    """
    p = np.atleast_2d(p)
    scores = p @ _LEAVES.T
    out = _LEAVES[np.argmax(scores, axis=1)].copy()
    face = (p[:, 0] == 0.0) & (p @ _FACE_LEAF > scores.max(axis=1))
    out[face] = _FACE_LEAF
    return out


@pytest.fixture(scope="module")
def leaves3() -> CalibrationModel:
    """A model of the discrete synthetic agent, fitted to the corners and 60 interior samples (auto: samples)."""
    prefs = _samples(3, 60)
    return CalibrationModel.fit(prefs, _leaf_agent(prefs), restarts=1, seed=0, solver=SolverSettings())


def _hv(values: np.ndarray) -> float:
    """Hypervolume from the origin."""
    return float(pcrl_core.hypervolume(np.ascontiguousarray(values), np.zeros(values.shape[1])))


def test_observed_candidates_move_p_only_to_a_better_observed_outcome(leaves3):
    assert leaves3.solver.candidates == "samples"
    grid = np.asarray(pcrl_core.preference_grid(3, 0.1))
    solution = leaves3.solve(grid)
    observed = {row.tobytes(): v for row, v in zip(leaves3.candidates(), leaves3.candidate_values())}
    moved = solution.moved
    assert 0 < moved.sum() < len(grid)
    # p stays where it stays; a moved p gets the observed input whose observed value is most similar to p.
    np.testing.assert_array_equal(solution.inputs[~moved], grid[~moved])
    cos = cosine_batch(grid[:, None, :], leaves3.candidate_values()[None, :, :])
    for i in np.flatnonzero(moved):
        value = observed[solution.inputs[i].tobytes()]
        assert cosine_batch(grid[i], value) == cos[i].max() == solution.expected_similarity[i]
    # A move is made only when it beats p's own forecast, and forecast() knows the observed values.
    assert np.all(solution.expected_similarity[moved] > solution.identity_similarity[moved])
    np.testing.assert_array_equal(solution.expected_similarity[~moved], solution.identity_similarity[~moved])
    forecast = leaves3.forecast(solution.inputs)
    np.testing.assert_array_equal(forecast[moved], _leaf_agent(solution.inputs[moved]))


def test_observed_candidates_on_the_faces_keep_the_outcomes_only_faces_reach(leaves3):
    from pcrl.preferences import sample_preferences

    grid = np.asarray(pcrl_core.preference_grid(3, 0.1))
    before = _leaf_agent(grid)
    face_only = np.all(before == _FACE_LEAF, axis=1)
    assert face_only.sum() >= 3 and not np.any(np.all(leaves3.values == _FACE_LEAF, axis=1))
    # Interior samples never show the face's outcome: a test point that reaches it moves to a worse cosine.
    solution = leaves3.solve(grid)
    interior = _leaf_agent(solution.inputs)
    lost = face_only & solution.moved
    assert np.any(cosine_batch(grid[lost], interior[lost]) < cosine_batch(grid[lost], before[lost]) - 0.05)
    # Observed candidates spread over the faces as the grid is show every outcome: no test p gets a worse
    # cosine, none of the outcomes is lost, CS rises and HV does not fall.
    data = leaves3.to_dict()
    model = CalibrationModel.from_dict(data)
    points = sample_preferences(3, 300, 5, 0.1, faces=True)
    model.add_observed(points, _leaf_agent(points))
    after = _leaf_agent(model.solve(grid).inputs)
    assert np.all(cosine_batch(grid, after) >= cosine_batch(grid, before) - 1e-12)
    assert {tuple(v) for v in before} <= {tuple(v) for v in after}
    assert _cs(grid, after) > _cs(grid, before) and _hv(after) >= _hv(before)
    # The observed candidates are stored and reloaded with the model, and solve alike.
    reloaded = CalibrationModel.from_dict(json.loads(json.dumps(model.to_dict())))
    np.testing.assert_array_equal(reloaded.observed_prefs, points)
    np.testing.assert_array_equal(reloaded.solve(grid).inputs, model.solve(grid).inputs)
    with pytest.raises(ValueError, match="p: expected entries summing to 1"):
        model.add_observed([[0.5, 0.6, 0.1]], [[1.0, 1.0, 1.0]])
    with pytest.raises(ValueError, match=r"values: expected shape \(1, 3\)"):
        model.add_observed([[0.5, 0.5, 0.0]], [[1.0, 1.0]])
    with pytest.raises(ValueError, match="expected 'samples' for observed candidate values, got 'grid'"):
        CalibrationModel.from_dict({**data, "solver": {**data["solver"], "candidates": "grid"}}).candidate_values()


#: A discrete agent that also reaches dominated outcomes: the outcome of the anchor direction closest to p.
_ANCHORS = np.array(
    [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 1.0, 1.0], [1.0, 1.0, 0.0], [0.0, 1.0, 1.0]]
)
_OUTCOMES = np.array(
    [[9.0, 1.0, 1.0], [1.0, 9.0, 1.0], [1.0, 1.0, 9.0], [5.0, 5.0, 5.0], [4.0, 4.0, 1.0], [1.0, 3.0, 3.0]]
)


def _dominated_agent(p: np.ndarray) -> np.ndarray:
    """Outcome i for the anchor with the highest cosine to p; (4, 4, 1) and (1, 3, 3) are dominated by (5, 5, 5)."""
    p = np.atleast_2d(p)
    return _OUTCOMES[np.argmax(cosine_batch(p[:, None, :], _ANCHORS[None, :, :]), axis=1)]


def _is_dominated(v: np.ndarray, others: np.ndarray) -> bool:
    """Whether some row of others is at least v everywhere and above it somewhere."""
    return bool(np.any(np.all(others >= v, axis=1) & np.any(others > v, axis=1)))


def test_nondominated_candidates_steer_only_to_pareto_outcomes():
    prefs = _samples(3, 60)
    solver = SolverSettings(nondominated=True)
    model = CalibrationModel.fit(prefs, _dominated_agent(prefs), restarts=1, seed=0, solver=solver)
    plain = CalibrationModel.fit(prefs, _dominated_agent(prefs), restarts=1, seed=0, solver=SolverSettings())
    from pcrl.preferences import sample_preferences

    points = sample_preferences(3, 300, 5, 0.1, faces=True)
    for m in (model, plain):
        m.add_observed(points, _dominated_agent(points))
    assert model.solver.candidates == "samples" and model.solver.nondominated
    values = model.candidate_values()
    kept = model.searched_candidates()
    # The searched inputs are exactly the first input of each non-dominated observed value.
    dominated = np.array([_is_dominated(v, values) for v in values])
    assert not dominated[kept].any() and dominated.sum() > 0
    firsts = {tuple(v): i for i, v in reversed(list(enumerate(values))) if not dominated[i]}
    assert sorted(firsts.values()) == kept.tolist()
    grid = np.asarray(pcrl_core.preference_grid(3, 0.1))
    # Without the option some test preferences are steered to (or stay at) a dominated outcome.
    reached_plain = _dominated_agent(plain.solve(grid).inputs)
    assert any(_is_dominated(v, _OUTCOMES) for v in reached_plain)
    # With it every p moves to the observed non-dominated input of highest cosine, and reaches a Pareto outcome.
    solution = model.solve(grid)
    assert solution.moved.all()
    reached = _dominated_agent(solution.inputs)
    assert not any(_is_dominated(v, _OUTCOMES) for v in reached)
    np.testing.assert_array_equal(model.forecast(solution.inputs), reached)
    cos = cosine_batch(grid[:, None, :], values[kept][None, :, :]).max(axis=1)
    np.testing.assert_array_equal(solution.expected_similarity, cos)
    # Stored and reloaded with the model; a file written before the option loads without it.
    data = json.loads(json.dumps(model.to_dict()))
    assert data["solver"]["nondominated"] is True
    np.testing.assert_array_equal(CalibrationModel.from_dict(data).solve(grid).inputs, solution.inputs)
    old = {**data, "solver": {k: v for k, v in data["solver"].items() if k != "nondominated"}}
    assert CalibrationModel.from_dict(old).solver.nondominated is False
    # The option needs observed outcomes: grid candidates, a smooth agent and a non-bool are refused.
    with pytest.raises(
        ValueError, match="nondominated: expected candidates 'samples' or 'auto'.*got candidates 'grid'"
    ):
        SolverSettings(candidates="grid", nondominated=True).validate()
    with pytest.raises(ValueError, match="nondominated: expected a bool, got 'yes'"):
        SolverSettings(nondominated="yes").validate()
    with pytest.raises(ValueError, match="nondominated: expected an agent with discrete outcomes"):
        CalibrationModel.fit(prefs, _squared_direction(prefs), restarts=1, seed=0, solver=solver)


def test_reloaded_model_predicts_and_solves_bit_for_bit(synthetic3):
    text = json.dumps(synthetic3.to_dict())
    assert "pickle" not in text
    reloaded = CalibrationModel.from_dict(json.loads(text))
    probe = np.concatenate([np.asarray(pcrl_core.preference_grid(3, 0.05)), _samples(3, 30, seed=9)])
    for got, want in zip(reloaded.predict(probe), synthetic3.predict(probe)):
        np.testing.assert_array_equal(got, want)
    grid = np.asarray(pcrl_core.preference_grid(3, 0.1))
    np.testing.assert_array_equal(reloaded.solve(grid).inputs, synthetic3.solve(grid).inputs)
    # Kernel hyper-parameters are the fitted ones, not re-optimized.
    for a, b in zip(reloaded.gps, synthetic3.gps):
        np.testing.assert_array_equal(a.kernel_.theta, b.kernel_.theta)


def test_solve_is_deterministic_and_independent_of_the_batch(synthetic3):
    grid = np.asarray(pcrl_core.preference_grid(3, 0.1))
    first = synthetic3.solve(grid).inputs
    np.testing.assert_array_equal(synthetic3.solve(grid).inputs, first)
    one_by_one = np.stack([synthetic3.solve(p).inputs[0] for p in grid[::7]])
    np.testing.assert_allclose(one_by_one, first[::7], rtol=0, atol=1e-12)


def test_another_seed_draws_other_monte_carlo_samples(synthetic3):
    data = synthetic3.to_dict()
    other = CalibrationModel.from_dict({**data, "solver": {**data["solver"], "seed": 5}})
    assert not np.array_equal(other.draws(), synthetic3.draws())
    np.testing.assert_array_equal(other.draws()[:64], -other.draws()[64:])  # antithetic pairs


def test_bad_inputs_get_clear_errors(synthetic3):
    with pytest.raises(ValueError, match="p: expected entries summing to 1"):
        synthetic3.solve([0.5, 0.6, 0.1])
    with pytest.raises(ValueError, match="p: expected 3 entries per preference"):
        synthetic3.solve([0.5, 0.5])
    with pytest.raises(ValueError, match="p: expected finite, non-negative entries"):
        synthetic3.solve([1.2, -0.2, 0.0])
    with pytest.raises(ValueError, match="similarity: expected one of cosine, psi, got 'l2'"):
        SolverSettings(similarity="l2").validate()
    with pytest.raises(ValueError, match="mc_samples: expected an even number >= 2, got 3"):
        SolverSettings(mc_samples=3).validate()
    prefs = _samples(3, 10)
    with pytest.raises(ValueError, match=r"values: expected shape \(13, 3\)"):
        CalibrationModel.fit(prefs, np.ones((13, 2)))
    with pytest.raises(ValueError, match="values: expected finite entries"):
        CalibrationModel.fit(prefs, np.full((13, 3), np.nan))
    data = synthetic3.to_dict()
    with pytest.raises(ValueError, match="expected a 'pcrl-calibration' file, got format 'other'"):
        CalibrationModel.from_dict({**data, "format": "other"})
    with pytest.raises(ValueError, match="expected calibration version 1 or 2, got 3"):
        CalibrationModel.from_dict({**data, "version": 3})
    # A version 1 file (written before observed candidates) still loads, with none, and solves alike.
    v1 = {k: v for k, v in data.items() if k not in ("observed_prefs", "observed_values")}
    old = CalibrationModel.from_dict({**v1, "version": 1})
    assert old.observed_prefs.shape == (0, 3)
    want = [0.2, 0.3, 0.5]
    assert np.array_equal(old.solve(want).inputs, CalibrationModel.from_dict(data).solve(want).inputs)
    with pytest.raises(ValueError, match="a malformed calibration"):
        CalibrationModel.from_dict({k: v for k, v in data.items() if k != "gp"})
    # Hyper-parameters that do not reproduce the stored predictions are caught on load.
    tampered = json.loads(json.dumps(data))
    tampered["gp"]["objectives"][0]["theta"][1] += 0.5
    with pytest.raises(ValueError, match="does not reproduce the stored predictions"):
        CalibrationModel.from_dict(tampered)


class _RecordingAgent:
    """A stand-in agent that records the preferences it is given."""

    def __init__(self, m: int):
        self.reward_dim = m
        self.config = None
        self.seen: list[np.ndarray] = []

    def act(self, obs, p, *, deterministic=True, rng=None):
        self.seen.append(np.atleast_2d(p).copy())
        return np.zeros(np.atleast_2d(obs).shape[0], dtype=np.int64)


def test_calibrated_agent_acts_on_p_prime_and_caches_per_distinct_p(synthetic3, monkeypatch):
    base = _RecordingAgent(3)
    agent = CalibratedAgent(base, synthetic3)
    calls = []
    solve = synthetic3.solve
    monkeypatch.setattr(synthetic3, "solve", lambda p: calls.append(np.atleast_2d(p).shape[0]) or solve(p))
    prefs = np.array([[0.2, 0.3, 0.5], [0.6, 0.2, 0.2], [0.2, 0.3, 0.5]])
    agent.act(np.zeros((3, 4)), prefs)
    agent.act(np.zeros(4), [0.6, 0.2, 0.2])
    assert calls == [2]  # two distinct preferences, solved together once
    expected = solve(prefs[:2]).inputs
    np.testing.assert_array_equal(base.seen[0], expected[[0, 1, 0]])
    np.testing.assert_array_equal(base.seen[1], expected[[1]])
    with pytest.raises(ValueError, match="p: expected entries summing to 1"):
        agent.act(np.zeros(4), [0.3, 0.3, 0.3])
    with pytest.raises(ValueError, match="calibration: expected 2 objectives"):
        CalibratedAgent(_RecordingAgent(2), synthetic3)


def test_cache_drops_the_least_recently_used(synthetic3):
    agent = CalibratedAgent(_RecordingAgent(3), synthetic3)
    agent._cache.limit = 2
    for p in ([1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]):
        agent.calibrated_preference(p)
    kept = [np.frombuffer(key) for key in agent._cache.entries]
    np.testing.assert_array_equal(kept, [[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])


def test_gp_figure_for_two_objectives(tmp_path):
    from pcrl.calibrate import plot_gp_fit

    prefs = _samples(2, 20)
    model = CalibrationModel.fit(prefs, _squared_direction(prefs), restarts=0)
    path = plot_gp_fit(model, ["a", "b"], tmp_path / "gp.png")
    assert path.read_bytes()[:4] == b"\x89PNG"


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    """A tiny trained 3-objective Fruit-Tree run (seconds)."""
    run = tmp_path_factory.mktemp("calibrate") / "run"
    argv = [
        "train",
        "fruit-tree",
        "--run-dir",
        str(run),
        "--reward-dim",
        "3",
        "--num-preference-samples",
        "4",
        "--episodes-per-preference",
        "1",
        "--num-envs",
        "2",
        "--timesteps-per-update",
        "4",
        "--hidden-units",
        "8",
        "--eval-resolution",
        "0.25",
        "--no-progress",
        "--no-plots",
    ]
    assert cli.main(argv) == 0
    return run


def test_a_run_without_calibration_is_a_clear_error(tiny_run, capsys):
    with pytest.raises(FileNotFoundError, match="has no calibration.json .run pcrl calibrate"):
        pcrl.load(tiny_run, calibrated=True)
    assert cli.main(["eval", "--calibrated", str(tiny_run)]) == 2
    assert "has no calibration.json" in capsys.readouterr().err
    assert not list(tiny_run.glob("eval-calibrated*"))


def test_calibrate_and_evaluate_a_run(tiny_run, capsys):
    capsys.readouterr()
    assert cli.main(["calibrate", str(tiny_run), "--samples", "12", "--seed", "3"]) == 0
    out = capsys.readouterr().out
    assert "15 samples (3 corners + 12 uniform" in out and "next: pcrl eval --calibrated" in out
    data = json.loads((tiny_run / "calibration.json").read_text())
    assert data["format"] == "pcrl-calibration" and data["version"] == 2 and len(data["prefs"]) == 15
    # A few discrete outcomes get 4000 m observed candidates on the simplex and its faces; a smooth map none.
    extra = 12000 if data["solver"]["candidates"] == "samples" else 0
    assert data["candidate_samples"] == extra and len(data["observed_prefs"]) == len(data["observed_values"]) == extra
    assert data["calibration_seed"] == 3 and data["model_file"] == "model.pt"
    assert (tiny_run / "figures" / "calibration_gp.png").exists()
    # The loaded agent acts on p'(p), and p' is what the stored model solves.
    agent = pcrl.load(tiny_run, calibrated=True)
    base = pcrl.load(tiny_run)
    envs = agent.config.profile.make_vec(agent.config, 5, 0)
    obs = np.asarray(envs.reset()[0], dtype=np.float64)
    envs.close()
    p = np.array([0.2, 0.3, 0.5])
    p_prime = agent.calibrated_preference(p)
    np.testing.assert_array_equal(p_prime, agent.model.solve(p).inputs[0])
    np.testing.assert_array_equal(agent.act(obs, p), base.act(obs, p_prime))
    # pcrl eval --calibrated writes its own files beside eval.json and compares.
    before = (tiny_run / "eval.json").read_bytes()
    assert cli.main(["eval", "--calibrated", str(tiny_run)]) == 0
    out = capsys.readouterr().out
    assert "calibration: CS" in out and "per test preference" in out
    assert (tiny_run / "eval.json").read_bytes() == before
    payload = json.loads((tiny_run / "eval-calibrated.json").read_text())
    assert payload["eval/calibrated"] is True and len(payload["calibrate/inputs"]) == len(payload["prefs"]) == 15
    assert (tiny_run / "eval-calibrated.csv").exists() and (tiny_run / "figures" / "calibration_front.png").exists()
    # Rerunning calibrate with the same seed writes the same model.
    assert cli.main(["calibrate", str(tiny_run), "--samples", "12", "--seed", "3", "--no-plots"]) == 0
    again = json.loads((tiny_run / "calibration.json").read_text())
    for key in ("prefs", "values", "observed_prefs", "observed_values", "gp", "solver", "check"):
        assert again[key] == data[key], key
    # --candidate-samples sets the observed candidates (samples mode; grid mode has none).
    cmd = ["calibrate", str(tiny_run), "--samples", "12", "--seed", "3", "--no-plots", "--candidate-samples", "7"]
    assert cli.main(cmd) == 0
    fewer = json.loads((tiny_run / "calibration.json").read_text())
    assert fewer["candidate_samples"] == len(fewer["observed_prefs"]) == (7 if extra else 0)
    assert cli.main(cmd[:-1] + ["0"]) == 0
    assert json.loads((tiny_run / "calibration.json").read_text())["observed_prefs"] == []
    # --nondominated is stored with the solver (samples candidates: the option needs observed outcomes).
    assert cli.main(cmd[:-2] + ["--candidates", "samples", "--nondominated"]) == 0
    assert json.loads((tiny_run / "calibration.json").read_text())["solver"]["nondominated"] is True
    assert "inputs of non-dominated values" in capsys.readouterr().out


def test_calibration_of_another_model_or_protocol_is_refused(tiny_run, capsys):
    path = tiny_run / "calibration.json"
    if not path.exists():
        assert cli.main(["calibrate", str(tiny_run), "--samples", "12", "--no-plots"]) == 0
    data = json.loads(path.read_text())
    assert cli.main(["eval", "--calibrated", "--stochastic", str(tiny_run)]) == 2
    assert "the calibration was fitted with the policy's mode" in capsys.readouterr().err
    path.write_text(json.dumps({**data, "model_sha256": "0" * 64}))
    try:
        with pytest.raises(ValueError, match="was fitted for another model.pt"):
            pcrl.load(tiny_run, calibrated=True)
    finally:
        path.write_text(json.dumps(data))
    with pytest.raises(SystemExit):
        cli.main(["calibrate", str(tiny_run), "--samples", "0"])
    assert cli.main(["calibrate", str(tiny_run / "missing")]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_comparison_evaluates_the_uncalibrated_agent_when_its_file_is_missing(tiny_run, tmp_path, capsys):
    import shutil

    if not (tiny_run / "calibration.json").exists():
        assert cli.main(["calibrate", str(tiny_run), "--samples", "12", "--no-plots"]) == 0
    run = tmp_path / "copy"
    shutil.copytree(tiny_run, run)
    (run / "eval.json").unlink()
    capsys.readouterr()
    assert cli.main(["eval", "--calibrated", str(run)]) == 0
    assert "(the evaluation without calibration, for the comparison)" in capsys.readouterr().out
    plain = json.loads((run / "eval.json").read_text())
    assert plain["prefs"] == json.loads((run / "eval-calibrated.json").read_text())["prefs"]
    assert "eval/calibrated" not in plain


def test_face_samples_follow_the_test_grids_zero_patterns():
    from pcrl.preferences import sample_preferences

    prefs = sample_preferences(6, 3000, 4, 0.1, faces=True)
    assert prefs.shape == (3000, 6) and np.all(prefs >= 0) and np.allclose(prefs.sum(axis=1), 1.0)
    grid = np.asarray(pcrl_core.preference_grid(6, 0.1))
    grid = grid[(grid > 0).sum(axis=1) >= 2]
    # The share of samples with k non-zero entries is the grid's (non-corner) share, within sampling error.
    for k in range(2, 7):
        want = np.mean((grid > 0).sum(axis=1) == k)
        assert abs(np.mean((prefs > 0).sum(axis=1) == k) - want) < 0.03, k
    interior = sample_preferences(6, 50, 4, 0.1)
    assert np.all(interior > 0)
    np.testing.assert_array_equal(interior, pcrl_core.sample_preferences(50, 6, 4))
