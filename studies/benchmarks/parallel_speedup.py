"""Parallel speedup of the paper_vgt campaign: precompute and search with n_jobs = 1 and 2.

Run from anywhere: ``python studies/benchmarks/parallel_speedup.py [--repeat 3]``; writes
``results/benchmarks/parallel_speedup.csv`` (phase, n_jobs, seconds, speedup, identical, ...).

The phases of ``vgt place studies/paper_vgt.toml``, driven through the placement API as
:func:`placement.campaign.run_campaign` drives them (joblib's loky backend, 2 workers):

* the 81 configurations are solved once (direct problem on the reduced model, not timed);
* ``precompute`` — :func:`placement.search.scenarios.build_scenarios`: Statics (eq 1) and the
  energy form (Φ, g, 2V, eqs 22-27) of every configuration, 93 candidate rods, 3 load sets;
* ``precompute_campaign`` — the campaign's own precompute (chunks of 8 configurations, each
  saved to the checkpoint folder as it arrives);
* ``search_ga`` — the campaign's checkpointed GA (:func:`placement.search.driver.run` with a
checkpoint, as a campaign runs it)
  at u = 12 with the study's settings: 3 starts of 100 × 250 (stall 60), in parallel over
  the starts;
* ``search_exhaustive`` — ``exhaustive`` at u = 3 (C(93, 3) = 129,766 sets) in blocks of
  16,384 sets, in parallel over the blocks (not a method of the study; the study's
  greedy+swap and random have no parallel part, and its ``bnb`` runs in parallel only from
  a second round on, which no u of the study reaches: none is timed);
* ``calibration_long`` / ``calibration_short`` — CPU-bound pure-Python tasks that need no
  data: 4 of ~0.1 s (the speedup the machine allows at that moment; it is shared with other
  jobs), and 8 of ~12 ms, the size and number of the precompute's tasks (what joblib and
  loky's fixed costs leave of it at that granularity).

Each time is the best of ``repeat`` runs (more, up to 20, while the runs of a phase sum to
under 2 s), n_jobs = 1 and 2 alternating, the loky workers warm (started by the first
parallel call of the script, timed as ``precompute_cold``: spawning two processes and
importing numpy, scipy and vgtcore in them). ``identical``: every
run gave the result of the first serial run, bit for bit (Φ, g, 2V arrays; links,
objective, evaluations and history of a search). BLAS runs on one thread per process
(``OPENBLAS_NUM_THREADS=1`` unless set): loky gives each of its workers one thread, and a
serial run with a threaded BLAS would measure OpenBLAS's threading of the 93 × 92 × 93
products of the energy form instead of the parallel campaign.

Memory: ``peak_mem_mb`` is this (parent) process's ``resource.getrusage(RUSAGE_SELF).ru_maxrss``
in MiB when the phase's runs are done — the high-water mark of the whole process (Python,
NumPy, SciPy, the study, the scenario set), cumulative over the phases before it, and the same
on the phase's two rows (its n_jobs = 1 and 2 runs alternate). The workers are not in it, nor
in ``RUSAGE_CHILDREN`` (that counts only children that have ended, and loky's stay alive):
``workers_peak_mem_mb`` (n_jobs = 2 rows) is the largest ``VmHWM`` in ``/proc/<pid>/status``
among the live loky workers, the same high-water mark per worker since it started.

Target (issue 6): ≥ 1.7× on 2 cores for the precompute.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")        # before numpy is imported (see the docstring)

import argparse
import itertools
import math
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd
from memory import peak_mem_mb

from placement import parallel
from placement.campaign.folder.outputs import Checkpoint, write_csv
from placement.campaign.phases import precompute as campaign_precompute
from placement.campaign.phases.configurations import solve_configurations
from placement.campaign.phases.searches import CAMPAIGN_OPTIONS, CHECKPOINT_EVERY, run_seed
from placement.campaign.runner import Progress
from placement.campaign.study.reader import load_study
from placement.search import Problem, WorstScenario, run, search
from placement.search.methods.ga import GAOptions, GeneticSearch
from placement.search.scenarios import TASKS_PER_WORKER, build_scenarios

ROOT = Path(__file__).resolve().parents[2]
STUDY = ROOT / "studies" / "paper_vgt.toml"
OUT = ROOT / "results" / "benchmarks" / "parallel_speedup.csv"
JOBS = 2
GA_U, EXHAUSTIVE_U, EXHAUSTIVE_BLOCK = 12, 3, 16_384
MORE_WHILE, MAX_RUNS = 2.0, 20          # more runs while a phase's sum is under 2 s
#: (tasks, iterations of each) of the calibration phases: 4 × ~0.1 s and 8 × ~12 ms
CALIBRATION = {"calibration_long": (4, 3_000_000), "calibration_short": (8, 400_000)}


def spin(n: int) -> int:
    """A CPU-bound pure-Python task (holds the GIL, needs no data)."""
    total = 0
    for i in range(n):
        total += i
    return total


def workers_peak_mem_mb() -> float:
    """The largest resident-memory high-water mark (``VmHWM``, MiB) among this process's live
    loky workers (Linux ``/proc``); NaN if there are none."""
    peaks = []
    for proc in Path("/proc").glob("[0-9]*"):
        try:
            cmdline = (proc / "cmdline").read_bytes()
            status = dict(line.split(":", 1) for line in (proc / "status").read_text().splitlines())
        except OSError:                                   # ended meanwhile
            continue
        if int(status["PPid"]) == os.getpid() and b"popen_loky_posix" in cmdline:
            peaks.append(int(status["VmHWM"].split()[0]) / 1024.0)       # kB
    return max(peaks, default=np.nan)


class Phase:
    """One timed phase: ``run(n_jobs)`` returns (result, tasks); ``same(a, b)`` compares."""

    def __init__(self, name: str, detail: str, run, same):
        self.name, self.detail, self.run, self.same = name, detail, run, same


def same_scenarios(a, b) -> bool:
    return all(np.array_equal(getattr(a, k), getattr(b, k)) for k in ("Phi", "g", "twoV"))


def same_search(a, b) -> bool:
    return (a.links == b.links and a.objective == b.objective
            and a.evaluations == b.evaluations and a.history.equals(b.history))


def phases(study, work: Path) -> list[Phase]:
    """The timed phases of the paper_vgt campaign (configurations solved here, untimed);
    checkpoint folders go under ``work``."""
    bar = Progress(quiet=True)
    configs = solve_configurations(study, Checkpoint(work / "configurations"), bar)
    model = study.model
    if any(ls.cases != {ls.name: 1.0} for ls in study.loads):
        raise AssertionError("the benchmark expects the study's load sets to be its load cases")
    confs = {n: model.with_coords(x) for n, x in zip(configs.names, configs.coords)}
    candidates = [model.rod_ids[i] for i in study.candidates]
    scenarios = build_scenarios(model, confs, candidates=candidates, n_jobs=1)
    M, L, c = scenarios.Phi.shape[0], scenarios.n_loads, scenarios.n_candidates
    runs = itertools.count()

    def fresh(name: str) -> Checkpoint:
        """An empty checkpoint folder per run (a filled one would be resumed from)."""
        return Checkpoint(work / f"{name}_{next(runs)}")

    def precompute(n_jobs):
        sc = build_scenarios(model, confs, candidates=candidates, n_jobs=n_jobs)
        return sc, min(M, TASKS_PER_WORKER * n_jobs)

    def precompute_campaign(n_jobs):
        sc = campaign_precompute.precompute(study, configs, fresh("precompute"), n_jobs, bar)
        return sc, math.ceil(M / campaign_precompute.CHUNK)

    ga_options = {k: v for k, v in study.options["ga"].items()
                  if k not in CAMPAIGN_OPTIONS}
    ga_problem = Problem(scenarios, GA_U, study.aggregate)

    def search_ga(n_jobs):
        r = run(GeneticSearch, ga_problem, GAOptions(**ga_options),
                seed=run_seed(study, "ga", GA_U), n_jobs=n_jobs, checkpoint=fresh("ga"),
                name=f"ga_u{GA_U}", every=CHECKPOINT_EVERY, callbacks=(WorstScenario(),))
        return r, ga_options["starts"]

    ex_problem = Problem(scenarios, EXHAUSTIVE_U, study.aggregate)

    def search_exhaustive(n_jobs):
        r = search(ex_problem, "exhaustive", n_jobs=n_jobs, block=EXHAUSTIVE_BLOCK)
        return r, r.info["blocks"]

    def calibration(tasks: int, n: int):
        return lambda n_jobs: (parallel.parallel_map(spin, [(n,)] * tasks, n_jobs=n_jobs), tasks)

    forms = f"{M} configurations × {L} load sets, {c} candidates"
    return [
        Phase("precompute", f"build_scenarios: {forms}", precompute, same_scenarios),
        Phase("precompute_campaign", f"campaign precompute, chunks of {campaign_precompute.CHUNK}, "
              f"checkpointed: {forms}", precompute_campaign, same_scenarios),
        Phase("search_ga", f"checkpointed GA u = {GA_U}: {ga_options['starts']} starts of "
              f"{ga_options['population']} × {ga_options['generations']}", search_ga,
              same_search),
        Phase("search_exhaustive", f"exhaustive u = {EXHAUSTIVE_U}, blocks of "
              f"{EXHAUSTIVE_BLOCK:,} sets", search_exhaustive, same_search),
    ] + [Phase(name, f"{tasks} pure-Python CPU tasks of {n:,} additions", calibration(tasks, n),
               lambda a, b: a == b) for name, (tasks, n) in CALIBRATION.items()]


def timed(phase: Phase, n_jobs: int):
    started = time.perf_counter()
    result, tasks = phase.run(n_jobs)
    return time.perf_counter() - started, result, tasks


def measure(phase: Phase, repeat: int) -> list[dict]:
    """Rows for n_jobs = 1 and JOBS: best of ``repeat`` (or more) alternating runs each."""
    seconds = {1: [], JOBS: []}
    reference, identical, tasks = None, {1: True, JOBS: True}, {}
    while len(seconds[1]) < repeat or (len(seconds[1]) < MAX_RUNS and
                                       sum(seconds[1]) + sum(seconds[JOBS]) < MORE_WHILE):
        for n_jobs in (1, JOBS):
            t, result, tasks[n_jobs] = timed(phase, n_jobs)
            seconds[n_jobs].append(t)
            if reference is None:
                reference = result
            identical[n_jobs] &= bool(phase.same(reference, result))
    serial = min(seconds[1])
    parent, workers = peak_mem_mb(), workers_peak_mem_mb()
    return [{"phase": phase.name, "n_jobs": n, "seconds": min(seconds[n]),
             "speedup": serial / min(seconds[n]), "identical": identical[n],
             "tasks": tasks[n], "runs": len(seconds[n]), "detail": phase.detail,
             "peak_mem_mb": parent, "workers_peak_mem_mb": workers if n == JOBS else np.nan}
            for n in (1, JOBS)]


def main(repeat: int = 3) -> pd.DataFrame:
    started = time.perf_counter()
    study = load_study(STUDY)
    rows = []
    with parallel.backend("loky"), tempfile.TemporaryDirectory() as work:
        todo = phases(study, Path(work))
        first = todo[0]
        cold, cold_result, cold_tasks = timed(first, JOBS)   # spawns the loky workers
        cold_memory = {"peak_mem_mb": peak_mem_mb(), "workers_peak_mem_mb": workers_peak_mem_mb()}
        for phase in todo:
            rows += measure(phase, repeat)
            print(f"{phase.name}: {rows[-1]['speedup']:.2f}x", flush=True)
        serial = rows[0]
        rows.insert(2, {"phase": f"{first.name}_cold", "n_jobs": JOBS, "seconds": cold,
                        "speedup": serial["seconds"] / cold, "runs": 1, "tasks": cold_tasks,
                        "identical": bool(first.same(first.run(1)[0], cold_result)),
                        "detail": "first parallel call: starts the 2 loky workers",
                        **cold_memory})
    frame = pd.DataFrame(rows)
    frame.insert(5, "blas_threads", os.environ["OPENBLAS_NUM_THREADS"])
    write_csv(OUT, frame)
    with pd.option_context("display.width", 200, "display.max_colwidth", 80):
        print(frame.to_string(index=False, float_format=lambda x: f"{x:.4g}"))
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores; wrote "
          f"{OUT.relative_to(ROOT)} in {time.perf_counter() - started:.0f} s")
    return frame


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3, help="runs per timing (default 3)")
    main(parser.parse_args().repeat)
