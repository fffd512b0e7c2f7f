"""Throughput of the batched objective against the naive reference, on the VGT scenario set.

Run from anywhere: ``python studies/benchmarks/objective_throughput.py [--quick]``; writes
``results/benchmarks/objective_throughput.csv``.

Scenario set: ``studies/models/vgt4.toml`` (93 candidate rods) in 12 configurations — the
direct position problem on ``vgt4_reduced.toml`` (nominal, each actuator at its min and max
stroke, all at min, two mixed settings), the full model placed from each — × its 3 load
cases = 36 scenarios. For u = 4, 8 and 12 links:

* batched: :class:`placement.search.objective.batched.Objective` on random placements, all scenarios per
  call (best of 3 repeats);
* naive: what a placement costs without the fast form — per placement and scenario the
  stiffness matrix is assembled and factorized and the correction solved by the direct
  formulas (:func:`vgtcore.correction.direct.correct`), timed on a small sample;

and the rate is scenario-evaluations (one placement on one scenario) per second. The naive
values are checked against the batched ones (``max_abs_diff``).

With limits (rows ``limits`` ≠ "none"): every candidate is given a catalogue actuator's
rating, ``max_force`` = 5 kN and ``max_stroke`` = 0.1 mm (those of
``studies/paper_vgt_limits.toml``), so that each link force is bounded by
min(5 kN, k · 0.1 mm); the batched objective then solves a box QP where a bound binds
(:mod:`placement.search.objective.bounded`), and the naive reference is
:func:`vgtcore.correction.direct.correct` with the same limits. ``unbounded_rate`` is the batched rate
without limits on the same placements, timed in turns with the bounded one (best of 5 each),
``slowdown`` = unbounded_rate / batched_rate (the issue's target: at most 5 at u = 4 and 8),
``binding_share`` the share of scenario evaluations whose unbounded forces leave the box and
``solved_share`` the share the worst-case objective actually solves as QPs (the others cannot
be a placement's worst scenario). The ``points`` rows do the same for the precision-point
objective (the tip, 2 DOFs) with limits and the residual measure (what a tip requirement
aggregates, ``measure``), on fewer placements: there Φ_SS has rank 2, any placement of more
links is singular, almost every item binds, and the worst-case shortcut is what keeps the
QPs few. ``peak_mem_mb``: the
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
from memory import peak_mem_mb

from placement.campaign.folder.outputs import write_csv
from placement.search.objective.batched import Objective
from placement.search.scenarios import build_scenarios
from vgtcore import Statics
from vgtcore.correction.direct import correct
from vgtcore.correction.limits import Limits
from vgtexamples.models import vgt4_configurations

ROOT = Path(__file__).resolve().parents[2]
MODELS = ROOT / "studies" / "models"
OUT = ROOT / "results" / "benchmarks" / "objective_throughput.csv"
BATCH = {4: 60_000, 8: 20_000, 12: 8_000}     # placements per batched timing
NAIVE = 10                                     # placements timed naively (× 36 scenarios)
#: the catalogue actuator of the rows with limits: N and m (paper_vgt_limits.toml)
MAX_FORCE, MAX_STROKE = 5e3, 1e-4
#: u of the rows with limits; the precision-point rows (with limits only) and their batches
LIMITED = (4, 8)
POINTS_BATCH = {4: 4_000, 8: 2_000}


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


def limited_row(models, free, bounded, u: int, X: np.ndarray, precompute: float,
                limits, measure: str) -> dict:
    """The row of the placements X with limits: the bounded and the unbounded objective timed
    in turns, the shares of binding and of solved scenario evaluations."""
    n, S = X.shape[0], free.n_scenarios
    capped = Objective(bounded, measure=measure)
    free_seconds, capped_seconds = turns([Objective(free, measure=measure), capped], X)
    capped.bounded_items = 0
    capped(X)
    solved = capped.bounded_items / (n * S)
    capped.bounded_items = 0
    capped.beta(X)
    binding = capped.bounded_items / (n * S)
    return {**row(models, bounded, u, X, capped_seconds, capped, precompute, limits),
            "measure": measure, "unbounded_rate": n * S / free_seconds,
            "slowdown": capped_seconds / free_seconds, "binding_share": binding,
            "solved_share": solved}


def report(r: dict) -> None:
    print(f"{r['objective']:>6} u = {r['u']:2d} ({r['limits']}): batched {r['batched_rate']:.3g}"
          f" /s, naive {r['naive_rate']:.3g} /s, speedup {r['speedup']:.3g}, max |Δβ| "
          f"{r['max_abs_diff']:.2g}" + ("" if r["limits"] == "none" else
          f"; {r['slowdown']:.2f}x the unbounded time, binding {r['binding_share']:.3f}, "
          f"solved {r['solved_share']:.4f}") + f"; peak memory {r['peak_mem_mb']:.0f} MiB")


def main(quick: bool = False) -> pd.DataFrame:
    full, models = vgt4_configurations()
    t = time.perf_counter()
    sc = build_scenarios(full, models, objective="energy")
    precompute = time.perf_counter() - t
    print(f"{sc.describe()}; precompute {precompute:.2f} s")
    limits = Limits.of(full, max_force=MAX_FORCE, max_stroke=MAX_STROKE)
    rng = np.random.default_rng(2024)
    rows = []
    for objective, batch, measure in (("energy", BATCH, "ratio"),
                                      ("points", POINTS_BATCH, "residual")):
        free = sc if objective == "energy" else build_scenarios(full, models, objective=objective)
        bounded = build_scenarios(full, models, objective=objective, limits=limits)
        for u, n in batch.items():
            n = n // 10 if quick else n
            X = np.sort(np.argsort(rng.random((n, sc.n_candidates)), axis=1)[:, :u], axis=1)
            if objective == "energy":
                objective_ = Objective(free)
                rows.append(row(models, free, u, X, batched_rate(objective_, X), objective_,
                                precompute))
                report(rows[-1])
            if u in LIMITED:
                rows.append(limited_row(models, free, bounded, u, X, precompute, limits,
                                        measure))
                report(rows[-1])
    frame = pd.DataFrame(rows)
    write_csv(OUT, frame)
    print(f"wrote {OUT.relative_to(ROOT)}")
    return frame


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="a tenth of the batched placements")
    main(parser.parse_args().quick)
