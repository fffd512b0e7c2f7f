"""Benchmark: linear statics (eq 1) of vgtcore against OpenSeesPy on a growing 3D lattice mast.

**Model.** The mast of vgtexamples.models (pinned base, random top loads, steel rods of 1 cm²) at
``SIZES`` (bays, cells across the section): 102 to 115 260 rods.

**Ours**, timed from arrays to displacements: ``model_from_arrays`` (validation) →
``Statics`` (assembly of K_ff, ordering, factorization) → ``solve``. The arrays are made
beforehand.

**OpenSees**, the same model (nodes, ``fix`` at the pins, ``Truss`` elements on an ``Elastic``
material, nodal loads, ``Plain`` constraints, ``Linear`` algorithm, ``LoadControl`` 1,
``Static`` analysis), built beforehand; timed on ``analyze(1)`` alone (numbering, assembly,
factorization, solve). Its linear systems ``BandSPD`` and ``ProfileSPD`` are tried with the
``RCM`` and the ``Plain`` numberer (the mast's own node numbering is level by level, a good
band order), ``UmfPack`` and ``SparseSYM`` with ``RCM`` (they order for themselves): each
combination once, then the fastest is repeated. Once a size's fastest took more than
``TRY_ALL_BELOW_S``, the next sizes run only that combination (at 115 260 rods the others
took 42 to 82 s against 7.7 s for ``BandSPD``/``Plain``; ``--all-opensees`` runs them all).

**Measures.** ``ours_s`` / ``opensees_s``: the best of ``--repeat`` runs (more runs, up to
``MAX_RUNS``, while their sum is below ``BUDGET_S``); ``speedup`` = opensees_s / ours_s;
``ours_statics_s``: the best of ours without ``model_from_arrays`` (Statics and solve, the
part that matches OpenSees's ``analyze``); ``rel_diff`` = max |δ_ours − δ_OpenSees| /
max |δ_OpenSees|; ``ours_method``: the
factorization vgtcore chose; ``peak_mem_mb``: ``resource.getrusage(RUSAGE_SELF).ru_maxrss``
of the fresh subprocess that ran ours at that size (the whole process: Python, NumPy, SciPy,
the arrays and the model), ``base_mem_mb`` the same after the imports, before the model;
``opensees_peak_mem_mb`` the same for the subprocess that ran every OpenSees trial of the
size; ``ours_exponent`` / ``opensees_exponent``: the slope of log(time) against log(rods), a
least-squares fit over all sizes (written on every row), ``ours_local_exponent`` the slope
from the previous size. Both workers run with BLAS limited
to ``--threads`` threads (default 1; OpenSees's reference LAPACK is single-threaded).
Writes results/benchmarks/statics_scaling.csv and prints the table. Run from the repository
root:

    python studies/benchmarks/statics_scaling.py [--sizes 6,1 12,3] [--repeat 3] [--threads 1]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
OUTPUT = ROOT / "results" / "benchmarks" / "statics_scaling.csv"
SIZES = [(6, 1), (12, 3), (20, 5), (28, 7), (40, 10), (60, 15)]
#: (system, numberer) combinations of OpenSees that are tried
OPENSEES = [("BandSPD", "Plain"), ("BandSPD", "RCM"), ("ProfileSPD", "Plain"),
            ("ProfileSPD", "RCM"), ("UmfPack", "RCM"), ("SparseSYM", "RCM")]
TRY_ALL_BELOW_S = 0.3
BUDGET_S, MAX_RUNS = 1.0, 200


def timed_runs(run, repeat: int, first=None) -> list:
    """Times of ``run()`` (which returns its own time): at least ``repeat``, more while their
    sum is below BUDGET_S. ``first`` is a time already measured."""
    times = [] if first is None else [first]
    while len(times) < repeat or (sum(times) < BUDGET_S and len(times) < MAX_RUNS):
        times.append(run())
    return times


def max_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0   # KiB on Linux


def case(bays: int, cells: int):
    from vgtexamples.models import mast_arrays, mast_supports_and_loads
    coords, rods = mast_arrays(bays, cells)
    fixed, loads = mast_supports_and_loads(coords, cells)
    return coords, rods, fixed, loads


# -- workers (each size in fresh subprocesses) -----------------------------------------------

def work_ours(bays: int, cells: int, repeat: int, out: Path) -> dict:
    from vgtcore import Statics, model_from_arrays
    from vgtexamples.models import AREA, E_STEEL
    base = max_rss_mb()
    coords, rods, fixed, loads = case(bays, cells)
    F = loads["L1"].ravel()
    result = {}

    statics_times = []

    def run() -> float:
        start = time.perf_counter()
        model = model_from_arrays(coords, rods, E=E_STEEL, A=AREA, fixed=fixed, loads=loads)
        built = time.perf_counter()
        statics = Statics(model)
        delta = statics.solve(F)
        end = time.perf_counter()
        statics_times.append(end - built)
        result.update(delta=delta, method=statics.method, dofs=int(statics.free.size))
        return end - start

    times = timed_runs(run, repeat)
    np.save(out.with_suffix(".npy"), result["delta"])
    return {"rods": int(len(rods)), "dofs": result["dofs"], "times": times,
            "statics_times": statics_times, "method": result["method"],
            "base_mem_mb": base, "peak_mem_mb": max_rss_mb()}


def work_opensees(bays: int, cells: int, repeat: int, out: Path, combos: list) -> dict:
    import openseespy.opensees as ops

    from vgtexamples.models import AREA, E_STEEL
    coords, rods, fixed, loads = case(bays, cells)
    F = loads["L1"]
    loaded = np.flatnonzero(np.any(F != 0, axis=1))
    pinned = np.flatnonzero(fixed.any(axis=1))

    def build(system: str, numberer: str):
        ops.wipe()
        ops.model("basic", "-ndm", 3, "-ndf", 3)
        for i, (x, y, z) in enumerate(coords.tolist()):
            ops.node(i + 1, x, y, z)
        for i in pinned.tolist():
            ops.fix(i + 1, *fixed[i].astype(int).tolist())
        ops.uniaxialMaterial("Elastic", 1, E_STEEL)
        for e, (a, b) in enumerate(rods.tolist()):
            ops.element("Truss", e + 1, a + 1, b + 1, AREA, 1)
        ops.timeSeries("Linear", 1)
        ops.pattern("Plain", 1, 1)
        for i in loaded.tolist():
            ops.load(i + 1, *F[i].tolist())
        ops.constraints("Plain")
        ops.numberer(numberer)
        ops.system(system)
        ops.algorithm("Linear")
        ops.integrator("LoadControl", 1.0)
        ops.analysis("Static")

    def run(system: str, numberer: str) -> float:
        build(system, numberer)
        start = time.perf_counter()
        status = ops.analyze(1)
        elapsed = time.perf_counter() - start
        if status != 0:
            raise RuntimeError(f"OpenSees {system}/{numberer}: analyze returned {status}")
        return elapsed

    trials = {f"{s}/{n}": run(s, n) for s, n in combos}
    best = min(trials, key=trials.get)
    times = timed_runs(lambda: run(*best.split("/")), repeat, first=trials[best])
    delta = np.array([ops.nodeDisp(i + 1) for i in range(len(coords))]).ravel()
    ops.wipe()
    np.save(out.with_suffix(".npy"), delta)
    return {"trials": trials, "best": best, "times": times, "peak_mem_mb": max_rss_mb()}


def worker(kind: str, bays: int, cells: int, repeat: int, threads: int, combos=None):
    """Run one worker in a fresh subprocess; returns its JSON and its displacements."""
    env = dict(os.environ, OPENBLAS_NUM_THREADS=str(threads), OMP_NUM_THREADS=str(threads),
               MKL_NUM_THREADS=str(threads))
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "result.json"
        cmd = [sys.executable, str(Path(__file__).resolve()), "--worker", kind, str(bays),
               str(cells), "--repeat", str(repeat), "--out", str(out)]
        if combos:
            cmd += ["--combos", *[f"{s}/{n}" for s, n in combos]]
        done = subprocess.run(cmd, env=env, cwd=ROOT, capture_output=True, text=True)
        if done.returncode != 0 or not out.exists():
            raise RuntimeError(f"{kind} worker at {bays}x{cells} failed:\n{done.stderr[-2000:]}")
        return json.loads(out.read_text()), np.load(out.with_suffix(".npy"))


# -- driver ----------------------------------------------------------------------------------

def growth_exponent(rods, seconds) -> float:
    """Least-squares slope of log(seconds) against log(rods)."""
    return float(np.polyfit(np.log(rods), np.log(seconds), 1)[0])


def benchmark(sizes, repeat: int, threads: int, all_opensees: bool = False):
    import pandas as pd
    rows, combos = [], list(OPENSEES)
    for bays, cells in sizes:
        ours, d_ours = worker("ours", bays, cells, repeat, threads)
        theirs, d_theirs = worker("opensees", bays, cells, repeat, threads, combos)
        ours_s, opensees_s = min(ours["times"]), min(theirs["times"])
        rows.append({
            "bays": bays, "cells": cells, "rods": ours["rods"], "dofs": ours["dofs"],
            "ours_s": ours_s, "ours_statics_s": min(ours["statics_times"]),
            "ours_runs": len(ours["times"]), "ours_method": ours["method"],
            "opensees_s": opensees_s, "opensees_system": theirs["best"],
            "opensees_runs": len(theirs["times"]),
            "opensees_trials": ";".join(f"{k}:{v:.4g}" for k, v in theirs["trials"].items()),
            "speedup": opensees_s / ours_s,
            "rel_diff": float(np.abs(d_ours - d_theirs).max() / np.abs(d_theirs).max()),
            "peak_mem_mb": ours["peak_mem_mb"], "base_mem_mb": ours["base_mem_mb"],
            "opensees_peak_mem_mb": theirs["peak_mem_mb"], "threads": threads})
        print(f"{bays:>3}x{cells:<2} {ours['rods']:>7} rods  ours {ours_s:.4g} s "
              f"({ours['method']})  OpenSees {opensees_s:.4g} s ({theirs['best']})  "
              f"speedup {rows[-1]['speedup']:.2f}  rel_diff {rows[-1]['rel_diff']:.1e}", flush=True)
        if min(theirs["trials"].values()) > TRY_ALL_BELOW_S and not all_opensees:
            combos = [tuple(theirs["best"].split("/"))]
    table = pd.DataFrame(rows)
    if len(table) > 1:
        table["ours_exponent"] = growth_exponent(table.rods, table.ours_s)
        table["opensees_exponent"] = growth_exponent(table.rods, table.opensees_s)
        slope = np.diff(np.log(table.ours_s)) / np.diff(np.log(table.rods))
        table["ours_local_exponent"] = np.concatenate([[np.nan], slope])
    return table


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sizes", nargs="+", default=[f"{b},{c}" for b, c in SIZES],
                        help="bays,cells pairs (default: %(default)s)")
    parser.add_argument("--repeat", type=int, default=3, help="timed runs at least (best kept)")
    parser.add_argument("--threads", type=int, default=1, help="BLAS threads of the workers")
    parser.add_argument("--all-opensees", action="store_true",
                        help="try every OpenSees system and numberer at every size (slow)")
    parser.add_argument("--output", type=Path, default=OUTPUT)
    parser.add_argument("--worker", nargs=3, metavar=("KIND", "BAYS", "CELLS"),
                        help=argparse.SUPPRESS)
    parser.add_argument("--out", type=Path, help=argparse.SUPPRESS)
    parser.add_argument("--combos", nargs="*", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.worker:
        kind, bays, cells = args.worker[0], int(args.worker[1]), int(args.worker[2])
        if kind == "ours":
            result = work_ours(bays, cells, args.repeat, args.out)
        else:
            combos = [tuple(c.split("/")) for c in args.combos]
            result = work_opensees(bays, cells, args.repeat, args.out, combos)
        args.out.write_text(json.dumps(result))
        return
    sizes = [tuple(int(v) for v in s.split(",")) for s in args.sizes]
    table = benchmark(sizes, args.repeat, args.threads, args.all_opensees)
    args.output.parent.mkdir(parents=True, exist_ok=True)
    table.to_csv(args.output, index=False, float_format="%.6g")
    import pandas as pd
    with pd.option_context("display.width", 200, "display.max_columns", None):
        print(table.drop(columns=["opensees_trials"]).to_string(index=False))
    if "ours_exponent" in table:
        print(f"growth exponent (time ∝ rods^p, log-log least squares): ours p = "
              f"{table.ours_exponent[0]:.2f}, OpenSees p = {table.opensees_exponent[0]:.2f}")
    print(f"wrote {args.output.relative_to(ROOT) if args.output.is_relative_to(ROOT) else args.output}")


if __name__ == "__main__":
    main()
