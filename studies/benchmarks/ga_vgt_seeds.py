"""Does the GA find the certified optimum of the four-component VGT, seed after seed?

Run from anywhere: ``python studies/benchmarks/ga_vgt_seeds.py [--seeds 20]``; writes
``results/benchmarks/ga_vgt_seeds.csv``.

Problem: ``studies/models/vgt4.toml``, u = 4 active links among its 93 rods of kind "rod",
worst-case energy objective (eqs 22-27) over 12 configurations × 3 load sets (tip_down,
tip_side, self_weight). The configurations are those of ``tests/search/test_search.py`` and
``objective_throughput.py``: the direct position problem on ``vgt4_reduced.toml`` (nominal,
each actuator at its min and max stroke, all at min, two mixed settings), the full model
placed from each.

* ``exhaustive`` evaluates all C(93, 4) = 2,919,735 placements; ``bnb`` certifies the same
  optimum by branch-and-bound (nodes, evaluations and time recorded);
* ``ga`` with the library defaults (:class:`placement.search.methods.ga.GAOptions`, one start, exchange
  polish), seeds 0..19: found (|value − optimum| ≤ 1e-12 relative), evaluations (the
  single-link profile, generations, neighbour descents and polish), value, seconds;
* ``ga_plain``: the GA as it was before neighbour moves (``neighbours=0, bias=0, seeds=0,
  stall=40``, otherwise the same), for comparison.

``peak_mem_mb``, every row: the process's ``resource.getrusage(RUSAGE_SELF).ru_maxrss`` in MiB
when that row's search is done — the high-water mark of the whole process (Python, NumPy,
SciPy, the scenario set), cumulative over the rows before it; the exhaustive search's
``n_jobs=2`` workers are not counted.

Target (issue 4): the GA finds the optimum in ≥ 18 of 20 seeds with < 1 % of C(93, 4)
evaluations.
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numpy as np
import pandas as pd
from memory import peak_mem_mb

from placement.campaign.folder.outputs import write_csv
from placement.search import Problem, search
from placement.search.scenarios import build_scenarios
from vgtexamples.models import vgt4_configurations

ROOT = Path(__file__).resolve().parents[2]
OUT = ROOT / "results" / "benchmarks" / "ga_vgt_seeds.csv"
U = 4
REL_TOL = 1e-12
PLAIN = dict(neighbours=0, bias=0.0, stall=40, seeds=0)  # the GA before neighbour moves


def exact_rows(problem: Problem) -> tuple[list[dict], float]:
    """Rows of exhaustive and bnb, and the optimum (they must agree)."""
    rows = []
    for method, kw in (("exhaustive", {"n_jobs": 2}), ("bnb", {})):
        r = search(problem, method, **kw)
        rows.append({"method": method, "seed": np.nan, "value": r.objective,
                     "evaluations": r.evaluations, "nodes": r.info.get("nodes", np.nan),
                     "seconds": r.seconds, "links": " ".join(r.links),
                     "peak_mem_mb": peak_mem_mb()})
        print(f"{method:10s} β = {r.objective:.15f}  {' '.join(r.links)}  "
              f"{r.evaluations:,} evaluations"
              + (f", {r.info['nodes']:,} nodes" if "nodes" in r.info else "")
              + f", {r.seconds:.1f} s")
    ex, bb = rows
    if ex["links"] != bb["links"] or abs(ex["value"] - bb["value"]) > REL_TOL * ex["value"]:
        raise AssertionError(f"bnb {bb['value']!r} does not certify the exhaustive {ex['value']!r}")
    return rows, ex["value"]


def ga_rows(problem: Problem, optimum: float, seeds: int, method: str, options: dict):
    rows = []
    for seed in range(seeds):
        r = search(problem, "ga", seed=seed, n_jobs=1, **options)
        diff = abs(r.objective - optimum)
        rows.append({"method": method, "seed": seed, "value": r.objective,
                     "evaluations": r.evaluations, "seconds": r.seconds,
                     "found": diff <= REL_TOL * abs(optimum), "abs_diff": diff,
                     "generations": r.info["generations"][0], "stop": r.info["stop"][0],
                     "links": " ".join(r.links), "peak_mem_mb": peak_mem_mb()})
    return rows


def main(seeds: int = 20) -> pd.DataFrame:
    started = time.perf_counter()
    full, models = vgt4_configurations()
    sc = build_scenarios(full, models, objective="energy")
    problem = Problem(sc, U)
    total = math.comb(sc.n_candidates, U)
    print(f"{sc.describe()}; u = {U}, C({sc.n_candidates}, {U}) = {total:,}")
    rows, optimum = exact_rows(problem)
    rows += ga_rows(problem, optimum, seeds, "ga", {})
    rows += ga_rows(problem, optimum, seeds, "ga_plain", PLAIN)
    frame = pd.DataFrame(rows).astype({"seed": "Int64", "nodes": "Int64"})
    frame["percent_of_combinations"] = 100.0 * frame["evaluations"] / total
    frame.insert(1, "configurations", sc.n_configurations)
    frame.insert(2, "load_sets", sc.n_loads)
    frame.insert(3, "candidates", sc.n_candidates)
    frame.insert(4, "u", U)
    write_csv(OUT, frame)
    for method in ("ga", "ga_plain"):
        part = frame[frame["method"] == method]
        median = float(part["evaluations"].median())
        label = "GA" if method == "ga" else "plain GA (neighbours=0, bias=0, stall=40, seeds=0)"
        print(f"{label} found the optimum in {int(part['found'].sum())}/{len(part)} seeds, "
              f"median evaluations {median:,.0f} ({100 * median / total:.2f} % of "
              f"C({sc.n_candidates},{U})), at most {int(part['evaluations'].max()):,}")
    print(f"peak memory {frame['peak_mem_mb'].max():.0f} MiB; "
          f"wrote {OUT.relative_to(ROOT)} in {time.perf_counter() - started:.0f} s")
    return frame


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20, help="GA seeds 0..N-1 (default 20)")
    main(parser.parse_args().seeds)
