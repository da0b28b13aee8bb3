"""The calibration model of App. H: a Gaussian process p -> v, eq. 42's solver and the calibrated agent.

After training, the value v(p) an agent reaches for a preference p may be further from the ray along
p than the value it reaches for some other input p'. App. H fits a Gaussian process (GP) phi to
samples (p, v(p)) and, for a desired p, gives the agent the p' that maximizes E[Psi(p, phi(p'))]
(eq. 42). This module holds that model; ``pcrl.calibrate`` collects the samples from a run, stores
the model with the run and evaluates the calibrated agent.

The GP (scikit-learn's ``GaussianProcessRegressor``, one per objective so that each objective gets
its own length scale and noise level):

- inputs: the m entries of p (the simplex lies in a hyperplane; an isotropic kernel on all m
  entries treats the objectives alike);
- kernel: ``ConstantKernel * Matern(nu=2.5) + WhiteKernel``: a twice-differentiable map with a
  learned amplitude, length scale and observation noise (episode noise, and the jumps of a
  deterministic agent between discrete outcomes, which a smooth GP sees partly as noise);
- outputs normalized (``normalize_y=True``: each objective's samples to zero mean, unit variance);
- hyper-parameters by maximum marginal likelihood (L-BFGS-B from the prior values, then
  ``restarts`` log-uniform starts drawn from the calibration seed); BLAS on one thread.

The similarity. eq. 42 is written with Psi, which the paper's Sec. 2 leaves open ("cosine
similarity or" Definition 4.1). ``similarity="cosine"`` (the default) maximizes the expected
cos(p, v), the CS metric itself; ``"psi"`` the expected Psi of eq. 8 (``pcrl_core.psi``). Psi is a
training signal: it is scale dependent and punishes overshooting an objective with a small weight
hard (for p = (0, 0.9, 0.1) it prefers v = (9.6, 1.5, 0.7), cos 0.16, to v = (3.7, 7.6, 3.7), cos
0.86), so as a selection criterion it lowered the CS of the Fruit-Tree agents measured in
bench/RESULTS.md, where the cosine raised it.

The expectation is over the GP's posterior of the latent map phi (the value an input reaches,
without the observation noise): per objective N(mu_j(p'), s_j(p')^2), independent across objectives.
Neither similarity has a closed-form Gaussian expectation (Psi's max over ratios, the cosine's
normalization), so it is a Monte Carlo mean over ``mc_samples`` fixed standard-normal draws z
(antithetic pairs, drawn once from the seed): E ~ mean_s sim(p, mu(p') + s(p') * z_s). The same
draws serve every p and p' (common random numbers): the objective is a smooth, deterministic
function of p'.

The maximization respects the simplex. Candidates (``candidates``): "grid" is the finest
``pcrl_core.preference_grid`` of at most ``max_candidates`` points plus the sampled preferences;
"samples" the observed inputs only (the GP's samples and any further observed rollouts,
``add_observed``); "auto" picks "samples" when the sampled values are a few discrete outcomes (a
greedy Fruit-Tree agent's leaves: the GP's smooth mean between two leaves is a blend no input
reaches) and "grid" otherwise.

On the grid, every candidate is screened by the similarity at the GP mean, the best one is refined
by a pattern search whose moves p' + delta (e_i - e_j) stay on the simplex (delta halved when no
move improves), then p itself, the ``top_k`` screened candidates and the refined point are rescored
by Monte Carlo and the best is p'.

Over the observed inputs ("samples"), the value each candidate reaches is known: it is the rolled
out value itself, not the GP mean there (for a piecewise-constant map the mean at a sample near a
boundary between outcomes is pulled towards its neighbours' outcomes, and eq. 42 then chose inputs
whose real outcome differed from the forecast). The only unknown outcome is p's own. So p' is the
observed input with the highest similarity, and p keeps itself unless that similarity beats
E[sim(p, v(p))] under the GP's predictive distribution of the outcome at p (latent variance plus
the fitted WhiteKernel noise, which is how the GP represents the jumps between outcomes). The
observed inputs must then show the outcomes that p itself reaches: an outcome the agent reaches on
a face of the simplex but that no observed input shows is lost when p moves (bench/RESULTS.md: for
6-objective Fruit-Tree, 96 % of the test grid lies on faces; with 306 interior samples the
calibrated agent lost 8 of 35 outcomes and 7.8 % HV). ``pcrl.calibrate`` therefore adds 4000 m
rollouts spread over the faces as the test grid's preferences are; then the calibrated agent
reached as many or more outcomes and no less HV on every Fruit-Tree run measured.

With ``nondominated`` the "samples" search keeps only the observed inputs whose observed value no
other observed value dominates: eq. 42's cosine can prefer a dominated outcome that lies closer to
the ray of p than every Pareto outcome the agent showed, and the option trades that alignment for
Pareto-optimal outcomes. Then p is not among the options (its own outcome may be dominated): every p
moves to the best non-dominated observed input.

Otherwise p is among the options in both modes, so p' never scores below p under the model. Everything is
vectorized over a batch of desired preferences and deterministic for a seed.

Storage: ``calibration.json`` beside the run's model, written atomically; it holds the samples, the
further observed inputs and their values, the fitted hyper-parameters (as the kernel's log-space
``theta``, exactly) and the solver's settings, no pickle. Loading refits each GP with the optimizer
off, which reproduces the fitted GP's predictions bit for bit, and checks them against predictions
stored at fit time.
"""

from __future__ import annotations

import hashlib
import math
import os
import time
import warnings
from collections import OrderedDict
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

import pcrl_core
from pcrl import io as pio
from pcrl.agent import check_preferences

#: The ``format`` field of a calibration file, and the version this code writes.
CALIBRATION_FORMAT = "pcrl-calibration"
CALIBRATION_VERSION = 2

#: The versions this code reads: version 1 files (before observed candidates) load with none.
CALIBRATION_READABLE = (1, 2)

#: Matern smoothness of the GP kernel (twice differentiable sample paths).
MATERN_NU = 2.5

#: How far a reloaded GP's predictions may stray from those stored at fit time (relative).
RELOAD_TOLERANCE = 1e-9


def calibration_file(which: str = "final") -> str:
    """The calibration file's name for the run's final agent (calibration.json) or its best (best-calibration.json)."""
    if which not in ("final", "best"):
        raise ValueError(f"which: expected 'final' or 'best', got {which!r}")
    return "calibration.json" if which == "final" else "best-calibration.json"


def file_sha256(path: str | os.PathLike) -> str:
    """The SHA-256 of a file's bytes (hex): ties a calibration to the model file it was fitted for."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _sklearn() -> Any:
    """scikit-learn's GP module, or an ImportError that says how to install it."""
    try:
        import sklearn.gaussian_process as gp
    except ImportError:
        raise ImportError(
            "calibration needs scikit-learn: pip install 'pcrl[calibrate]' (or pip install 'scikit-learn>=1.3')"
        ) from None
    return gp


def _one_blas_thread() -> Any:
    """A context in which BLAS/LAPACK use one thread (threadpoolctl, a scikit-learn dependency).

    The GP's matrices are small (N of a few hundred): a threaded BLAS gains little on them, loses
    badly on a busy machine (a 150-sample fit took 50x longer with two cores oversubscribed), and
    one thread makes the arithmetic order, hence every result, the same on every machine.
    """
    from threadpoolctl import threadpool_limits

    return threadpool_limits(limits=1, user_api="blas")


def _prior_kernel() -> Any:
    """The kernel before fitting: ConstantKernel * Matern(nu=2.5) + WhiteKernel, with its bounds."""
    gp = _sklearn()
    kernels = gp.kernels
    return kernels.ConstantKernel(1.0, (1e-2, 1e2)) * kernels.Matern(
        length_scale=0.3, length_scale_bounds=(1e-2, 1e1), nu=MATERN_NU
    ) + kernels.WhiteKernel(noise_level=1e-2, noise_level_bounds=(1e-8, 1.0))


def _output_scale(y: np.ndarray) -> float:
    """The standard deviation normalize_y divides by: np.std, or 1 below 10 eps (scikit-learn's rule)."""
    std = float(np.std(y))
    return std if std >= 10.0 * np.finfo(np.float64).eps else 1.0


def psi_batch(p: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Psi(p, v) (eq. 8) over broadcast batches of p (..., m) and v (..., m); ``pcrl_core.psi`` row by row.

    The core's Psi takes one pair; eq. 42 needs it for every (desired p, candidate, draw), so this is
    the same formula in numpy (the max over ratios v_i / p_i runs over p_i > 0, the first index wins
    ties, the argmax term of the residual is exactly 0). The tests check it against ``pcrl_core.psi``.
    """
    p, v = np.broadcast_arrays(np.asarray(p, dtype=np.float64), np.asarray(v, dtype=np.float64))
    support = p > 0.0
    ratio = np.where(support, v / np.where(support, p, 1.0), -np.inf)
    k = np.argmax(ratio, axis=-1)[..., None]
    d = np.take_along_axis(ratio, k, axis=-1)
    residual = d * p - v
    np.put_along_axis(residual, k, 0.0, axis=-1)
    return -0.5 * np.sum(residual * residual, axis=-1)


def cosine_batch(p: np.ndarray, v: np.ndarray) -> np.ndarray:
    """cos(p, v) over broadcast batches (..., m), 0 where v = 0, clipped to [-1, 1]: ``pcrl_core.cosine_similarity``."""
    p, v = np.broadcast_arrays(np.asarray(p, dtype=np.float64), np.asarray(v, dtype=np.float64))
    norm = np.linalg.norm(p, axis=-1) * np.linalg.norm(v, axis=-1)
    dot = np.sum(p * v, axis=-1)
    cos = np.divide(dot, norm, out=np.zeros_like(dot), where=norm > 0.0)
    return np.clip(cos, -1.0, 1.0)


#: The similarity functions eq. 42 can maximize, by name.
SIMILARITIES = {"cosine": cosine_batch, "psi": psi_batch}

#: The candidate sets eq. 42 can be maximized over, by name.
CANDIDATE_SETS = ("auto", "grid", "samples")


def resolve_candidates(solver: SolverSettings, values: np.ndarray) -> SolverSettings:
    """``solver`` with "auto" candidates resolved: "samples" when at most half the sampled values are distinct.

    An agent whose reachable set is a few discrete outcomes (a greedy Fruit-Tree agent's leaves)
    has a piecewise-constant p -> v; the GP's smooth mean between two samples of different
    outcomes is a blend that no input reaches, so eq. 42 is then maximized over the sampled inputs
    only, where the outcome was seen. A continuous map (stochastic or continuous envs) gets the grid.
    """
    if solver.candidates != "auto":
        return solver
    distinct = np.unique(np.round(values, 6), axis=0).shape[0]
    return replace(solver, candidates="samples" if 2 * distinct <= values.shape[0] else "grid")


def grid_steps(m: int, max_candidates: int) -> int:
    """The largest k <= 200 whose grid of step 1/k, C(k + m - 1, m - 1) points, has at most ``max_candidates``."""
    k = 1
    while k < 200 and math.comb(k + m, m - 1) <= max_candidates:
        k += 1
    return k


def candidate_grid(m: int, max_candidates: int) -> np.ndarray:
    """The finest ``pcrl_core.preference_grid(m, 1/k)`` with at most ``max_candidates`` points (see grid_steps)."""
    return np.asarray(pcrl_core.preference_grid(m, 1.0 / grid_steps(m, max_candidates)))


@dataclass(frozen=True)
class SolverSettings:
    """How eq. 42 is maximized (stored with the calibration so that every use solves it alike)."""

    similarity: str = "cosine"
    """The similarity whose expectation eq. 42 maximizes: "cosine" (the CS metric's) or "psi" (eq. 8)."""
    candidates: str = "auto"
    """"grid": a fine grid, the sampled preferences and p, refined by pattern search; "samples": only the
    observed inputs (with their observed values) and p, no refinement; "auto": "samples" when the
    sampled values are few discrete outcomes (at most half of them distinct), else "grid"."""
    mc_samples: int = 128
    """Monte Carlo draws of the GP posterior per (p, p') pair (antithetic pairs; even)."""
    seed: int = 0
    """Seed of the Monte Carlo draws."""
    max_candidates: int = 2000
    """Size cap of the candidate grid screened by the similarity at the GP mean."""
    top_k: int = 8
    """Screened candidates per desired p rescored by Monte Carlo (besides p itself and the refined point)."""
    refine_iterations: int = 40
    """Pattern-search iterations at most (each tries every move p' + delta (e_i - e_j), i != j)."""
    refine_halvings: int = 5
    """How often the pattern-search step (first the candidate grid's spacing) is halved before it stops."""
    nondominated: bool = False
    """"samples" only: p' is searched among the observed inputs whose observed value no other observed value
    dominates (``pcrl_core.non_dominated``), so a calibrated agent is never steered to a dominated outcome
    that happens to align better with p than every Pareto outcome it showed; p itself is not kept (its own
    outcome is unknown and may be dominated), so every p moves to the best such input."""

    def validate(self) -> None:
        """Raises ValueError naming the first bad setting."""
        if self.similarity not in SIMILARITIES:
            raise ValueError(f"similarity: expected one of {', '.join(SIMILARITIES)}, got {self.similarity!r}")
        if self.candidates not in CANDIDATE_SETS:
            raise ValueError(f"candidates: expected one of {', '.join(CANDIDATE_SETS)}, got {self.candidates!r}")
        checks = [
            ("mc_samples", self.mc_samples >= 2 and self.mc_samples % 2 == 0, "an even number >= 2"),
            ("max_candidates", self.max_candidates >= 1, ">= 1"),
            ("top_k", self.top_k >= 1, ">= 1"),
            ("refine_iterations", self.refine_iterations >= 0, ">= 0"),
            ("refine_halvings", self.refine_halvings >= 0, ">= 0"),
            ("seed", self.seed >= 0, ">= 0"),
        ]
        for name, ok, expected in checks:
            if not ok:
                raise ValueError(f"{name}: expected {expected}, got {getattr(self, name)!r}")
        if not isinstance(self.nondominated, bool):
            raise ValueError(f"nondominated: expected a bool, got {self.nondominated!r}")
        if self.nondominated and self.candidates == "grid":
            raise ValueError(
                "nondominated: expected candidates 'samples' or 'auto' (the grid's values are GP means, not observed "
                "outcomes), got candidates 'grid'"
            )


@dataclass
class Solution:
    """eq. 42 solved for a batch of desired preferences."""

    desired: np.ndarray
    """(B, m) the desired preferences p."""
    inputs: np.ndarray
    """(B, m) the calibrated inputs p' on the simplex."""
    expected_similarity: np.ndarray
    """(B,) the model's expected similarity E[sim(p, phi(p'))]."""
    identity_similarity: np.ndarray
    """(B,) the model's E[sim(p, phi(p))]: what p itself was expected to reach."""
    moved: np.ndarray
    """(B,) whether p' differs from p (the model expected another input to do better)."""


class CalibrationModel:
    """One fitted GP per objective (p -> v_j) and eq. 42's solver on top of it.

    Build one with ``CalibrationModel.fit(prefs, values)`` or ``CalibrationModel.from_dict(data)``
    (a stored calibration; refits with the stored hyper-parameters, optimizer off).
    """

    def __init__(
        self,
        prefs: np.ndarray,
        values: np.ndarray,
        gps: list[Any],
        *,
        restarts: int,
        seed: int,
        solver: SolverSettings,
        fit_seconds: float = 0.0,
        fit_warnings: list[str] | None = None,
        meta: dict[str, Any] | None = None,
    ):
        self.prefs = prefs
        self.values = values
        self.observed_prefs = np.zeros((0, prefs.shape[1]))
        self.observed_values = np.zeros((0, prefs.shape[1]))
        self.gps = gps
        self.restarts = restarts
        self.seed = seed
        self.solver = resolve_candidates(solver, values)
        if self.solver.nondominated and self.solver.candidates == "grid":
            raise ValueError(
                "nondominated: expected an agent with discrete outcomes (candidates resolved to 'samples'), got "
                "continuous sampled values (candidates resolved to 'grid'); drop the option for this agent"
            )
        self.fit_seconds = fit_seconds
        self.fit_warnings = list(fit_warnings or [])
        self.meta = dict(meta or {})
        self.m = prefs.shape[1]
        self._scales = np.array([_output_scale(values[:, j]) for j in range(self.m)])
        self._noise = np.array([gp.kernel_.k2.noise_level for gp in gps])
        self._candidates: np.ndarray | None = None
        self._kept: np.ndarray | None = None
        self._cand_posterior: tuple[np.ndarray, np.ndarray] | None = None
        self._draws: np.ndarray | None = None
        self._similarity = SIMILARITIES[self.solver.similarity]

    # --- fitting and storage ------------------------------------------------------------------

    def add_observed(self, prefs: Any, values: Any) -> None:
        """Adds rolled-out inputs and their values to the "samples" candidates (the GP is not refitted).

        An exact GP costs O(N^3) to fit; observed candidates cost one similarity each. So an agent
        whose rollouts are cheap can be steered over many more observed inputs than the GP was
        fitted to. ValueError for prefs off the simplex or values of another shape.
        """
        prefs_arr, values_arr = self.check_samples(prefs, values, minimum=0)
        if prefs_arr.shape[1] != self.m:
            raise ValueError(f"prefs: expected {self.m} entries per preference, got {prefs_arr.shape[1]}")
        self.observed_prefs = np.concatenate([self.observed_prefs, prefs_arr])
        self.observed_values = np.concatenate([self.observed_values, values_arr])
        self._candidates = None
        self._kept = None
        self._cand_posterior = None

    @staticmethod
    def check_samples(prefs: Any, values: Any, minimum: int = 2) -> tuple[np.ndarray, np.ndarray]:
        """prefs (N, m) on the simplex and finite values (N, m) as float64, N >= ``minimum``; ValueError otherwise."""
        prefs_arr = np.asarray(prefs, dtype=np.float64)
        values_arr = np.asarray(values, dtype=np.float64)
        if prefs_arr.ndim != 2 or prefs_arr.shape[1] < 2:
            raise ValueError(f"prefs: expected an (N, m) array with m >= 2, got shape {prefs_arr.shape}")
        m = prefs_arr.shape[1]
        if prefs_arr.shape[0]:
            check_preferences(prefs_arr, m)
        if values_arr.shape != prefs_arr.shape:
            raise ValueError(
                f"values: expected shape {prefs_arr.shape} (one value vector per preference), got {values_arr.shape}"
            )
        if not np.all(np.isfinite(values_arr)):
            raise ValueError("values: expected finite entries, got NaN or infinity")
        if prefs_arr.shape[0] < minimum:
            raise ValueError(f"prefs: expected at least {minimum} samples, got {prefs_arr.shape[0]}")
        return np.ascontiguousarray(prefs_arr), np.ascontiguousarray(values_arr)

    @classmethod
    def fit(
        cls,
        prefs: Any,
        values: Any,
        *,
        restarts: int = 3,
        seed: int = 0,
        solver: SolverSettings | None = None,
        meta: dict[str, Any] | None = None,
    ) -> CalibrationModel:
        """Fits one GP per objective to the samples (p, v(p)) by maximum marginal likelihood.

        ``restarts`` extra optimizer starts per objective are drawn from ``seed`` (objective j uses
        seed + j). scikit-learn's warnings (a hyper-parameter at its bound, a line search that did
        not converge) are kept in ``fit_warnings`` instead of being raised.
        """
        gp_module = _sklearn()
        prefs_arr, values_arr = cls.check_samples(prefs, values)
        if restarts < 0:
            raise ValueError(f"restarts: expected >= 0, got {restarts}")
        solver = solver or SolverSettings(seed=seed)
        solver.validate()
        start = time.perf_counter()
        gps = []
        messages: list[str] = []
        # One GP per objective, each with its own hyper-parameters.
        with _one_blas_thread():
            for j in range(prefs_arr.shape[1]):
                gp = gp_module.GaussianProcessRegressor(
                    kernel=_prior_kernel(), normalize_y=True, n_restarts_optimizer=restarts, random_state=seed + j
                )
                with warnings.catch_warnings(record=True) as caught:
                    warnings.simplefilter("always")
                    gp.fit(prefs_arr, values_arr[:, j])
                messages.extend(f"objective {j}: {w.message}" for w in caught)
                gps.append(gp)
            elapsed = time.perf_counter() - start
            return cls(
                prefs_arr,
                values_arr,
                gps,
                restarts=restarts,
                seed=seed,
                solver=solver,
                fit_seconds=elapsed,
                fit_warnings=sorted(set(messages)),
                meta=meta,
            )

    def to_dict(self) -> dict[str, Any]:
        """The calibration as plain JSON data: samples, exact hyper-parameters, solver, a prediction check."""
        import sklearn

        objectives = []
        for gp in self.gps:
            kernel = gp.kernel_
            objectives.append(
                {
                    "theta": [float(x) for x in kernel.theta],
                    "constant": float(kernel.k1.k1.constant_value),
                    "length_scale": float(kernel.k1.k2.length_scale),
                    "noise_level": float(kernel.k2.noise_level),
                    "log_marginal_likelihood": float(gp.log_marginal_likelihood_value_),
                }
            )
        check_rows = self.prefs[: min(8, self.prefs.shape[0])]
        mean, std = self.predict(check_rows)
        return {
            "format": CALIBRATION_FORMAT,
            "version": CALIBRATION_VERSION,
            "gp": {
                "library": "scikit-learn",
                "library_version": sklearn.__version__,
                "kernel": f"ConstantKernel * Matern(nu={MATERN_NU}) + WhiteKernel",
                "normalize_y": True,
                "alpha": 1e-10,
                "restarts": self.restarts,
                "seed": self.seed,
                "objectives": objectives,
            },
            "solver": {name: getattr(self.solver, name) for name in SolverSettings.__dataclass_fields__},
            "prefs": self.prefs.tolist(),
            "values": self.values.tolist(),
            "observed_prefs": self.observed_prefs.tolist(),
            "observed_values": self.observed_values.tolist(),
            "fit_seconds": self.fit_seconds,
            "fit_warnings": self.fit_warnings,
            "check": {"prefs": check_rows.tolist(), "mean": mean.tolist(), "std": std.tolist()},
            **self.meta,
        }

    @classmethod
    def from_dict(cls, data: Any, source: str = "calibration") -> CalibrationModel:
        """Rebuilds a stored calibration: each GP refit on the stored samples with its stored theta, optimizer off.

        Raises ValueError (naming ``source``) for another format or version, a malformed field, or
        a refit whose predictions differ from the ones stored at fit time.
        """
        gp_module = _sklearn()
        if not isinstance(data, dict) or data.get("format") != CALIBRATION_FORMAT:
            got = data.get("format") if isinstance(data, dict) else type(data).__name__
            raise ValueError(f"{source}: expected a {CALIBRATION_FORMAT!r} file, got format {got!r}")
        if data.get("version") not in CALIBRATION_READABLE:
            raise ValueError(
                f"{source}: expected calibration version {' or '.join(map(str, CALIBRATION_READABLE))}, got "
                f"{data.get('version')!r} (rerun pcrl calibrate)"
            )
        try:
            prefs, values = cls.check_samples(data["prefs"], data["values"])
            # Version 1 stored no observed candidates.
            if data["version"] == 1:
                data = {**data, "observed_prefs": [], "observed_values": []}
            observed = cls.check_samples(
                np.reshape(data["observed_prefs"], (-1, prefs.shape[1])),
                np.reshape(data["observed_values"], (-1, prefs.shape[1])),
                minimum=0,
            )
            gp_info = data["gp"]
            objectives = gp_info["objectives"]
            solver = SolverSettings(**data["solver"])
            restarts, seed = int(gp_info["restarts"]), int(gp_info["seed"])
        except (KeyError, TypeError, ValueError) as error:
            raise ValueError(f"{source}: a malformed calibration ({type(error).__name__}: {error})") from None
        solver.validate()
        if len(objectives) != prefs.shape[1]:
            raise ValueError(
                f"{source}: expected {prefs.shape[1]} fitted GPs (one per objective), got {len(objectives)}"
            )
        gps = []
        # Each GP with its fitted theta and no optimizer: the same K, Cholesky factor and weights.
        with _one_blas_thread():
            for j, info in enumerate(objectives):
                prior = _prior_kernel()
                theta = np.asarray(info["theta"], dtype=np.float64)
                if theta.shape != prior.theta.shape or not np.all(np.isfinite(theta)):
                    raise ValueError(
                        f"{source}: objective {j}: expected {prior.theta.size} finite kernel "
                        f"parameters, got {info['theta']!r}"
                    )
                gp = gp_module.GaussianProcessRegressor(
                    kernel=prior.clone_with_theta(theta),
                    normalize_y=True,
                    optimizer=None,
                    alpha=float(gp_info.get("alpha", 1e-10)),
                )
                gp.fit(prefs, values[:, j])
                gps.append(gp)
        meta = {k: v for k, v in data.items() if k not in _MODEL_KEYS}
        model = cls(
            prefs,
            values,
            gps,
            restarts=restarts,
            seed=seed,
            solver=solver,
            fit_seconds=float(data.get("fit_seconds", 0.0)),
            fit_warnings=data.get("fit_warnings"),
            meta=meta,
        )
        model.add_observed(*observed)
        model._check_reload(data.get("check"), source)
        return model

    def _check_reload(self, check: Any, source: str) -> None:
        """Compares the refit GPs' predictions with the ones stored at fit time."""
        if not check:
            raise ValueError(f"{source}: expected the stored prediction check, got none")
        mean, std = self.predict(np.asarray(check["prefs"], dtype=np.float64))
        for name, got, want in (("mean", mean, check["mean"]), ("std", std, check["std"])):
            want = np.asarray(want, dtype=np.float64)
            scale = np.maximum(np.abs(want), 1.0)
            if got.shape != want.shape or np.any(np.abs(got - want) > RELOAD_TOLERANCE * scale):
                raise ValueError(
                    f"{source}: the refit GP does not reproduce the stored predictions ({name}); "
                    f"was it written by another scikit-learn version? Rerun pcrl calibrate"
                )

    # --- prediction ---------------------------------------------------------------------------

    def predict(self, prefs: Any) -> tuple[np.ndarray, np.ndarray]:
        """The posterior mean (n, m) and standard deviation (n, m) of the latent map phi at ``prefs``.

        The standard deviation leaves out the fitted observation noise (WhiteKernel): eq. 42 asks
        about the value an input reaches, not about one noisy measurement of it.
        """
        with _one_blas_thread():
            return self._predict(prefs)

    def predict_mean(self, prefs: Any) -> np.ndarray:
        """The posterior mean (n, m) of phi at ``prefs`` (cheaper than ``predict``: no variance)."""
        with _one_blas_thread():
            return self._predict_mean(prefs)

    def _predict(self, prefs: Any) -> tuple[np.ndarray, np.ndarray]:
        """``predict`` without the thread limit (the callers hold it)."""
        x = np.atleast_2d(np.asarray(prefs, dtype=np.float64))
        mean = np.empty((x.shape[0], self.m))
        std = np.empty((x.shape[0], self.m))
        for j, gp in enumerate(self.gps):
            # A variance that rounds below 0 is set to 0 by scikit-learn (with a warning) and clipped here.
            with warnings.catch_warnings():
                warnings.filterwarnings("ignore", message="Predicted variances smaller than 0")
                mu, s = gp.predict(x, return_std=True)
            mean[:, j] = mu
            latent = s * s - self._noise[j] * self._scales[j] ** 2
            std[:, j] = np.sqrt(np.maximum(latent, 0.0))
        return mean, std

    def _predict_mean(self, prefs: Any) -> np.ndarray:
        """``predict_mean`` without the thread limit."""
        x = np.atleast_2d(np.asarray(prefs, dtype=np.float64))
        return np.stack([gp.predict(x) for gp in self.gps], axis=1)

    def draws(self) -> np.ndarray:
        """The fixed standard-normal draws (mc_samples, m) of the Monte Carlo expectation (antithetic pairs)."""
        if self._draws is None:
            half = np.random.default_rng(self.solver.seed).standard_normal((self.solver.mc_samples // 2, self.m))
            self._draws = np.concatenate([half, -half])
        return self._draws

    def candidates(self) -> np.ndarray:
        """The candidate inputs: the fine grid and the sampled preferences ("grid"), or every observed input."""
        if self._candidates is None:
            if self.solver.candidates == "grid":
                self._candidates = np.concatenate([candidate_grid(self.m, self.solver.max_candidates), self.prefs])
            else:
                self._candidates = np.concatenate([self.prefs, self.observed_prefs])
        return self._candidates

    def candidate_values(self) -> np.ndarray:
        """The observed values at ``candidates()`` in "samples" mode (ValueError in "grid" mode, which has none)."""
        if self.solver.candidates == "grid":
            raise ValueError("candidates: expected 'samples' for observed candidate values, got 'grid'")
        return np.concatenate([self.values, self.observed_values])

    def searched_candidates(self) -> np.ndarray:
        """Indices into ``candidates()`` that eq. 42 searches: all of them, or (``nondominated``) those whose
        observed value no other observed value dominates (the first of identical values)."""
        if self._kept is None:
            n = self.candidates().shape[0]
            if self.solver.nondominated:
                self._kept = np.asarray(pcrl_core.non_dominated(self.candidate_values()), dtype=np.int64)
            else:
                self._kept = np.arange(n, dtype=np.int64)
        return self._kept

    def forecast(self, inputs: Any) -> np.ndarray:
        """The values (n, m) the model expects the agent to reach at ``inputs``: observed ones, else the GP mean.

        In "grid" mode every input gets the GP mean; in "samples" mode an input equal to an observed
        one gets its observed value (the first, if it was rolled out more than once).
        """
        x = check_preferences(inputs, self.m)
        out = self.predict_mean(x)
        if self.solver.candidates != "grid":
            known = {row.tobytes(): i for i, row in reversed(list(enumerate(self.candidates())))}
            values = self.candidate_values()
            for i, row in enumerate(x):
                j = known.get(row.tobytes())
                if j is not None:
                    out[i] = values[j]
        return out

    def expected_similarity(self, desired: np.ndarray, mean: np.ndarray, std: np.ndarray) -> np.ndarray:
        """Monte Carlo E[sim(p, phi(p'))] for desired p (B, m) and the GP posterior at p' (B, K, m) -> (B, K)."""
        z = self.draws()
        samples = mean[:, :, None, :] + std[:, :, None, :] * z[None, None, :, :]
        return self._similarity(desired[:, None, None, :], samples).mean(axis=-1)

    # --- eq. 42 -------------------------------------------------------------------------------

    def solve(self, desired: Any) -> Solution:
        """Solves eq. 42 for each desired preference (m,) or (B, m): the input p' that maximizes E[sim(p, phi(p'))].

        ValueError for a p off the simplex (or with the wrong number of entries).
        """
        p = check_preferences(desired, self.m)
        with _one_blas_thread():
            return self._solve(p)

    def _solve(self, p: np.ndarray) -> Solution:
        """``solve`` for validated preferences, in chunks."""
        # Bound the temporaries per desired p (screening, rescoring, one search step) to about 8 M doubles a chunk.
        draws = self.solver.mc_samples * self.m
        per_row = max(
            self.candidates().shape[0] * self.m, (self.solver.top_k + 1) * draws, self.m * (self.m - 1) * draws
        )
        chunk = max(1, min(4096, 8_000_000 // per_row))
        parts = [self._solve_chunk(p[i : i + chunk]) for i in range(0, p.shape[0], chunk)]
        return Solution(
            desired=p,
            inputs=np.concatenate([s.inputs for s in parts]),
            expected_similarity=np.concatenate([s.expected_similarity for s in parts]),
            identity_similarity=np.concatenate([s.identity_similarity for s in parts]),
            moved=np.concatenate([s.moved for s in parts]),
        )

    def _solve_chunk(self, p: np.ndarray) -> Solution:
        """eq. 42 for one chunk of desired preferences (B, m)."""
        if self.solver.candidates != "grid":
            return self._solve_observed_chunk(p)
        b = p.shape[0]
        cands = self.candidates()
        cand_mean, cand_std = self._candidate_posterior()
        # Screen every candidate by the similarity at the GP mean; keep the best top_k per desired p.
        screen = self._similarity(p[:, None, :], cand_mean[None, :, :])
        k = min(self.solver.top_k, cands.shape[0])
        top = np.argsort(-screen, axis=1, kind="stable")[:, :k]
        # Refine the best screened candidate by a pattern search on the similarity at the GP mean.
        refined = self._refine(p, cands[top[:, 0]], screen[np.arange(b), top[:, 0]])
        # Rescore p itself, the screened candidates and the refined point by Monte Carlo; keep the best.
        options = np.concatenate([p[:, None, :], cands[top], refined[:, None, :]], axis=1)
        ref_mean, ref_std = self._predict(np.concatenate([p, refined]))
        mean = np.concatenate([ref_mean[:b, None, :], cand_mean[top], ref_mean[b:, None, :]], axis=1)
        std = np.concatenate([ref_std[:b, None, :], cand_std[top], ref_std[b:, None, :]], axis=1)
        scores = self.expected_similarity(p, mean, std)
        best = np.argmax(scores, axis=1)
        inputs = options[np.arange(b), best]
        inputs = np.stack([np.asarray(pcrl_core.project_simplex(row)) for row in inputs])
        return Solution(
            desired=p,
            inputs=inputs,
            expected_similarity=scores[np.arange(b), best],
            identity_similarity=scores[:, 0],
            moved=best != 0,
        )

    def _solve_observed_chunk(self, p: np.ndarray) -> Solution:
        """eq. 42 over the observed inputs: the best observed value, unless p's own forecast is at least as good.

        A candidate's outcome is its observed value (no uncertainty); p's own outcome is unknown,
        so it is scored by Monte Carlo under the GP's predictive distribution of an outcome
        (latent variance plus the fitted noise). p moves only when the best observed similarity is
        strictly higher; ties keep p, and among equal candidates the first observed one wins. With
        ``nondominated`` only the inputs of non-dominated observed values are candidates and p always
        moves to the best of them (its own outcome is unknown and may be dominated).
        """
        b = p.shape[0]
        kept = self.searched_candidates()
        cands, values = self.candidates()[kept], self.candidate_values()[kept]
        # The similarity of every observed value for every desired p; the best candidate per p.
        observed = self._similarity(p[:, None, :], values[None, :, :])
        pick = np.argmax(observed, axis=1)
        best = observed[np.arange(b), pick]
        # p's own outcome under the GP's predictive distribution (the noise included: one outcome).
        mean, std = self._predict(p)
        outcome_std = np.sqrt(std * std + self._noise * self._scales**2)
        own = self.expected_similarity(p, mean[:, None, :], outcome_std[:, None, :])[:, 0]
        # nondominated: p's own outcome is unknown and may be a dominated one, so p always moves.
        moved = np.ones(b, dtype=bool) if self.solver.nondominated else best > own
        return Solution(
            desired=p,
            inputs=np.where(moved[:, None], cands[pick], p),
            expected_similarity=np.where(moved, best, own),
            identity_similarity=own,
            moved=moved,
        )

    def _candidate_posterior(self) -> tuple[np.ndarray, np.ndarray]:
        """The GP posterior at the candidates, computed once."""
        if self._cand_posterior is None:
            self._cand_posterior = self._predict(self.candidates())
        return self._cand_posterior

    def _moves(self) -> np.ndarray:
        """The pattern-search directions e_i - e_j (i != j): (m (m - 1), m)."""
        eye = np.eye(self.m)
        return np.array([eye[i] - eye[j] for i in range(self.m) for j in range(self.m) if i != j])

    def _refine(self, p: np.ndarray, start: np.ndarray, value: np.ndarray) -> np.ndarray:
        """Pattern search on the simplex for sim(p, mu(p')) from ``start``: take the best improving move, else halve.

        A move along e_i - e_j is shortened so that p'_j stays >= 0, so every trial is on the
        simplex. The first step is the candidate grid's spacing; a point stops after
        ``refine_halvings`` halvings or ``refine_iterations`` iterations. The GP mean alone guides
        the search (a mean costs O(N) per point, a variance O(N^2)); the Monte Carlo rescoring in
        ``solve`` decides whether the refined point beats the screened ones.
        """
        x, best = start.copy(), value.copy()
        if self.solver.refine_iterations == 0 or self.solver.candidates != "grid":
            return x
        moves = self._moves()
        source = np.argmin(moves, axis=1)
        step = np.full(p.shape[0], 1.0 / grid_steps(self.m, self.solver.max_candidates))
        halvings = np.zeros(p.shape[0], dtype=int)
        active = np.ones(p.shape[0], dtype=bool)
        for _ in range(self.solver.refine_iterations):
            idx = np.flatnonzero(active)
            if idx.size == 0:
                break
            # Every move of every active point, with the GP mean at each.
            length = np.minimum(step[idx][:, None], x[idx][:, source])
            trial = np.clip(x[idx][:, None, :] + length[:, :, None] * moves[None, :, :], 0.0, None)
            mean = self._predict_mean(trial.reshape(-1, self.m)).reshape(trial.shape)
            scores = self._similarity(p[idx][:, None, :], mean)
            scores[length <= 0.0] = -np.inf
            pick = np.argmax(scores, axis=1)
            gain = scores[np.arange(idx.size), pick] > best[idx]
            # Move where a step improves; halve the step elsewhere, and stop after the last halving.
            moved = idx[gain]
            x[moved] = trial[gain, pick[gain]]
            best[moved] = scores[gain, pick[gain]]
            stuck = idx[~gain]
            step[stuck] *= 0.5
            halvings[stuck] += 1
            active[stuck[halvings[stuck] > self.solver.refine_halvings]] = False
        return x

    def summary(self) -> dict[str, Any]:
        """The fitted hyper-parameters and fit facts, for printing."""
        return {
            "samples": int(self.prefs.shape[0]),
            "fit_seconds": self.fit_seconds,
            "objectives": [
                {
                    "constant": float(gp.kernel_.k1.k1.constant_value),
                    "length_scale": float(gp.kernel_.k1.k2.length_scale),
                    "noise_level": float(gp.kernel_.k2.noise_level),
                    "log_marginal_likelihood": float(gp.log_marginal_likelihood_value_),
                }
                for gp in self.gps
            ],
            "fit_warnings": self.fit_warnings,
        }


#: Keys of a calibration file that the model itself reads (the rest is kept as ``meta``).
_MODEL_KEYS = frozenset(
    {
        "format",
        "version",
        "gp",
        "solver",
        "prefs",
        "values",
        "observed_prefs",
        "observed_values",
        "fit_seconds",
        "fit_warnings",
        "check",
    }
)


def write_calibration(path: str | os.PathLike, model: CalibrationModel) -> None:
    """Writes a calibration file atomically (JSON; floats round-trip exactly)."""
    pio.atomic_write_json(path, model.to_dict())


def read_calibration(path: str | os.PathLike) -> CalibrationModel:
    """Reads a calibration file and rebuilds its model (see ``CalibrationModel.from_dict``)."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"calibration: {str(path)!r} does not exist (run pcrl calibrate first)")
    return CalibrationModel.from_dict(pio.read_json(path), source=str(path))


def open_calibration(run_dir: str | os.PathLike, which: str, model_file: str | os.PathLike) -> CalibrationModel:
    """The calibration of a run's agent, checked against the model file it was fitted for.

    FileNotFoundError when the run has none (run ``pcrl calibrate`` first); ValueError when it was
    fitted for another model file (the run was trained further or replaced since).
    """
    run_dir = Path(run_dir)
    path = run_dir / calibration_file(which)
    if not path.exists():
        agent = " --agent best" if which == "best" else ""
        raise FileNotFoundError(
            f"run_dir: {str(run_dir)!r} has no {path.name} (run pcrl calibrate{agent} {run_dir} first)"
        )
    model = read_calibration(path)
    expected = model.meta.get("model_sha256")
    got = file_sha256(model_file)
    if expected != got:
        raise ValueError(
            f"calibration: {path} was fitted for another {model.meta.get('model_file', 'model')} "
            f"(SHA-256 {str(expected)[:12]}...), got {Path(model_file).name} with {got[:12]}... "
            f"(the run changed since; rerun pcrl calibrate {run_dir})"
        )
    return model


@dataclass
class _Cache:
    """A bounded least-recently-used map from a preference's bytes to its calibrated input."""

    limit: int = 100_000
    entries: OrderedDict[bytes, np.ndarray] = field(default_factory=OrderedDict)

    def get(self, key: bytes) -> np.ndarray | None:
        """The cached input, marked as recently used, or None."""
        row = self.entries.get(key)
        if row is not None:
            self.entries.move_to_end(key)
        return row

    def put(self, key: bytes, row: np.ndarray) -> None:
        """Stores an input, dropping the least recently used beyond the limit."""
        self.entries[key] = row
        self.entries.move_to_end(key)
        while len(self.entries) > self.limit:
            self.entries.popitem(last=False)


class CalibratedAgent:
    """An agent whose preference input goes through eq. 42 first: act(obs, p) = base.act(obs, p'(p)).

    p' is solved once per distinct p (exact float64 bytes) and cached; ``prepare(prefs)`` solves a
    batch up front (an evaluation on the test grid does that). Everything else (``config``,
    ``reward_dim``, ``value``) behaves as the wrapped agent's, with p replaced by p'.
    """

    def __init__(self, base: Any, model: CalibrationModel):
        if model.m != base.reward_dim:
            raise ValueError(f"calibration: expected {base.reward_dim} objectives (the agent's), got {model.m}")
        self.base = base
        self.model = model
        self.config = base.config
        self.reward_dim = base.reward_dim
        self._cache = _Cache()

    def prepare(self, prefs: Any) -> None:
        """Solves eq. 42 for every preference of ``prefs`` not cached yet, in one batch."""
        self.calibrated_preference(prefs)

    def calibrated_preference(self, p: Any) -> np.ndarray:
        """The calibrated input p' for a preference (m,) -> (m,) or a batch (n, m) -> (n, m)."""
        p_arr = check_preferences(p, self.reward_dim)
        keys = [row.tobytes() for row in p_arr]
        out = np.empty_like(p_arr)
        missing: dict[bytes, int] = {}
        # Rows seen before come from the cache; the rest are solved together.
        for i, key in enumerate(keys):
            row = self._cache.get(key)
            if row is None:
                missing.setdefault(key, i)
            else:
                out[i] = row
        if missing:
            solved = self.model.solve(p_arr[list(missing.values())]).inputs
            for key, row in zip(missing, solved):
                self._cache.put(key, row)
            for i, key in enumerate(keys):
                if key in missing:
                    out[i] = self._cache.entries[key]
        return out[0] if np.asarray(p).ndim == 1 else out

    def act(self, obs: Any, p: Any, *, deterministic: bool = True, rng: np.random.Generator | None = None) -> Any:
        """The wrapped agent's action for ``obs`` under the calibrated input p'(p)."""
        p_in = self.calibrated_preference(np.atleast_2d(np.asarray(p, dtype=np.float64)))
        return self.base.act(obs, p_in, deterministic=deterministic, rng=rng)

    def value(self, obs: Any, p: Any) -> np.ndarray:
        """The wrapped agent's critic value under the calibrated input p'(p)."""
        p_in = self.calibrated_preference(np.atleast_2d(np.asarray(p, dtype=np.float64)))
        return self.base.value(obs, p_in)

    def policy_fn(self, *, deterministic: bool = True, seed: int = 0) -> Any:
        """A batched (obs, p) -> actions function for pcrl.evaluate, acting on p'(p)."""
        rng = np.random.default_rng(seed)
        return lambda obs, p: self.act(np.atleast_2d(obs), p, deterministic=deterministic, rng=rng)


__all__ = [
    "CALIBRATION_FORMAT",
    "CALIBRATION_VERSION",
    "CalibratedAgent",
    "CalibrationModel",
    "Solution",
    "SolverSettings",
    "calibration_file",
    "CANDIDATE_SETS",
    "SIMILARITIES",
    "candidate_grid",
    "cosine_batch",
    "file_sha256",
    "grid_steps",
    "open_calibration",
    "psi_batch",
    "read_calibration",
    "resolve_candidates",
    "write_calibration",
]
