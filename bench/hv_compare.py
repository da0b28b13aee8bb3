"""Compare pcrl's exact hypervolume with moocore, pygmo and hvwfg in one process.

The fronts are the standard test fronts as minimization fronts in [0, 1]^d (linear: points
on the simplex; spherical: points on the positive orthant of the unit sphere; random: a
random mutually non-dominated set on a random decreasing surface), seeded, with the
reference point 1.1 in every coordinate. pcrl maximizes, so it gets the negated points and
reference; the others minimize and get the front as is. Each library's input is prepared in
its own convention once per case, outside the timed calls (for pcrl the negated copies), so
no library pays a conversion inside its timing. Every library computes every case
in the same run; the values must agree to 1e-9 relative, and the table gives median times
per call and the ratio of the fastest other library's time to pcrl's (one and two threads).

Usage:
    PYTHONPATH=build-hv:python python bench/hv_compare.py [--dims 6] [--n 50,100,200,500,1000]
        [--fronts linear] [--budget 1.0] [--rounds 5] [--libs pcrl,moocore,pygmo,hvwfg]
        [--hbda PATH/nonincremental] [--clock wall|cpu] [--quick]

``--quick`` checks agreement only (what CI runs): every front at d = 2..6 and 8 and n = 10, 60,
one short timing round, the libraries that are installed; exit status 1 if any value
disagrees.

``--hbda`` adds HBDA (Lacour, Klamroth and Fonseca's box decomposition, its ``nonincremental``
program built from its public repository with ``-O3``): each round writes the front scaled
into [0, 1]^d (reference 1.1 -> 1, so its HV times 1.1^d is compared) and runs it with ``-O
-n R``; its time is its own report, user CPU time per run excluding its input sort, so under
load it is not slowed the way the in-process wall-clock times are (a conservative comparison
for pcrl); ``--clock cpu`` times the in-process calls by the process's CPU time instead, the
like-for-like comparison on a loaded machine.
"""

from __future__ import annotations

import argparse
import os
import re
import statistics
import subprocess
import tempfile
import time

# One BLAS thread: idle BLAS workers spinning would steal the cores being timed.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import numpy as np  # noqa: E402

import pcrl_core  # noqa: E402


def make_front(kind: str, n: int, d: int, seed: int) -> np.ndarray:
    """A seeded minimization front of n points in [0, 1]^d."""
    rng = np.random.default_rng(seed)
    if kind == "linear":
        x = rng.exponential(size=(n, d))
        return x / x.sum(axis=1, keepdims=True)
    if kind == "spherical":
        x = np.abs(rng.normal(size=(n, d)))
        return x / np.linalg.norm(x, axis=1, keepdims=True)
    # Random non-dominated: uniform positions in the first d - 1 coordinates lifted onto a
    # random strictly decreasing surface x_d = 1 - sum_j w_j y_j^e_j, so no point dominates
    # another.
    w = rng.random(d - 1) + 0.1
    e = 0.3 + 2.7 * rng.random(d - 1)
    y = rng.random((n, d - 1))
    last = 1.0 - (w / w.sum() * y**e).sum(axis=1)
    return np.ascontiguousarray(np.column_stack([y, last]))


# The clock of the timed calls: wall time by default; --clock cpu sets the process's CPU time
# (all its threads: the 2-thread column then sums both), which a loaded machine's waits for a
# core do not inflate, as HBDA's own report is.
CLOCK = time.perf_counter


def as_is(x: np.ndarray, r: np.ndarray) -> tuple:
    """The minimization front and reference, as the minimizing libraries take them."""
    return x, r


def negated(x: np.ndarray, r: np.ndarray) -> tuple:
    """The front and reference in pcrl's maximization convention (contiguous copies)."""
    return np.ascontiguousarray(-x), np.ascontiguousarray(-r)


def libraries(names: list[str]) -> dict:
    """(prepare, hv) pairs for the requested libraries that import.

    prepare(front, ref) converts a case once to the library's own convention; hv(*prepared)
    is the timed call.
    """
    libs = {}
    if "pcrl" in names:
        libs["pcrl"] = (negated, lambda x, r: pcrl_core.hypervolume(x, r, threads=1))
        libs["pcrl-2thr"] = (negated, lambda x, r: pcrl_core.hypervolume(x, r, threads=2))
    if "moocore" in names:
        import moocore

        libs["moocore"] = (as_is, lambda x, r: float(moocore.hypervolume(x, ref=r)))
    if "pygmo" in names:
        import pygmo

        libs["pygmo"] = (as_is, lambda x, r: float(pygmo.hypervolume(x).compute(r)))
    if "hvwfg" in names:
        try:
            import hvwfg

            libs["hvwfg"] = (as_is, lambda x, r: float(hvwfg.wfg(x, r)))
        except ImportError:
            print("hvwfg is not installed (pip install hvwfg); skipping it")
    return libs


def hbda_library(path: str):
    """(prepare, hv) for HBDA's nonincremental program; hv returns (value, seconds per run).

    prepare writes the front, scaled by 1 / 1.1 into [0, 1]^d, to a temporary file; hv runs
    the program with the all-ones reference (-O) and R runs (-n R, R from an environment
    budget set by time_calls) and parses its HV and its per-run user CPU time.
    """

    def prepare(x: np.ndarray, r: np.ndarray) -> tuple:
        if not np.allclose(r, 1.1):
            raise ValueError(f"ref: expected 1.1 in every coordinate for --hbda, got {r}")
        f = tempfile.NamedTemporaryFile("w", suffix=".txt", delete=False)
        np.savetxt(f, x / 1.1, fmt="%.17g")
        f.close()
        return (f.name, x.shape[1])

    def hv(name: str, d: int, runs: int = 1) -> tuple[float, float]:
        out = subprocess.run([path, "-O", "-n", str(runs), name], capture_output=True, text=True, check=True).stdout
        value = float(re.search(r"Hypervolume: (\S+)", out).group(1)) * 1.1**d
        match = re.search(r"average over \d+ runs: (\S+)\)", out)
        seconds = float(match.group(1)) if match else float(re.search(r"Elapsed time: (\S+)", out).group(1))
        return value, seconds

    return prepare, hv


def time_hbda(lib, x, ref, budget: float, rounds: int) -> tuple[float, float]:
    """HBDA's value (full printed precision is 7 digits: checked to 1e-6) and median seconds
    per run over `rounds` invocations of about budget / rounds each."""
    prepare, hv = lib
    args = prepare(x, ref)
    try:
        value, once = hv(*args, runs=1)
        runs = int(min(200, max(1, budget / rounds / max(once, 1e-6))))
        times = [hv(*args, runs=runs)[1] for _ in range(rounds)]
    finally:
        os.unlink(args[0])
    return value, statistics.median(times)


def time_calls(libs: dict, x, ref, budget: float, rounds: int) -> tuple[dict, dict]:
    """Values and median seconds per call of every library on one case.

    Every library's input is prepared once (untimed) and its value taken from one untimed
    call. Then `rounds` rounds, each visiting every library in turn: one timed call to
    gauge, untimed warm-up calls for at least 50 ms (a fifth of the round's budget if that is
    less) and at least min(10, a fifth of the repeats) calls, then up to 50 timed repeats
    within budget / rounds, back to back. A library's time is the median over rounds of its
    per-round medians. On this machine calls right after another library ran were up to 3x
    slower (caches and branch predictors refilling): with only 10 warm-up calls, pcrl's
    one-thread column (timed first on each front) was still up to 1.5x above its identical
    two-thread one at d = 4, n = 200, and moocore's d = 4 times were up to 1.5x higher than
    after 50 ms of warm-up. With one round, a burst of other work on the shared machine could
    land on one library's whole sample (ratios moved by up to 2x between runs); rounds spread
    each library's samples over the whole case.
    """
    values, prepared, per_round = {}, {}, {}
    for k, (prepare, fn) in libs.items():
        prepared[k] = prepare(x, ref)
        values[k] = fn(*prepared[k])
        per_round[k] = []
    share = budget / rounds
    for _ in range(rounds):
        for k, (_, fn) in libs.items():
            args = prepared[k]
            t0 = CLOCK()
            fn(*args)
            once = CLOCK() - t0
            reps = int(min(50, max(0, share / max(once, 1e-9) - 1)))
            warm_end = time.perf_counter() + min(0.05, share / 5)
            n_warm = 0
            while n_warm < min(10, reps // 5) or time.perf_counter() < warm_end:
                fn(*args)
                n_warm += 1
            samples = [once]
            for _ in range(reps):
                t0 = CLOCK()
                fn(*args)
                samples.append(CLOCK() - t0)
            per_round[k].append(statistics.median(samples))
    times = {k: statistics.median(v) for k, v in per_round.items()}
    return values, times


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dims", default="6", help="comma-separated d values")
    parser.add_argument("--n", default="50,100,200,500,1000", help="comma-separated sizes")
    parser.add_argument("--fronts", default="linear", help="linear,spherical,random")
    parser.add_argument("--budget", type=float, default=1.0, help="seconds per library and case")
    parser.add_argument("--rounds", type=int, default=5, help="timing rounds per case")
    parser.add_argument("--libs", default="pcrl,moocore,pygmo,hvwfg")
    parser.add_argument("--hbda", default="", help="path of HBDA's nonincremental program (optional)")
    parser.add_argument("--clock", choices=["wall", "cpu"], default="wall", help="what the timed calls measure")
    parser.add_argument(
        "--quick", action="store_true", help="agreement only: d = 2..6, n = 10, 60, every front, a token timing budget"
    )
    args = parser.parse_args(argv)
    global CLOCK
    CLOCK = time.process_time if args.clock == "cpu" else time.perf_counter
    if args.quick:
        args.dims, args.n, args.fronts = "2,3,4,5,6,8", "10,60", "linear,spherical,random"
        args.budget, args.rounds = 0.01, 1
    libs = libraries(args.libs.split(","))
    names = list(libs)
    hbda = hbda_library(args.hbda) if args.hbda else None
    if hbda:
        names.append("hbda")
    others = [k for k in names if not k.startswith("pcrl")]
    header = f"{'front':9} {'d':>2} {'n':>5} " + " ".join(f"{k + ' ms':>12}" for k in names)
    header += f" {'best other':>10} {'x (1 thr)':>9} {'x (2 thr)':>9}"
    print(header)
    bad = compared = 0
    for kind in args.fronts.split(","):
        for d in map(int, args.dims.split(",")):
            for n in map(int, args.n.split(",")):
                x = make_front(kind, n, d, seed=1000 * d + n)
                ref = np.full(d, 1.1)
                values, times = time_calls(libs, x, ref, args.budget, max(1, args.rounds))
                if hbda:
                    values["hbda"], times["hbda"] = time_hbda(hbda, x, ref, args.budget, max(1, args.rounds))
                base = values[names[0]]
                for k in names:
                    compared += 1
                    # HBDA prints its HV with 7 significant digits.
                    tol = 1e-6 if k == "hbda" else 1e-9
                    if abs(values[k] - base) > tol * abs(base):
                        print(f"DISAGREE {kind} d={d} n={n}: {k}={values[k]!r} vs {names[0]}={base!r}")
                        bad += 1
                row = f"{kind:9} {d:>2} {n:>5} " + " ".join(f"{times[k] * 1e3:12.3f}" for k in names)
                if others and "pcrl" in times:
                    best = min(others, key=lambda k: times[k])
                    row += f" {best:>10} {times[best] / times['pcrl']:9.2f}"
                    row += f" {times[best] / times['pcrl-2thr']:9.2f}"
                print(row, flush=True)
    print(f"# {compared - bad} of {compared} values agree with {names[0]} to 1e-9 relative ({', '.join(names)})")
    # Agreement needs another library beside pcrl.
    return 1 if bad or not others else 0


if __name__ == "__main__":
    raise SystemExit(main())
