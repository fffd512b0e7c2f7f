"""Lazy against dense scenario sets on the 1,513-rod mast: memory, time, same answer.

Run from anywhere: ``python studies/benchmarks/lazy_scenarios.py``; writes
``results/benchmarks/lazy_scenarios.csv`` (one row per run).

Problem: the mast of ``large_placement.py`` (1,513 rods, every one a candidate, u = 8, the
same three load sets), with M configurations bent about M azimuths spread over the circle
(top angle 5° to 25°, :func:`configurations`), worst-case energy objective (eqs 22-27).
The dense Φ is M · 1513² doubles: 183 MB at M = 10, 2.2 GB at M = 120.

Runs, each in a fresh subprocess (so that its peak memory is its own): ``dense`` and
``lazy`` at M = 10 and 40; ``auto`` at M = 120 with the free memory the scenario code sees
set to ``AUTO_FREE`` (4 GiB: as on a machine with that much free; the dense set would take
more than half of it, so it turns lazy by itself and says so — the note is recorded — and
its block cache gets a quarter of it, 1 GiB: 23 of the 48 blocks of Φ, so the search
evicts). Each run builds the scenario set (``precompute_s``) and runs ``search(problem,
"ga", seed=0)`` with the defaults (``search_s``, its value and evaluation count); ``blocks``
is the number of column blocks (32 candidates × M configurations each) the lazy cache
computed during the search; ``peak_rss_mb`` the process's ``ru_maxrss``. ``same_as_dense``:
the GA's value within 1e-12 and the same evaluation count as the dense run at that M (M =
120: the lazy run is compared with nothing, there is no dense run to compare with at that
size).
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pandas as pd

from placement.campaign.folder.outputs import write_csv

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
OUT = ROOT / "results" / "benchmarks" / "lazy_scenarios.csv"
U = 8
AUTO_FREE = 4 * 2**30
RUNS = [("dense", 10), ("lazy", 10), ("dense", 40), ("lazy", 40), ("auto", 120)]


def configurations(coords: np.ndarray, M: int) -> dict:
    """M bent shapes of the mast: azimuth 360°·k/M, top angle 5° + 20°·(k mod 5)/4."""
    sys.path.insert(0, str(HERE))
    from large_placement import shaped
    return {f"bend_{k}": shaped(coords, [("bend", 360.0 * k / M, 5.0 + 5.0 * (k % 5))])
            for k in range(M)}


def one_run(storage: str, M: int) -> dict:
    """Build and search once (in this process); the row of the CSV."""
    sys.path.insert(0, str(HERE))
    from large_placement import mast_problem

    from placement.search import Problem, lazy, scenarios, search
    from placement.search.scenarios import ScenarioStorageWarning, build_scenarios

    model, _ = mast_problem()
    confs = configurations(model.coords, M)
    if storage == "auto":
        scenarios.available_memory = lazy.available_memory = lambda: AUTO_FREE
    t = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", ScenarioStorageWarning)
        sc = build_scenarios(model, confs, objective="energy", n_jobs=2, storage=storage)
    precompute = time.perf_counter() - t
    t = time.perf_counter()
    result = search(Problem(sc, U), "ga", seed=0, n_jobs=1)
    return {"storage": storage, "configurations": M, "candidates": sc.n_candidates,
            "lazy": sc.lazy, "dense_bytes": 8 * M * sc.n_candidates ** 2,
            "precompute_s": precompute, "search_s": time.perf_counter() - t,
            "value": result.objective, "evaluations": result.evaluations,
            "blocks": sc.Phi.blocks_computed if sc.lazy else None,
            "cache_slots": sc.Phi.slots if sc.lazy else None,
            "note": " ".join(str(w.message) for w in caught),
            "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0}


def main() -> pd.DataFrame:
    rows = []
    for storage, M in RUNS:
        out = subprocess.run([sys.executable, __file__, "--one", storage, str(M)],
                             capture_output=True, text=True, check=True, cwd=ROOT)
        row = json.loads(out.stdout.strip().splitlines()[-1])
        rows.append(row)
        print(f"{storage:5s} M = {M:3d}: precompute {row['precompute_s']:.1f} s, GA "
              f"{row['search_s']:.1f} s, value {row['value']:.12f}, peak "
              f"{row['peak_rss_mb']:.0f} MiB" + (f"; {row['note']}" if row["note"] else ""))
    frame = pd.DataFrame(rows)
    dense = frame[frame["storage"] == "dense"].set_index("configurations")
    frame["same_as_dense"] = [
        (M in dense.index and abs(v - dense.loc[M, "value"]) <= 1e-12
         and e == dense.loc[M, "evaluations"]) if s != "dense" else None
        for s, M, v, e in zip(frame["storage"], frame["configurations"], frame["value"],
                              frame["evaluations"])]
    for M in sorted(set(dense.index)):
        lz = frame[(frame["storage"] == "lazy") & (frame["configurations"] == M)].iloc[0]
        print(f"M = {M}: lazy/dense memory {lz['peak_rss_mb'] / dense.loc[M, 'peak_rss_mb']:.2f}, "
              f"precompute time {lz['precompute_s'] / dense.loc[M, 'precompute_s']:.2f}, GA time "
              f"{lz['search_s'] / dense.loc[M, 'search_s']:.2f}, same answer: {lz['same_as_dense']}")
    write_csv(OUT, frame)
    print(f"wrote {OUT.relative_to(ROOT)}")
    return frame


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--one", nargs=2, metavar=("STORAGE", "M"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.one:
        print(json.dumps(one_run(args.one[0], int(args.one[1]))))
    else:
        main()
