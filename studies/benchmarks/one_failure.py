"""One-failure evaluation: Schur-complement downdates against refactoring every smaller set.

    python studies/benchmarks/one_failure.py [--placements 4000] [--repeat 3]

On the four-component VGT (twelve configurations × three loads, 93 candidates) and on the
12-bay mast with its random fabrication set (``studies/models/mast12.toml``), a batch of
random placements is scored three ways in one run: intact (the reference), under
``robust = "one-failure"`` with the downdate of ``placement.search.objective.failures``, and the same
with every placement forced onto the fallback that factors its u smaller blocks. Writes
``results/benchmarks/one_failure.csv`` with the best of ``--repeat`` times and the ratios
``downdate_over_intact`` and ``refactor_over_downdate``, and the largest difference of the
two robust values (they must agree to round-off).
"""

from __future__ import annotations

import argparse
import importlib
import time
from pathlib import Path

import numpy as np
import pandas as pd
from threadpoolctl import threadpool_limits

from placement.campaign.folder.outputs import write_csv
from placement.search import Problem, build_scenarios
from vgtcore import load_model
from vgtexamples.models import vgt4_configurations

ROOT = Path(__file__).resolve().parents[2]
OUT = ROOT / "results" / "benchmarks" / "one_failure.csv"
objective_module = importlib.import_module("placement.search.objective.batched")


def best_time(call, repeat: int):
    times, value = [], None
    for _ in range(repeat):
        start = time.perf_counter()
        value = call()
        times.append(time.perf_counter() - start)
    return min(times), value


def cases():
    full, confs = vgt4_configurations()
    yield "vgt4", build_scenarios(full, confs, n_jobs=1)
    mast = load_model(ROOT / "studies" / "models" / "mast12.toml")
    yield "mast12", build_scenarios(mast, loads=["tip", "sun", "fabrication"], n_jobs=1)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--placements", type=int, default=4000)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    rows = []
    with threadpool_limits(limits=1, user_api="blas"):
        for name, sc in cases():
            rng = np.random.default_rng(0)
            for u in (4, 8):
                X = np.sort(np.argsort(rng.random((args.placements, sc.n_candidates)), 1)[:, :u], 1)
                intact = Problem(sc, u).objective()
                robust = Problem(sc, u, robust="one-failure").objective()
                t0, _ = best_time(lambda: intact(X), args.repeat)
                t1, fast = best_time(lambda: robust(X), args.repeat)
                saved = objective_module.DOWNDATE_TOL
                objective_module.DOWNDATE_TOL = 2.0          # every block onto the fallback
                try:
                    t2, slow = best_time(lambda: robust(X), args.repeat)
                finally:
                    objective_module.DOWNDATE_TOL = saved
                rows.append({"model": name, "u": u, "placements": len(X),
                             "configurations": sc.n_configurations, "load_sets": sc.n_loads,
                             "load_columns": sc.n_columns, "intact_s": t0, "downdate_s": t1,
                             "refactor_s": t2, "downdate_over_intact": t1 / t0,
                             "refactor_over_downdate": t2 / t1,
                             "max_abs_diff": float(np.abs(fast - slow).max())})
                print(rows[-1])
    write_csv(OUT, pd.DataFrame(rows))
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
