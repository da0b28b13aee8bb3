"""The cost of calibration (App. H): GP fit time, eq. 42's solve time on the test grid, time per calibrated act.

    python bench/calibration_cost.py [--run RUN] [--repeats 3] [--max-m 6]

Fit and solve are timed on a synthetic agent (it reaches 10 p^2 / ||p^2|| for input p) with
``pcrl calibrate``'s default sample count (the m corners + 50 m uniform preferences) for m = 2..6,
for both candidate sets, and for the samples set with the 4000 m observed candidates (on the
simplex and its faces) that ``pcrl calibrate`` adds for an agent with discrete outcomes. With
``--run RUN`` (a calibrated run: ``pcrl calibrate RUN`` first) the per-act times are measured on
its agent: a plain ``act(obs, p)``, a calibrated one whose p is cached, the cached lookup
p -> p' alone, and a calibrated act for a new p (one solve). Medians of ``--repeats`` runs (acts:
of 200 each; torch on one thread).
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import time

import numpy as np

import pcrl_core
from pcrl.calibrate import default_candidate_samples, default_samples, sample_preferences
from pcrl.calibration import CalibrationModel, SolverSettings


def _squared_direction(p: np.ndarray) -> np.ndarray:
    """The synthetic agent's value for input p."""
    q = np.asarray(p) ** 2
    return 10.0 * q / np.linalg.norm(q, axis=-1, keepdims=True)


def _median_seconds(fn, repeats: int) -> float:
    """Median wall time of ``repeats`` calls."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def model_costs(repeats: int, max_m: int = 6) -> list[dict]:
    """Fit and solve times of the synthetic agent's calibration for m = 2..max_m."""
    rows = []
    for m in range(2, max_m + 1):
        prefs = np.concatenate([np.eye(m), np.asarray(pcrl_core.sample_preferences(default_samples(m), m, 1))])
        values = _squared_direction(prefs)
        grid = np.asarray(pcrl_core.preference_grid(m, 0.1))
        fit = _median_seconds(lambda: CalibrationModel.fit(prefs, values, seed=0), repeats)
        row = {"m": m, "samples": len(prefs), "test_prefs": len(grid), "fit_s": round(fit, 3)}
        observed = sample_preferences(m, default_candidate_samples(m), 2, 0.1, faces=True)
        for candidates in ("grid", "samples", "observed"):
            solver = SolverSettings(candidates="grid" if candidates == "grid" else "samples")
            model = CalibrationModel.fit(prefs, values, seed=0, solver=solver)
            if candidates == "observed":
                model.add_observed(observed, _squared_direction(observed))
            # A fresh copy per repeat, so that the candidates' posterior is computed each time.
            data = model.to_dict()
            solve = _median_seconds(lambda: CalibrationModel.from_dict(data).solve(grid), repeats)
            reload = _median_seconds(lambda: CalibrationModel.from_dict(data), repeats)
            inputs = model.solve(grid).inputs
            cs = float(np.mean([pcrl_core.cosine_similarity(p, v) for p, v in zip(grid, _squared_direction(inputs))]))
            row[f"solve_{candidates}_s"] = round(solve - reload, 3)
            row[f"cs_after_{candidates}"] = round(cs, 5)
        row["reload_s"] = round(reload, 3)
        row["cs_before"] = round(
            float(np.mean([pcrl_core.cosine_similarity(p, v) for p, v in zip(grid, _squared_direction(grid))])), 5
        )
        rows.append(row)
        print(json.dumps(row), flush=True)
    return rows


def act_costs(run: str, repeats: int) -> dict:
    """Per-act times of a calibrated run's agent: plain, calibrated with p cached, calibrated with a new p."""
    import torch

    import pcrl

    torch.set_num_threads(1)
    base = pcrl.load(run)
    agent = pcrl.load(run, calibrated=True)
    config = base.config
    envs = config.profile.make_vec(config, 1, 0)
    obs = np.asarray(envs.reset()[0], dtype=np.float64)[0]
    envs.close()
    m = config.reward_dim
    p = np.full(m, 1.0 / m)
    agent.act(obs, p)
    new_prefs = np.asarray(pcrl_core.sample_preferences(200 * repeats, m, 123))

    def per_act(fn, n=200) -> float:
        start = time.perf_counter()
        for i in range(n):
            fn(i)
        return (time.perf_counter() - start) / n

    plain = statistics.median(per_act(lambda i: base.act(obs, p)) for _ in range(repeats))
    cached = statistics.median(per_act(lambda i: agent.act(obs, p)) for _ in range(repeats))
    lookup = statistics.median(per_act(lambda i: agent.calibrated_preference(p)) for _ in range(repeats))
    fresh = statistics.median(per_act(lambda i, k=k: agent.act(obs, new_prefs[k * 200 + i])) for k in range(repeats))
    row = {
        "run": run,
        "m": m,
        "candidates": agent.model.solver.candidates,
        "samples": int(agent.model.prefs.shape[0]),
        "observed_candidates": int(agent.model.observed_prefs.shape[0]),
        "plain_act_us": round(plain * 1e6, 1),
        "cached_calibrated_act_us": round(cached * 1e6, 1),
        "cached_lookup_us": round(lookup * 1e6, 1),
        "new_p_calibrated_act_ms": round(fresh * 1e3, 2),
    }
    print(json.dumps(row), flush=True)
    return row


def main() -> None:
    """Prints one JSON line per measurement."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--run", action="append", default=[], help="a calibrated run for the per-act times")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--skip-model", action="store_true", help="only the per-act times")
    parser.add_argument("--max-m", type=int, default=6, help="the synthetic agent's largest m (2..6)")
    args = parser.parse_args()
    print(json.dumps({"machine": platform.processor() or platform.machine(), "python": platform.python_version()}))
    if not args.skip_model:
        model_costs(args.repeats, args.max_m)
    for run in args.run:
        act_costs(run, args.repeats)


if __name__ == "__main__":
    main()
