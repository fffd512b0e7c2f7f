"""Throughput of the batched objective against the naive reference, on the VGT scenario set.

Run from anywhere: ``python studies/benchmarks/objective_throughput.py [--quick]``; writes
``results/benchmarks/objective_throughput.csv``.

Scenario set: ``studies/models/vgt4.toml`` (93 candidate rods) in 12 configurations — the
direct position problem on ``vgt4_reduced.toml`` (nominal, each actuator at its min and max
stroke, all at min, two mixed settings), the full model placed from each — × its 3 load
cases = 36 scenarios. For u = 4, 8 and 12 links:

* batched: :class:`placement.search.objective.Objective` on random placements, all scenarios per
  call (best of 3 repeats);
* naive: what a placement costs without the fast form — per placement and scenario the
  stiffness matrix is assembled and factorized and the correction solved by the direct
  formulas (:func:`vgtcore.correction.correct`), timed on a small sample;

and the rate is scenario-evaluations (one placement on one scenario) per second. The naive
values are checked against the batched ones (``max_abs_diff``).

With limits (rows ``limits`` ≠ "none"): every candidate is given a catalogue actuator's
rating, ``max_force`` = 5 kN and ``max_stroke`` = 0.1 mm (those of
``studies/paper_vgt_limits.toml``), so that each link force is bounded by
min(5 kN, k · 0.1 mm); the batched objective then solves a box QP where a bound binds
(:mod:`placement.search.bounded_batch`), and the naive reference is
:func:`vgtcore.correction.correct` with the same limits. ``unbounded_rate`` is the batched rate
without limits on the same placements, timed in turns with the bounded one (best of 5 each),
``slowdown`` = unbounded_rate / batched_rate (the issue's target: at most 5 at u = 4 and 8),
``binding_share`` the share of scenario evaluations whose unbounded forces leave the box and
``solved_share`` the share the worst-case objective actually solves as QPs (the others cannot
be a placement's worst scenario). ``peak_mem_mb``: the
process's ``resource.getrusage(RUSAGE_SELF).ru_maxrss`` in MiB when the row's timings are done —
the high-water mark of the whole process (Python, NumPy, SciPy, the scenario set and the
placements), not of the objective alone, and cumulative over the rows before it.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np
import pandas as pd

from vgtcore import Statics
from vgtcore.correction import correct
from vgtcore.examples import vgt4_configurations
from vgtcore.limits import Limits
from placement.search.objective import Objective
from placement.search.scenarios import build_scenarios
from memory import peak_mem_mb

ROOT = Path(__file__).resolve().parents[2]
MODELS = ROOT / "studies" / "models"
OUT = ROOT / "results" / "benchmarks" / "objective_throughput.csv"
BATCH = {4: 60_000, 8: 20_000, 12: 8_000}     # placements per batched timing
NAIVE = 10                                     # placements timed naively (× 36 scenarios)
#: the catalogue actuator of the rows with limits: N and m (paper_vgt_limits.toml)
MAX_FORCE, MAX_STROKE = 5e3, 1e-4


def batched_rate(objective: Objective, X: np.ndarray, repeats: int = 3) -> float:
    objective(X[:100])                                   # warm caches
    best = np.inf
    for _ in range(repeats):
        t = time.perf_counter()
        objective(X)
        best = min(best, time.perf_counter() - t)
    return best


def turns(objectives, X: np.ndarray, repeats: int = 5) -> list[float]:
    """Best time of each objective on X, the objectives taking turns within each round (so
    that a change of machine load hits them alike), after one warm-up call each."""
    for objective in objectives:
        objective(X[:100])
    best = [np.inf] * len(objectives)
    for _ in range(repeats):
        for k, objective in enumerate(objectives):
            t = time.perf_counter()
            objective(X)
            best[k] = min(best[k], time.perf_counter() - t)
    return best


def naive(models: dict, sc, X: np.ndarray, limits=None):
    """(seconds, β (P, M, L)): assemble, factorize and solve per placement per scenario
    (with ``limits``, the bounded direct formulas)."""
    beta = np.empty((len(X), sc.n_configurations, sc.n_loads))
    t = time.perf_counter()
    for p, S in enumerate(X):
        links = [sc.candidates[i] for i in S]
        for m, name in enumerate(sc.configurations):
            for l, case in enumerate(sc.loads):
                beta[p, m, l] = correct(Statics(models[name]), case, links, sc.objective,
                                        limits=limits).beta
    return time.perf_counter() - t, beta


def row(models, sc, u: int, X: np.ndarray, seconds: float, objective: Objective,
        precompute: float, limits=None) -> dict:
    """One CSV row: the batched rate, the naive rate on the first NAIVE placements (with the
    same limits) and the largest |Δβ| between the two."""
    n = X.shape[0]
    fast = n * sc.n_scenarios / seconds
    naive_seconds, ref = naive(models, sc, X[:NAIVE], limits)
    slow = NAIVE * sc.n_scenarios / naive_seconds
    diff = float(np.abs(objective.beta(X[:NAIVE]) - ref).max())
    return {"model": "vgt4", "objective": sc.objective, "u": u,
            "limits": "none" if limits is None else
            f"{MAX_FORCE:g} N, {MAX_STROKE:g} m",
            "configurations": sc.n_configurations, "load_sets": sc.n_loads,
            "scenarios": sc.n_scenarios, "candidates": sc.n_candidates,
            "scenario_set_bytes": sc.nbytes, "precompute_seconds": precompute,
            "batched_placements": n, "batched_seconds": seconds,
            "batched_rate": fast, "naive_placements": NAIVE,
            "naive_seconds": naive_seconds, "naive_rate": slow,
            "speedup": fast / slow, "max_abs_diff": diff, "cores": os.cpu_count(),
            "peak_mem_mb": peak_mem_mb()}


def main(quick: bool = False) -> pd.DataFrame:
    full, models = vgt4_configurations()
    t = time.perf_counter()
    sc = build_scenarios(full, models, objective="energy")
    precompute = time.perf_counter() - t
    print(f"{sc.describe()}; precompute {precompute:.2f} s")
    limits = Limits.of(full, max_force=MAX_FORCE, max_stroke=MAX_STROKE)
    bounded = build_scenarios(full, models, objective="energy", limits=limits)
    rng = np.random.default_rng(2024)
    rows = []
    for u, n in BATCH.items():
        n = n // 10 if quick else n
        X = np.sort(np.argsort(rng.random((n, sc.n_candidates)), axis=1)[:, :u], axis=1)
        objective = Objective(sc)
        seconds = batched_rate(objective, X)
        rows.append(row(models, sc, u, X, seconds, objective, precompute))
        if u in (4, 8):
            capped = Objective(bounded)
            free_seconds, capped_seconds = turns([Objective(sc), capped], X)
            capped.bounded_items = 0
            capped(X)
            solved = capped.bounded_items / (n * sc.n_scenarios)
            capped.bounded_items = 0
            capped.beta(X)
            binding = capped.bounded_items / (n * sc.n_scenarios)
            rows.append({**row(models, bounded, u, X, capped_seconds, capped, precompute,
                               limits),
                         "unbounded_rate": n * sc.n_scenarios / free_seconds,
                         "slowdown": capped_seconds / free_seconds,
                         "binding_share": binding, "solved_share": solved})
        for r in rows[-2 if u in (4, 8) else -1:]:
            print(f"u = {u:2d} ({r['limits']}): batched {r['batched_rate']:.3g} /s, naive "
                  f"{r['naive_rate']:.3g} /s, speedup {r['speedup']:.3g}, max |Δβ| "
                  f"{r['max_abs_diff']:.2g}" + ("" if r["limits"] == "none" else
                  f"; {r['slowdown']:.2f}x the unbounded time, binding "
                  f"{r['binding_share']:.3f}, solved {r['solved_share']:.4f}")
                  + f"; peak memory {r['peak_mem_mb']:.0f} MiB")
    frame = pd.DataFrame(rows)
    OUT.parent.mkdir(parents=True, exist_ok=True)
    frame.to_csv(OUT, index=False)
    print(f"wrote {OUT.relative_to(ROOT)}")
    return frame


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="a tenth of the batched placements")
    main(parser.parse_args().quick)
