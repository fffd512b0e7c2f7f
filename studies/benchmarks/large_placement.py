"""Placement on a large generated truss: GA against greedy+swap and random search.

Run from anywhere: ``python studies/benchmarks/large_placement.py [--seeds 10]``; writes
``results/benchmarks/large_placement.csv`` (one row per method per seed).

Problem: the lattice mast of ``vgtexamples.models`` (one cell, 89 bays: 360 nodes, 1513 rods, base
pinned), every rod a candidate, u = 8 active links, worst-case energy objective (eqs 22-27)
over 10 configurations × 3 load sets:

* configurations: the mast is not a mechanism, so they are the smooth shape changes a VGT
  mast goes through — straight, bent (every node rotated about a horizontal axis through the
  base centre by an angle growing linearly with its height: 10-25° at the top, in six
  planes), twisted (the same about the vertical axis) and two combinations. Rods change
  direction, so K, Φ and g change from one configuration to the next;
* load sets: 1 kN lateral at the top in x, the same in y, and self-weight (gravity on the
  rods' density, recomputed in every configuration).

Methods, each seed 0..9: ``ga`` — the ``"ga"`` method with its defaults (one start,
exchange polish), replayed from its public pieces (:class:`~placement.search.methods.ga.GeneticSearch`
driven by :func:`~placement.search.driver.drive`, then
:func:`~placement.search.methods.local.exchange`) so that the polish sweeps appear in the history
(checked against ``search(problem, "ga")`` for the first seed); ``ga_noseeds`` — the same with
``seeds=0`` (no elimination seeds: the GA before them); ``ga_plain`` — with
``neighbours=0, bias=0, stall=40, seeds=0`` (the GA before neighbour moves and biased draws);
``random`` — the best of as many random placements as that GA seed evaluated;
``greedy+swap`` (deterministic, once).

Per method and seed: the final value, its gap to the best value any method found, and
``evaluations_to_best`` — the evaluation count at which the method's history first comes
within 1e-9 (relative) of that overall best (empty: never); also the best value within the
first 10,000 evaluations. Recorded too: the scenario set's memory and the peak resident
memory of the process (``ru_maxrss``).

Targets (issue 6): the overall best reached with ≤ 10,000 evaluations in ≥ 8 of 10 seeds;
the whole run under 10 minutes on 2 cores; peak memory under 4 GiB.
"""

from __future__ import annotations

import argparse
import resource
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd

from placement.campaign.folder.outputs import write_csv
from placement.search import Problem, search
from placement.search.driver import drive
from placement.search.methods.ga import GAOptions, GeneticSearch
from placement.search.methods.local import exchange
from placement.search.result import history_frame
from placement.search.scenarios import build_scenarios
from vgtcore.model import LoadCase
from vgtexamples.models import mast_model

ROOT = Path(__file__).resolve().parents[2]
OUT = ROOT / "results" / "benchmarks" / "large_placement.csv"
BAYS, CELLS, U = 89, 1, 8
REL_TOL = 1e-9
BUDGET = 10_000
PLAIN = dict(neighbours=0, bias=0.0, stall=40, seeds=0)  # the GA before neighbour moves
NO_SEEDS = dict(seeds=0)                                  # the GA before elimination seeds
#: configuration name -> shape changes applied in turn: ("bend", azimuth°, top angle°) or
#: ("twist", top angle°)
CONFIGURATIONS = {
    "straight": [],
    "bend_0_10": [("bend", 0, 10)],
    "bend_90_10": [("bend", 90, 10)],
    "bend_45_20": [("bend", 45, 20)],
    "bend_135_-15": [("bend", 135, -15)],
    "bend_200_25": [("bend", 200, 25)],
    "bend_300_15": [("bend", 300, 15)],
    "twist_30": [("twist", 30)],
    "twist_-20_bend_60_12": [("twist", -20), ("bend", 60, 12)],
    "bend_250_8_twist_15": [("bend", 250, 8), ("twist", 15)],
}


def rotate(coords: np.ndarray, centre: np.ndarray, axis: np.ndarray, angles: np.ndarray):
    """Rotate every node about ``axis`` (unit) through ``centre`` by its own angle (Rodrigues)."""
    v = coords - centre
    c, s = np.cos(angles)[:, None], np.sin(angles)[:, None]
    return centre + v * c + np.cross(axis, v) * s + np.outer(v @ axis, axis) * (1.0 - c)


def shaped(coords: np.ndarray, changes) -> np.ndarray:
    """The mast after the shape changes of one configuration (see the module docstring)."""
    height = coords[:, 2].max()
    centre = np.array([*(0.5 * (coords[:, :2].min(0) + coords[:, :2].max(0))), 0.0])
    out = coords
    for change in changes:
        if change[0] == "bend":
            azimuth, top = np.radians(change[1]), np.radians(change[2])
            axis = np.array([np.cos(azimuth), np.sin(azimuth), 0.0])
        else:
            top, axis = np.radians(change[1]), np.array([0.0, 0.0, 1.0])
        out = rotate(out, centre, axis, top * coords[:, 2] / height)
    return out


def mast_problem():
    """(model, configurations {name: coords}) of the benchmark."""
    base = mast_model(BAYS, CELLS)
    n = base.n_nodes
    top = np.flatnonzero(np.isclose(base.coords[:, 2], base.coords[:, 2].max()))
    forces = {}
    for d, name in ((0, "top_x"), (1, "top_y")):
        F = np.zeros((n, 3))
        F[top, d] = 1e3 / top.size
        forces[name] = F
    loads = (LoadCase("top_x", forces["top_x"]), LoadCase("top_y", forces["top_y"]),
             LoadCase("self_weight", np.zeros((n, 3)), np.array([0.0, 0.0, -9.81])))
    model = replace(base, loads=loads)
    return model, {name: shaped(model.coords, ch) for name, ch in CONFIGURATIONS.items()}


def first_reach(history: pd.DataFrame, target: float):
    """Evaluations at the first history row whose best is ≤ target (None: never)."""
    hit = np.flatnonzero(history["best"].to_numpy() <= target)
    return int(history["evaluations"].iloc[hit[0]]) if hit.size else None


def best_within(history: pd.DataFrame, budget: int) -> float:
    part = history.loc[history["evaluations"] <= budget, "best"]
    return float(part.min()) if len(part) else np.nan


def run_ga(problem: Problem, seed: int, method: str = "ga", **options) -> dict:
    """``search(problem, "ga", seed, **options)`` (one start), with the polish in the history."""
    t = time.perf_counter()
    state = drive(GeneticSearch(problem, GAOptions(**options)), np.random.SeedSequence(seed).spawn(1)[0])
    objective = problem.objective()
    objective.evaluations = state.evaluations
    best, value, rows = exchange(problem, objective, state.best, state.best_value,
                                 first_iteration=state.generation + 1)
    ga = state.history_frame().rename(columns={"generation": "iteration"})
    history = pd.concat([ga, history_frame(rows)], ignore_index=True)
    return {"method": method, "seed": seed, "value": value, "evaluations": objective.evaluations,
            "seconds": time.perf_counter() - t, "history": history,
            "ga_value": state.best_value, "generations": state.generation,
            "links": " ".join(sorted(problem.scenarios.candidates[i] for i in best))}


def from_result(r, seed) -> dict:
    return {"method": r.method, "seed": seed, "value": r.objective, "evaluations": r.evaluations,
            "seconds": r.seconds, "history": r.history, "links": " ".join(r.links)}


def main(seeds: int = 10) -> pd.DataFrame:
    started = time.perf_counter()
    model, configs = mast_problem()
    t = time.perf_counter()
    sc = build_scenarios(model, configs, objective="energy", n_jobs=2)
    precompute = time.perf_counter() - t
    problem = Problem(sc, U)
    print(f"mast {BAYS} bays × {CELLS} cell: {model.n_rods} rods; {sc.describe()}; "
          f"precompute {precompute:.1f} s")
    runs = [from_result(search(problem, "greedy+swap"), None)]
    for seed in range(seeds):
        ga = run_ga(problem, seed)
        if seed == 0:                                   # the replay is the library's "ga"
            ref = search(problem, "ga", seed=seed, n_jobs=1)
            if ref.objective != ga["value"] or ref.evaluations != ga["evaluations"]:
                raise AssertionError("the replayed GA differs from search(problem, 'ga')")
        unseeded = run_ga(problem, seed, "ga_noseeds", **NO_SEEDS)
        plain = run_ga(problem, seed, "ga_plain", **PLAIN)
        rand = from_result(search(problem, "random", seed=seed, samples=ga["evaluations"]), seed)
        runs += [ga, unseeded, plain, rand]
        print(f"seed {seed}: ga {ga['value']:.10f} ({ga['evaluations']:,} evaluations, "
              f"{ga['seconds']:.1f} s), without seeds {unseeded['value']:.10f} "
              f"({unseeded['evaluations']:,}), plain GA {plain['value']:.10f} "
              f"({plain['evaluations']:,}), random {rand['value']:.10f}")
    overall = min(r["value"] for r in runs)
    target = overall * (1.0 + REL_TOL)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024    # Linux: kB
    rows = []
    for r in runs:
        reach = first_reach(r["history"], target)
        at_budget = best_within(r["history"], BUDGET)
        rows.append({"method": r["method"], "seed": r["seed"], "value": r["value"],
                     "gap": (r["value"] - overall) / overall, "evaluations": r["evaluations"],
                     "evaluations_to_best": reach, "reached_within_budget":
                         reach is not None and reach <= BUDGET,
                     "best_within_budget": at_budget,
                     "gap_within_budget": (at_budget - overall) / overall,
                     "ga_value": r.get("ga_value", np.nan),
                     "generations": r.get("generations"), "seconds": r["seconds"],
                     "links": r["links"]})
    frame = pd.DataFrame(rows).astype({"seed": "Int64", "evaluations_to_best": "Int64",
                                       "generations": "Int64"})
    wall = time.perf_counter() - started
    for key, value in (("rods", model.n_rods), ("candidates", sc.n_candidates), ("u", U),
                       ("configurations", sc.n_configurations), ("load_sets", sc.n_loads),
                       ("scenario_set_bytes", sc.nbytes), ("scenario_set_memory", sc.memory),
                       ("precompute_seconds", precompute), ("peak_rss_bytes", peak),
                       ("overall_best", overall), ("wall_seconds", wall)):
        frame[key] = value
    write_csv(OUT, frame)
    summary(frame, overall, peak, sc.memory, wall, seeds)
    return frame


def summary(frame: pd.DataFrame, overall: float, peak: int, memory: str, wall: float,
            seeds: int) -> None:
    print(f"best value found by any method: {overall:.12f}")
    for method, part in frame.groupby("method", sort=False):
        reached = part["evaluations_to_best"].dropna()
        print(f"{method:12s} value median {part['value'].median():.10f} "
              f"(gap {part['gap'].median():.2e}), best {part['value'].min():.10f}; "
              f"reached the best in {len(reached)}/{len(part)}"
              + (f" (median {int(reached.median()):,} evaluations)" if len(reached) else "")
              + f"; gap within {BUDGET:,} evaluations: median "
              f"{part['gap_within_budget'].median():.2e}")
    ga = frame[frame["method"] == "ga"]
    n = int(ga["reached_within_budget"].sum())
    print(f"target: GA reaches the best with ≤ {BUDGET:,} evaluations in {n}/{seeds} seeds "
          f"(need 8) — {'met' if n >= 8 else 'NOT met'}")
    print(f"scenario set {memory}, peak memory {peak / 2**30:.2f} GiB (limit 4 GiB), "
          f"wall time {wall:.0f} s (limit 600 s); wrote {OUT.relative_to(ROOT)}")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10, help="seeds 0..N-1 (default 10)")
    main(parser.parse_args().seeds)
