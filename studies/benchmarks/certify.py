"""Proven optima: how fast branch-and-bound certifies, and what gap it reaches when it cannot.

Run from the repository root: ``python studies/benchmarks/certify.py [--time-limit 600]
[--u 1-12] [--skip-mast] [--n-jobs 2]``; writes ``results/benchmarks/certify.csv`` (one row
per case, u and method).

Three cases, the worst-case energy objective (eqs 22-27) throughout:

* ``vgt4`` — ``studies/models/vgt4.toml``, u = 4 of its 93 rods of kind "rod", the 12
  configurations × 3 load sets of ``tests/search/test_search.py`` (``vgtexamples.models``). The
  reference is today's branch-and-bound *before* the bounds of ``docs/bounds.md``: the
  module ``placement/search/methods/bnb.py`` of commit ``BASE`` below, read with ``git
  show`` and run through the same driver in the same process (its pool bound over ranked
  candidates, depth first). Against it: the ``bnb`` method with its defaults, and with
  ``block_options=1`` (every rod pooled: the old bound inside the new tree, same nodes).
  Each is timed ``--repeat`` times (the best time counts) and ``exhaustive`` confirms the
  optimum once; ``speedup`` is the reference's best time over the row's best time.
* ``paper_vgt`` — ``studies/paper_vgt.toml``: its 81 configurations (the direct problem on
  the reduced model) × 3 load sets, u = 1..12 of 93; ``bnb`` per u with ``time_limit``
  seconds of exploration (``--time-limit``, 600 by default), ``n_jobs`` workers.
* ``mast`` — the 1,513-rod lattice mast of ``large_placement.py``, u = 8, 10 configurations
  × 3 load sets: ``ga`` (seed 0, the defaults) for the best known value, then ``bnb`` with
  the same time limit (depth first: ``order="best"`` keeps every open node, 5.8 GB here,
  for the same bound); the gap is taken to the best value either found.

Per row: ``value`` (the objective of the set returned), ``lower_bound`` (the method's proven
bound: its value when certified, else the least bound over its open nodes; for ``ga`` the
problem's root bound), ``gap`` = (best known − lower bound) / best known, ``certified``
(gap ≤ 1e-9), ``nodes``, ``leaves``, ``seconds`` (the search, setup included: the block
tables, the ranking and the factorization of the pool; the time limit counts them too),
``root_bound``, ``links``,
``peak_mem_mb`` (``ru_maxrss`` of this process so far).

Targets (issue 16): vgt4 u = 4 certified ≥ 10× faster than today's bnb; paper_vgt proven
optimum (gap ≤ 1e-9) for every u = 1..12, each in under 10 minutes on 2 cores; the mast's gap
≤ 1 % in 10 minutes.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
import types
from pathlib import Path

import numpy as np
import pandas as pd
from memory import peak_mem_mb

from placement.campaign.folder.outputs import write_csv
from placement.campaign.phases.configurations import solve_configurations
from placement.campaign.phases.precompute import precompute
from placement.campaign.runner import Progress
from placement.campaign.study.reader import load_study
from placement.search import Problem, build_scenarios, search
from placement.search.driver import run
from placement.search.lower_bounds import relative_gap, root_bound
from vgtexamples.models import vgt4_configurations

ROOT = Path(__file__).resolve().parents[2]
OUT = ROOT / "results" / "benchmarks" / "certify.csv"
#: the commit whose bnb is "today's": the last one before the bounds of docs/bounds.md
BASE = "1cb2b35a16365ac7f09b97f80d3ccce957ab8e95"
CERTIFIED = 1e-9


def todays_bnb():
    """The BranchAndBound class of ``BASE`` (git show), loaded as a module of its own."""
    source = subprocess.run(["git", "-C", str(ROOT), "show",
                             f"{BASE}:placement/search/methods/bnb.py"],
                            capture_output=True, text=True, check=True).stdout
    module = types.ModuleType("bnb_before_issue16")
    sys.modules[module.__name__] = module
    exec(compile(source, f"{BASE[:7]}:bnb.py", "exec"), module.__dict__)
    return module.BranchAndBound


def row(case: str, problem: Problem, method: str, r, best: float, seconds: float,
        bound=None) -> dict:
    bound = r.lower_bound if bound is None else bound
    gap = relative_gap(best, bound)
    return {"case": case, "u": problem.u, "method": method, "value": r.objective,
            "lower_bound": bound, "gap": gap, "certified": gap <= CERTIFIED,
            "nodes": r.info.get("nodes", np.nan), "leaves": r.info.get("leaves", np.nan),
            "seconds": seconds, "root_bound": r.info.get("root_bound", np.nan),
            "links": " ".join(r.links), "peak_mem_mb": peak_mem_mb()}


def timed(func, repeat: int):
    """(the last result, the best wall time) of ``repeat`` calls."""
    best, out = np.inf, None
    for _ in range(repeat):
        t = time.perf_counter()
        out = func()
        best = min(best, time.perf_counter() - t)
    return out, best


def vgt4_rows(repeat: int) -> list[dict]:
    full, configs = vgt4_configurations()
    problem = Problem(build_scenarios(full, configs, objective="energy", n_jobs=1), 4)
    optimum = search(problem, "exhaustive", n_jobs=2).objective
    old_class = todays_bnb()
    old, t_old = timed(lambda: run(old_class, problem, n_jobs=1), repeat)
    rows = [dict(row("vgt4", problem, "bnb_before", old, optimum, t_old, bound=old.objective),
                 speedup=1.0)]
    for method, options in (("bnb", {}), ("bnb_pooled", {"block_options": 1})):
        r, t = timed(lambda: search(problem, "bnb", n_jobs=1, **options), repeat)
        if abs(r.objective - optimum) > 1e-12 or abs(old.objective - optimum) > 1e-12:
            raise AssertionError(f"{method} {r.objective!r} is not the optimum {optimum!r}")
        rows.append(dict(row("vgt4", problem, method, r, optimum, t), speedup=t_old / t))
        print(f"vgt4 u=4 {method:11s} {t:.3f} s ({t_old / t:.1f}x today's {t_old:.2f} s), "
              f"{r.info['nodes']:,} nodes")
    return rows


def paper_vgt_rows(us, time_limit: float, n_jobs: int) -> list[dict]:
    study = load_study(ROOT / "studies" / "paper_vgt.toml")
    scenarios = precompute(study, solve_configurations(study, _NoCheckpoint(), Progress(quiet=True)),
                           _NoCheckpoint(), n_jobs, Progress(quiet=True))
    rows = []
    for u in us:
        problem = Problem(scenarios, u, study.aggregate)
        t = time.perf_counter()
        r = search(problem, "bnb", n_jobs=n_jobs, time_limit=time_limit)
        seconds = time.perf_counter() - t
        rows.append(row("paper_vgt", problem, "bnb", r, r.objective, seconds))
        print(f"paper_vgt u={u:2d}: {r.objective:.12f}, gap {r.gap:.2g}, "
              f"{r.info['nodes']:,} nodes, {seconds:.1f} s — {r.message}")
    return rows


def mast_rows(time_limit: float, n_jobs: int) -> list[dict]:
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from large_placement import U, mast_problem
    model, configs = mast_problem()
    problem = Problem(build_scenarios(model, configs, objective="energy", n_jobs=n_jobs), U)
    t = time.perf_counter()
    ga = search(problem, "ga", seed=0, n_jobs=1)
    t_ga = time.perf_counter() - t
    t = time.perf_counter()
    bnb = search(problem, "bnb", n_jobs=n_jobs, time_limit=time_limit)
    t_bnb = time.perf_counter() - t
    best = min(ga.objective, bnb.objective)
    rows = [row("mast", problem, "ga", ga, best, t_ga, bound=root_bound(problem)),
            row("mast", problem, "bnb", bnb, best, t_bnb)]
    print(f"mast u={U}: ga {ga.objective:.12f}, bnb {bnb.objective:.12f}, bound "
          f"{bnb.lower_bound:.3g}, gap {rows[-1]['gap']:.3g} after {t_bnb:.0f} s — {bnb.message}")
    return rows


class _NoCheckpoint:
    """A checkpoint that keeps nothing (the phases run from scratch)."""

    def has(self, *args):
        return False

    def save_npz(self, *args, **kwargs):
        pass

    def save_json(self, *args, **kwargs):
        pass



def main(time_limit: float, us, skip_mast: bool, n_jobs: int, repeat: int) -> pd.DataFrame:
    started = time.perf_counter()
    rows = vgt4_rows(repeat) + paper_vgt_rows(us, time_limit, n_jobs)
    if not skip_mast:
        rows += mast_rows(time_limit, n_jobs)
    frame = pd.DataFrame(rows)
    frame["time_limit"] = time_limit
    frame["n_jobs"] = n_jobs
    write_csv(OUT, frame)
    print(f"peak memory {frame['peak_mem_mb'].max():.0f} MiB; wrote {OUT.relative_to(ROOT)} "
          f"in {time.perf_counter() - started:.0f} s")
    return frame


def _range(text: str) -> list[int]:
    lo, _, hi = text.partition("-")
    return list(range(int(lo), int(hi or lo) + 1))


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--time-limit", type=float, default=600.0,
                        help="seconds of branch-and-bound per u (default 600)")
    parser.add_argument("--u", type=_range, default=_range("1-12"), help="paper_vgt u range")
    parser.add_argument("--skip-mast", action="store_true", help="leave out the 1,513-rod mast")
    parser.add_argument("--n-jobs", type=int, default=2, help="workers (default 2)")
    parser.add_argument("--repeat", type=int, default=3, help="timings of the vgt4 rows")
    args = parser.parse_args()
    main(args.time_limit, args.u, args.skip_mast, args.n_jobs, args.repeat)
