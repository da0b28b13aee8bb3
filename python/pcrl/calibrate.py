"""Calibration of a trained run (App. H): ``pcrl calibrate RUN`` and ``pcrl eval --calibrated RUN``.

``calibrate_run(run_dir)`` rolls the run's agent out on the simplex corners and ``samples``
preferences drawn uniformly on the simplex (``faces=True``: also on its faces, as often as the test
grid has points there; ``sample_preferences``) (``pcrl.evaluate.rollout_values`` with the run's env
profile and evaluation protocol: the policy's mode or samples, ``episodes`` episodes each, the
evaluation's discount), fits the GP p -> v of ``pcrl.calibration`` to those (p, v(p)) and stores it
beside the model as ``calibration.json`` (``best-calibration.json`` for the best agent). When the
sampled values are a few discrete outcomes (eq. 42 over the observed inputs, "samples" candidates),
it also rolls out ``candidate_samples`` further preferences (default 4000 m) spread over the simplex
and its faces as the test grid's preferences are (``sample_preferences(..., faces=True)``): the
calibrated agent can only be steered to outcomes some observed input shows, and most of the test
grid's outcomes lie on faces. They are candidates only; the GP is fitted to the first samples (an
exact GP's fit is O(N^3)). The rollouts draw their env seeds and preferences from streams of their
own (round key ``CALIBRATE_KEY``), so the calibrated evaluation is measured on other episodes than
the fit saw.

``pcrl.load(run, calibrated=True)`` then gives an agent that acts on eq. 42's p' instead of p, and
``evaluate_calibrated(run_dir)`` scores it on the test grid like ``pcrl eval`` (its files:
``eval-calibrated.json`` / ``.csv`` beside ``eval.json``, with the inputs p' it used).

Figures (``RUN/figures``): ``calibration_gp.png``, the GP fit (Fig. 15: for m = 2 each objective's
value against p_0 along the simplex, the samples as red crosses, the GP mean and its 95 % band; for
m > 2 objective j along the segment from the opposite face's centre to corner j); and
``calibration_front.png``, the reached values before and after calibration with the preference
rays (Fig. 16; m = 2 and 3), and each test preference's cosine before against after.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

import pcrl_core
from pcrl import io as pio
from pcrl.calibration import CalibrationModel, SolverSettings, calibration_file, file_sha256, write_calibration
from pcrl.evaluate import (
    EvalResult,
    compute_metrics,
    eval_stem,
    evaluate_agent,
    evaluate_run,
    rollout_values,
    write_eval,
)
from pcrl.preferences import sample_preferences
from pcrl.seeding import derive_seed

#: The round key of calibration's random streams (4: the sampled preferences, 5: the envs, 6: the
#: candidate preferences, 7: their envs).
CALIBRATE_KEY = 1 << 22

#: Sampled preferences per objective when ``samples`` is not given (plus the m corners).
SAMPLES_PER_OBJECTIVE = 50

#: Observed candidate preferences per objective for an agent with discrete outcomes (``candidate_samples``).
CANDIDATE_SAMPLES_PER_OBJECTIVE = 4000


def default_samples(m: int) -> int:
    """The number of uniformly sampled preferences ``pcrl calibrate`` uses for m objectives: 50 m."""
    return SAMPLES_PER_OBJECTIVE * m


def default_candidate_samples(m: int) -> int:
    """The observed candidates ``pcrl calibrate`` adds for an agent with discrete outcomes: 4000 m."""
    return CANDIDATE_SAMPLES_PER_OBJECTIVE * m


@dataclass
class CalibrateResult:
    """What ``calibrate_run`` did."""

    path: Path
    """The calibration file written."""
    model: CalibrationModel
    """The fitted model."""
    rollout_seconds: float
    """Wall time of the sample rollouts (the GP's samples and the observed candidates)."""
    sample_cs: float
    """Mean cos(p, v(p)) over the sampled preferences (the agent as it is)."""
    figures: list[Path] = field(default_factory=list)
    """Figures drawn."""


def calibrate_run(
    run_dir: str | os.PathLike,
    *,
    samples: int | None = None,
    episodes: int | None = None,
    seed: int | None = None,
    which: str = "final",
    stochastic: bool | None = None,
    faces: bool = False,
    similarity: str = "cosine",
    candidates: str = "auto",
    nondominated: bool = False,
    restarts: int = 3,
    mc_samples: int = 128,
    candidate_samples: int | None = None,
    plots: bool = True,
) -> CalibrateResult:
    """Samples (p, v(p)) from a run's agent, fits the GP and stores it with the run (see the module doc).

    ``samples``: sampled preferences besides the m corners (default 50 m), uniform on the simplex
    (``faces=True``: also on its faces; ``sample_preferences``). ``episodes``: per
    preference (default: the run's evaluation protocol's). ``seed``: of the preferences, the envs,
    the GP's optimizer restarts and eq. 42's Monte Carlo draws (default: the run's seed).
    ``stochastic``: calibrate the sampling policy instead of its mode (default: the run's protocol).
    ``similarity``, ``candidates`` and ``nondominated``: how eq. 42 is solved (``pcrl.calibration.SolverSettings``;
    ``nondominated``: only observed inputs whose value no other observed value dominates are candidates).
    ``candidate_samples``: observed candidates rolled out besides the samples when eq. 42 is
    solved over observed inputs (default 4000 m; 0 for none; ignored for grid candidates).
    """
    from pcrl.loading import load, model_path

    run_dir = Path(run_dir)
    for name, value, low in (
        ("samples", samples, 1),
        ("episodes", episodes, 1),
        ("seed", seed, 0),
        ("restarts", restarts, 0),
        ("mc_samples", mc_samples, 2),
        ("candidate_samples", candidate_samples, 0),
    ):
        if value is not None and (not isinstance(value, (int, np.integer)) or value < low):
            raise ValueError(f"{name}: expected an integer >= {low}, got {value!r}")
    solver = SolverSettings(
        similarity=similarity,
        candidates=candidates,
        mc_samples=mc_samples,
        seed=0 if seed is None else int(seed),
        nondominated=nondominated,
    )
    solver.validate()
    agent = load(run_dir, which=which)
    config = agent.config
    m = config.reward_dim
    seed = config.seed if seed is None else int(seed)
    samples = default_samples(m) if samples is None else int(samples)
    sample = config.eval_stochastic if stochastic is None else bool(stochastic)
    episodes = _episodes(config, sample, episodes)
    # The corners, then the uniform samples, each rolled out under the evaluation's protocol.
    prefs = np.concatenate(
        [
            np.eye(m),
            sample_preferences(m, samples, derive_seed(seed, CALIBRATE_KEY, 4), config.eval_resolution, faces=faces),
        ]
    )
    env_seed = derive_seed(seed, CALIBRATE_KEY, 5)
    profile = config.profile

    def rollouts(points: np.ndarray, envs_seed: int, policy_seed: int) -> np.ndarray:
        """Mean returns at ``points`` under the evaluation's protocol."""
        return rollout_values(
            agent.policy_fn(deterministic=not sample, seed=policy_seed),
            lambda n: profile.make_vec(config, n, envs_seed),
            points,
            episodes,
            config.eval_gamma,
            config.eval_envs,
        )

    start = time.perf_counter()
    values = rollouts(prefs, env_seed, seed)
    rollout_seconds = time.perf_counter() - start
    source = model_path(run_dir, which)
    meta = {
        "which": which,
        "model_file": source.name,
        "model_sha256": file_sha256(source),
        "stochastic": sample,
        "episodes": episodes,
        "samples": samples,
        "faces": faces,
        "corners": m,
        "calibration_seed": seed,
        "env_seed": env_seed,
        "rollout_seconds": rollout_seconds,
        "env": config.env,
        "reward_dim": m,
        "method": config.method,
    }
    model = CalibrationModel.fit(
        prefs, values, restarts=restarts, seed=seed, solver=replace(solver, seed=seed), meta=meta
    )
    # Observed candidates for eq. 42 over observed inputs, spread as the test grid's preferences are.
    extra = 0
    if model.solver.candidates == "samples":
        extra = default_candidate_samples(m) if candidate_samples is None else int(candidate_samples)
    if extra:
        start = time.perf_counter()
        points = sample_preferences(m, extra, derive_seed(seed, CALIBRATE_KEY, 6), config.eval_resolution, faces=True)
        model.add_observed(points, rollouts(points, derive_seed(seed, CALIBRATE_KEY, 7), seed + 1))
        rollout_seconds += time.perf_counter() - start
    model.meta["candidate_samples"] = extra
    model.meta["rollout_seconds"] = rollout_seconds
    path = run_dir / calibration_file(which)
    write_calibration(path, model)
    result = CalibrateResult(
        path=path, model=model, rollout_seconds=rollout_seconds, sample_cs=float(np.mean(_cosines(prefs, values)))
    )
    if plots:
        from pcrl.plots import objective_names

        figure = run_dir / pio.FIGURES_DIR / _figure_name("calibration_gp.png", which)
        result.figures.append(
            plot_gp_fit(
                model,
                objective_names(config.env, m),
                figure,
                title=f"{run_dir.name}: GP fit of the calibration (App. H, Fig. 15)",
            )
        )
    return result


def summary_lines(result: CalibrateResult, config: Any) -> list[str]:
    """What ``pcrl calibrate`` prints: the samples, the fit, how eq. 42 is solved, the model's forecast, the files."""
    model = result.model
    meta = model.meta
    protocol = "sampled actions" if meta["stochastic"] else "the policy's mode"
    episodes = f"{meta['episodes']} episode{'s' if meta['episodes'] != 1 else ''}"
    where = "the simplex and its faces" if meta.get("faces") else "the open simplex"
    extra = int(meta.get("candidate_samples", 0))
    lines = [
        f"calibrated {result.path.parent}: {model.prefs.shape[0]} samples ({meta['corners']} corners + "
        f"{meta['samples']} uniform on {where})"
        + (f" and {extra} observed candidates (on the simplex and its faces)" if extra else "")
        + f", {episodes} each with {protocol}; rollouts {result.rollout_seconds:.1f} s, GP fit "
        f"{model.fit_seconds:.1f} s"
    ]
    fitted = "; ".join(
        f"v{j}: amplitude {o['constant']:.3g}, length scale {o['length_scale']:.3g}, noise {o['noise_level']:.2g}"
        for j, o in enumerate(model.summary()["objectives"])
    )
    lines.append(f"  GP per objective (ConstantKernel * Matern(nu=2.5) + WhiteKernel on normalized values): {fitted}")
    distinct = int(np.unique(np.round(model.values, 6), axis=0).shape[0])
    if model.solver.candidates == "grid":
        how = (
            f"E[{model.solver.similarity}(p, phi(p'))] by Monte Carlo ({model.solver.mc_samples} draws), over "
            f"the grid candidates ({distinct} distinct sampled values)"
        )
    else:
        seen = int(np.unique(np.round(model.candidate_values(), 6), axis=0).shape[0])
        how = (
            f"{model.solver.similarity}(p, v(p')) over the {model.candidates().shape[0]} observed inputs "
            f"({seen} distinct values), against p's own E[{model.solver.similarity}] by Monte Carlo"
        )
        if model.solver.nondominated:
            how += f"; searched: the {model.searched_candidates().shape[0]} inputs of non-dominated values"
    lines.append(f"  eq. 42: {how}")
    forecast = predicted_metrics(model, config)
    lines.append(
        f"  the samples' CS (the agent as it is): {result.sample_cs:.4f}; the model's forecast on the test "
        f"grid: CS {forecast['cs_before']:.4f} -> {forecast['cs_after']:.4f}"
    )
    if model.fit_warnings:
        lines.append(
            f"  scikit-learn said: {model.fit_warnings[0]}"
            + (
                f" (and {len(model.fit_warnings) - 1} more, in {result.path.name})"
                if len(model.fit_warnings) > 1
                else ""
            )
        )
    lines.append(f"wrote {result.path}" + "".join(f", {path}" for path in result.figures))
    agent = " --agent best" if meta["which"] == "best" else ""
    lines.append(f"next: pcrl eval --calibrated{agent} {result.path.parent} (CS and HV before and after)")
    return lines


def _episodes(config: Any, sample: bool, episodes: int | None) -> int:
    """Episodes per preference as ``pcrl.evaluate.evaluate_agent`` chooses them for a protocol."""
    if episodes is not None:
        return int(episodes)
    default = config.profile.stochastic_eval_episodes
    if sample and not config.eval_stochastic and default is not None:
        return int(default)
    return int(config.eval_episodes)


def _figure_name(name: str, which: str) -> str:
    """A figure's file name for the final agent, with ``best-`` for the best one."""
    return name if which == "final" else f"best-{name}"


def calibrated_stem(stem: str) -> str:
    """The file stem of a calibrated evaluation: ``eval`` -> ``eval-calibrated``, ``best-eval-mode-...`` ->
    ``best-eval-calibrated-mode-...``."""
    head, _, tail = stem.partition("eval")
    return f"{head}eval-calibrated{tail}"


def evaluate_calibrated(
    run_dir: str | os.PathLike,
    *,
    episodes: int | None = None,
    stochastic: bool | None = None,
    resolution: float | None = None,
    which: str = "final",
) -> tuple[EvalResult, str]:
    """Evaluates a run's calibrated agent on the test grid; returns the result and its file stem.

    The agent solves eq. 42 for the whole grid in one batch first (its time is
    ``calibrate/solve_seconds``); the inputs p' it used are ``calibrate/inputs``. Raises
    ValueError when the protocol (mode or sampling) differs from the one the calibration was
    fitted under. Nothing is written (``pcrl.evaluate.write_eval(run_dir, result, stem)`` does that).
    """
    from pcrl.loading import load

    agent = load(run_dir, which=which, calibrated=True)
    config = agent.config
    sample = config.eval_stochastic if stochastic is None else bool(stochastic)
    fitted = bool(agent.model.meta.get("stochastic", config.eval_stochastic))
    if sample != fitted:
        words = {True: "sampled actions", False: "the policy's mode"}
        raise ValueError(
            f"stochastic: the calibration was fitted with {words[fitted]}, got an evaluation with "
            f"{words[sample]} (rerun pcrl calibrate{' --stochastic' if sample else ''})"
        )
    grid = np.asarray(pcrl_core.preference_grid(config.reward_dim, resolution or config.eval_resolution))
    start = time.perf_counter()
    agent.prepare(grid)
    solve_seconds = time.perf_counter() - start
    result = evaluate_agent(agent, config, stochastic=stochastic, episodes=episodes, resolution=resolution)
    result.metrics["eval/calibrated"] = True
    result.metrics["calibrate/solve_seconds"] = solve_seconds
    result.metrics["calibrate/samples"] = int(agent.model.prefs.shape[0])
    result.metrics["calibrate/inputs"] = agent.calibrated_preference(result.prefs).tolist()
    stem = eval_stem(
        config, result.metrics["eval/stochastic"], int(result.metrics["eval/episodes_per_preference"]), resolution
    )
    return result, calibrated_stem(("best-" if which == "best" else "") + stem)


def uncalibrated_counterpart(
    run_dir: str | os.PathLike, result: EvalResult, stem: str, *, which: str = "final"
) -> tuple[EvalResult, bool]:
    """The uncalibrated evaluation under the same protocol: read from its file, else run and written (the bool says so).

    Its file is the calibrated stem without ``-calibrated`` (``eval.json`` for the run's own
    protocol), as ``pcrl eval`` would write it; a file for another test grid is not used.
    """
    run_dir = Path(run_dir)
    plain = stem.replace("eval-calibrated", "eval", 1)
    path = run_dir / (pio.EVAL_JSON if plain == "eval" else f"{plain}.json")
    if path.exists():
        payload = pio.read_json(path)
        prefs = np.asarray(payload.get("prefs", []), dtype=np.float64)
        if prefs.shape == result.prefs.shape and np.array_equal(prefs, result.prefs):
            metrics = {k: v for k, v in payload.items() if k not in ("prefs", "values")}
            return EvalResult(
                prefs=prefs, values=np.asarray(payload["values"], dtype=np.float64), metrics=metrics
            ), False
    episodes = int(result.metrics["eval/episodes_per_preference"])
    stochastic = bool(result.metrics["eval/stochastic"])
    resolution = _grid_resolution(result.prefs)
    plain_result, _ = evaluate_run(
        run_dir, episodes=episodes, stochastic=stochastic, resolution=resolution, which=which
    )
    write_eval(run_dir, plain_result, plain)
    return plain_result, True


def _grid_resolution(prefs: np.ndarray) -> float:
    """The step of a preference grid (the smallest positive entry)."""
    positive = prefs[prefs > 0]
    return float(positive.min()) if positive.size else 1.0


def comparison_lines(before: EvalResult, after: EvalResult) -> list[str]:
    """Lines comparing an uncalibrated and a calibrated evaluation: HV, CS, distinct values, per-preference cosines."""
    cos_before = _cosines(before.prefs, before.values)
    cos_after = _cosines(after.prefs, after.values)
    better = int(np.sum(cos_after > cos_before + 1e-12))
    worse = int(np.sum(cos_after < cos_before - 1e-12))
    hv0, hv1 = float(before.metrics["eval/hypervolume"]), float(after.metrics["eval/hypervolume"])
    cs0, cs1 = float(before.metrics["eval/cosine_similarity"]), float(after.metrics["eval/cosine_similarity"])
    d0, d1 = int(before.metrics["eval/distinct_values"]), int(after.metrics["eval/distinct_values"])
    change = f"{100 * (hv1 - hv0) / abs(hv0):+.1f} %" if hv0 else "n/a"
    return [
        f"  calibration: CS {cs0:.4f} -> {cs1:.4f} ({cs1 - cs0:+.4f}), HV {hv0:.6g} -> {hv1:.6g} ({change}), "
        f"distinct values {d0} -> {d1}",
        f"  per test preference: cosine higher for {better}, lower for {worse}, equal for "
        f"{len(cos_after) - better - worse} of {len(cos_after)}",
    ]


def _cosines(prefs: np.ndarray, values: np.ndarray) -> np.ndarray:
    """cos(p, v(p)) per row."""
    return np.array([pcrl_core.cosine_similarity(p, v) for p, v in zip(prefs, values)])


def _pyplot() -> Any:
    """matplotlib.pyplot on the Agg backend."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig: Any, path: Path) -> Path:
    """Saves a figure atomically as PNG (via pcrl.plots.figure_bytes, which closes it)."""
    from pcrl.plots import figure_bytes

    fig.tight_layout()
    pio.atomic_write_bytes(path, figure_bytes(fig))
    return path


def gp_slice(model: CalibrationModel, j: int, points: int = 201) -> tuple[np.ndarray, np.ndarray]:
    """The preferences along objective j's slice of the simplex (points, m) and their p_j (points,).

    m = 2: p = (p_0, 1 - p_0) (objective 1 is also drawn against p_0, as in Fig. 15). m > 2: from
    the centre of the face opposite corner j (p_j = 0) to corner j (p_j = 1).
    """
    m = model.m
    t = np.linspace(0.0, 1.0, points)
    if m == 2:
        return np.stack([t, 1.0 - t], axis=1), t
    prefs = np.repeat(((1.0 - t) / (m - 1))[:, None], m, axis=1)
    prefs[:, j] = t
    return prefs, t


def plot_gp_fit(model: CalibrationModel, names: list[str], path: str | os.PathLike, *, title: str = "") -> Path:
    """Fig. 15: each objective's GP mean and 95 % band along a slice of the simplex, with the samples."""
    plt = _pyplot()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    m = model.m
    cols = min(m, 3)
    rows = (m + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(4.4 * cols, 3.4 * rows), squeeze=False)
    for j in range(m):
        ax = axes[j // cols][j % cols]
        prefs, t = gp_slice(model, j)
        mean, std = model.predict(prefs)
        axis = 0 if m == 2 else j
        ax.fill_between(
            t,
            mean[:, j] - 1.96 * std[:, j],
            mean[:, j] + 1.96 * std[:, j],
            color="tab:blue",
            alpha=0.2,
            label="95 % band of phi",
        )
        ax.plot(t, mean[:, j], color="tab:blue", lw=1.5, label="GP mean")
        ax.scatter(
            model.prefs[:, axis],
            model.values[:, j],
            marker="x",
            color="red",
            s=18,
            lw=0.9,
            label="samples (p, v(p))" if m == 2 else "all samples, against their p_j",
        )
        ax.set_xlabel(f"p_{axis} ({names[axis]})")
        ax.set_ylabel(f"v_{j} ({names[j]})")
        if m > 2:
            ax.set_title(f"objective {j}: from the opposite face's centre to corner {j}", fontsize=8)
        if j == 0:
            ax.legend(fontsize=7)
    for k in range(m, rows * cols):
        axes[k // cols][k % cols].axis("off")
    fig.suptitle(title or "GP fit of the calibration", fontsize=10)
    return _save(fig, path)


def _pref_colours(prefs: np.ndarray) -> np.ndarray:
    """A colour per preference: RGB = p for 3 objectives, viridis of p_0 for 2."""
    if prefs.shape[1] == 3:
        return np.clip(prefs, 0.0, 1.0)
    return _pyplot().get_cmap("viridis")(prefs[:, 0])[:, :3]


def _ray_subset(prefs: np.ndarray, limit: int = 12) -> np.ndarray:
    """Indices of up to ``limit`` test preferences spread over the grid (every k-th)."""
    step = max(1, int(np.ceil(len(prefs) / limit)))
    return np.arange(0, len(prefs), step)


def plot_calibration_front(
    before: EvalResult, after: EvalResult, names: list[str], path: str | os.PathLike, *, title: str = ""
) -> Path:
    """Fig. 16: reached values before and after calibration with the preference rays; and cosines after vs before.

    m = 2 and 3 get the two value panels (a ray and its value in one colour, for a spread of the
    test preferences); every m gets the per-preference cosine panel.
    """
    plt = _pyplot()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    m = before.prefs.shape[1]
    panels = 3 if m in (2, 3) else 1
    fig = plt.figure(figsize=(5.0 * panels, 4.6))
    cos_before = _cosines(before.prefs, before.values)
    cos_after = _cosines(after.prefs, after.values)
    if m in (2, 3):
        reach = float(np.max(np.linalg.norm(np.concatenate([before.values, after.values]), axis=1))) or 1.0
        colours = _pref_colours(before.prefs)
        rays = _ray_subset(before.prefs, 12 if m == 3 else 11)
        for k, (label, res, cs) in enumerate((("before", before, cos_before), ("after", after, cos_after))):
            projection = "3d" if m == 3 else None
            ax = fig.add_subplot(1, panels, k + 1, projection=projection)
            hv = float(res.metrics["eval/hypervolume"])
            for i in rays:
                end = before.prefs[i] / np.linalg.norm(before.prefs[i]) * reach
                v = res.values[i]
                if m == 3:
                    ax.plot([0, end[0]], [0, end[1]], [0, end[2]], color=colours[i], lw=1.0, ls="--")
                    ax.scatter([v[0]], [v[1]], [v[2]], color=colours[i], s=40, edgecolors="black", linewidths=0.4)
                else:
                    ax.plot([0, end[0]], [0, end[1]], color=colours[i], lw=1.0, ls="--")
                    ax.scatter([v[0]], [v[1]], color=colours[i], s=40, edgecolors="black", linewidths=0.4, zorder=3)
            others = np.setdiff1d(np.arange(len(res.values)), rays)
            if m == 3:
                ax.scatter(res.values[others, 0], res.values[others, 1], res.values[others, 2], color="0.6", s=8)
                ax.set_zlabel(names[2], fontsize=8)
            else:
                ax.scatter(res.values[others, 0], res.values[others, 1], color="0.6", s=8, zorder=2)
            ax.set_xlabel(names[0], fontsize=8)
            ax.set_ylabel(names[1], fontsize=8)
            ax.set_title(f"{label} calibration: CS {np.mean(cs):.4f}, HV {hv:.4g}", fontsize=9)
    ax = fig.add_subplot(1, panels, panels)
    low = float(min(cos_before.min(), cos_after.min()))
    ax.plot([low, 1.0], [low, 1.0], color="0.5", lw=0.8, ls=":")
    ax.scatter(cos_before, cos_after, s=12, color="tab:blue", alpha=0.7)
    ax.set_xlabel("cos(p, v(p)) before calibration", fontsize=8)
    ax.set_ylabel("cos(p, v(p'(p))) after calibration", fontsize=8)
    ax.set_title(f"each of the {len(cos_before)} test preferences", fontsize=9)
    fig.suptitle(title or "reached values before and after calibration (App. H, Fig. 16)", fontsize=10)
    return _save(fig, path)


def plot_comparison(run_dir: str | os.PathLike, before: EvalResult, after: EvalResult, stem: str, config: Any) -> Path:
    """Draws ``plot_calibration_front`` into RUN/figures: calibration_front.png, best-calibration_front.png for the
    best agent, calibration_front-<protocol>.png for another protocol (after the stem)."""
    from pcrl.plots import objective_names

    run_dir = Path(run_dir)
    name = stem.replace("eval-calibrated", "calibration_front", 1) + ".png"
    return plot_calibration_front(
        before,
        after,
        objective_names(config.env, config.reward_dim),
        run_dir / pio.FIGURES_DIR / name,
        title=f"{run_dir.name}: "
        + (
            "reached values before and after calibration (Fig. 16)"
            if config.reward_dim in (2, 3)
            else "each test preference's cosine before and after calibration (App. H)"
        ),
    )


def predicted_metrics(model: CalibrationModel, config: Any, resolution: float | None = None) -> dict[str, float]:
    """The model's own forecast on the test grid: CS and HV of the GP means at p and at p'(p)."""
    grid = np.asarray(pcrl_core.preference_grid(model.m, resolution or config.eval_resolution))
    solution = model.solve(grid)
    ref = config.profile.reference_point(config)
    before = compute_metrics(grid, model.predict_mean(grid), ref)
    after = compute_metrics(grid, model.forecast(solution.inputs), ref)
    return {
        "cs_before": before["eval/cosine_similarity"],
        "cs_after": after["eval/cosine_similarity"],
        "hv_before": before["eval/hypervolume"],
        "hv_after": after["eval/hypervolume"],
    }


__all__ = [
    "CALIBRATE_KEY",
    "CalibrateResult",
    "calibrate_run",
    "calibrated_stem",
    "summary_lines",
    "comparison_lines",
    "default_candidate_samples",
    "default_samples",
    "evaluate_calibrated",
    "gp_slice",
    "plot_calibration_front",
    "plot_comparison",
    "plot_gp_fit",
    "predicted_metrics",
    "sample_preferences",
    "uncalibrated_counterpart",
]
