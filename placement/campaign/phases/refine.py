"""Refinement: the configurations between the samples that make the best placement worse.

A placement's objective is its worst case over the sampled configurations, but between the
samples its value can be worse than at any of them. The value at a configuration is the one
the search minimizes, with everything the study asks for — the measure (β or the residual),
pooled random load sets, force and stroke limits, the worst single link failure under
``robust = "one-failure"`` — evaluated there by the search's own objective
(:mod:`placement.campaign.phases.workspace`): refinement maximizes what the search minimizes,
and its check evaluates the same. With ``refine = { rounds, starts, tol }`` (or
``vgt place --refine``) a campaign looks there, after its search phase, in rounds — a
cutting-plane loop over configurations:

1. the best placement S_u at every u (best over the methods, objective v_u on the current
   scenario set) is evaluated on a probe sample of the box (a scrambled Sobol' sample of
   :meth:`~placement.campaign.study.types.RefineOptions.probe_points` points, seed stream
   ``SeedSequence([seed, 2, r])``, a new one each round r), then ``starts`` local
   maximizations of the value over the continuous actuator box
   (:func:`placement.campaign.phases.workspace.maximize`) start from its ``starts`` worst points
   among the configurations of the set and the probe's: from there, of that point's worst
   piece (its worst load set l, and under one-failure its worst lost link k);
2. every point found with a value ``> v_u + tol`` is a configuration to add (one of
   a cluster closer than :data:`SAME_POINT` in unit coordinates); none at any u ends the
   refinement (*converged*);
3. the configurations are added to the scenario set (their forms computed as in the
   precompute), and at every u whose best placement is now worse than ``v_u + tol`` every
   method of the study is run again on the enlarged set; at the other u the results stand
   (their placement is still within ``tol`` of its old value, which no placement can beat on
   a larger set) and are only judged on the new scenarios.

Then a final check: the sampled choice (the best placement at u before refinement) and the
refined one are evaluated on an independent, denser sample of the box — a scrambled Sobol'
sample of :meth:`~placement.campaign.study.types.RefineOptions.check_points` points with its own
seed stream (``SeedSequence([seed, 1])``, the design's seed being ``seed``) — which passes
when it finds nothing worse than the refined objective by more than ``tol``.

Everything is checkpointed per round (``refine_r<r>.json`` / ``.npz``, the precompute chunks
and the search runs of the round, tagged ``_r<r>``) and ``refine_check.json``, so that
``--resume`` ends with the same numbers. The record (:class:`Refinement`) gives the tables and
the summary: per u the rounds, the configurations added (as actuator settings), the value
before and after, the check, and the cost (direct solves, evaluations, seconds).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from placement import parallel
from placement.campaign.folder.outputs import plain
from placement.campaign.phases.configurations import SOLVED, SolvedConfigurations, typed
from placement.campaign.phases.precompute import joined, precompute
from placement.campaign.phases.searches import reevaluated, run_searches
from placement.campaign.phases.workspace import (
    INTACT,
    evaluate_points,
    maximize,
    per_load,
    value_pieces,
)
from placement.campaign.study.designs import chain, unit_design
from placement.campaign.study.types import Study
from placement.search import Problem, ScenarioSet, SearchResult

#: found points closer than this (unit coordinates, max-norm) are one configuration
SAME_POINT = 1e-3
#: points of the final check per task (a chain warm-started point to point; fixed, so that
#: the answers do not depend on n_jobs)
CHECK_CHUNK = 32
#: the seed streams of the final check and of the probes (with the round)
CHECK_STREAM, PROBE_STREAM = 1, 2


@dataclass
class Refinement:
    """What a refinement did: per round the maximizations, the configurations added and the
    u re-run; the sampled and refined placement per u; the final check; the costs."""

    study: Study
    sampled: dict                    # u -> the best result on the sampled configurations
    rounds: list = field(default_factory=list)
    converged: bool = False
    final: dict = field(default_factory=dict)    # u -> the best result at the end
    sampled_final: dict = field(default_factory=dict)  # u -> sampled choice on the final set
    check: dict = field(default_factory=dict)


def refine(study: Study, configs: SolvedConfigurations, scenarios: ScenarioSet,
           results: list[SearchResult], ckpt, n_jobs, bar):
    """Rounds of maximization and re-placement, then the final check (module docstring).

    Returns (configurations, scenario set, results, :class:`Refinement`), the first three
    with the added configurations in.
    """
    opts = study.refine
    record = Refinement(study, sampled=_best(results))
    for r in range(1, opts.rounds + 1):
        best = _best(results)
        found = _round(study, configs, scenarios, best, r, ckpt, n_jobs, bar)
        record.rounds.append(found)
        if not found["added"]:
            record.converged = True
            break
        started = time.perf_counter()
        added = _added_configurations(study, configs, found, ckpt, r)
        extra = precompute(study, added, ckpt, n_jobs, bar, tag=f"_r{r}",
                           storage="lazy" if scenarios.lazy else "dense")
        configs = _extended(configs, added)
        scenarios = joined(study, scenarios, extra, configs.coords)
        found["precompute_seconds"] = time.perf_counter() - started
        results, found["rerun"] = _replace(study, scenarios, results, best, r, ckpt, n_jobs, bar)
    record.final = _best(results)
    record.sampled_final = {u: reevaluated(study, res, scenarios).objective
                            for u, res in record.sampled.items()}
    record.check = _check(study, configs, scenarios, record, ckpt, n_jobs, bar)
    return configs, scenarios, results, record


def _best(results: list[SearchResult]) -> dict:
    """u -> the best search result at u (the first in study order on ties)."""
    out = {}
    for r in results:
        if r.method != "reference" and (r.u not in out or r.objective < out[r.u].objective):
            out[r.u] = r
    return out


def _starts(study: Study, configs: SolvedConfigurations, scenarios: ScenarioSet,
            result: SearchResult, probe: dict | None, k: int) -> list[dict]:
    """The starts of a result's maximizations: the ``starts`` worst among the configurations
    of the set and the points of the round's probe sample, by the value the search minimizes
    (:func:`~placement.campaign.phases.workspace.value_pieces`), each with its worst piece
    (load set and lost link), worst first (configurations before probe points on ties)."""
    box = study.configurations.box
    objective = Problem(scenarios, result.u, study.aggregate, robust=study.robust,
                        measure=study.measure).objective()
    value, beta, lost = per_load(*value_pieces(objective, result.positions), study.robust)
    unit = study.model.units.length
    lengths = configs.solved[[f"length_{a}_{unit}" for a in box.actuators]].to_numpy(float)
    pool = [(value[m].max(), 0, m) for m in range(len(value))]
    if probe is not None:
        pool += [(b.max(), 1, p) for p, (b, ok) in enumerate(zip(probe["value"][:, k],
                                                                probe["usable"])) if ok]
    pool.sort(key=lambda item: (-item[0], item[1], item[2]))
    out = []
    for v, source, j in pool[:study.refine.starts]:
        rows = ((value[j], beta[j], lost[j]) if source == 0 else
                (probe["value"][j, k], probe["beta"][j, k], probe["lost"][j, k]))
        load = int(np.argmax(rows[0]))
        out.append({"label": configs.names[j] if source == 0 else f"probe {j + 1}",
                    "load": load, "lost": int(rows[2][load]), "value": float(v),
                    "beta": float(rows[1][load]),
                    "lengths": lengths[j] if source == 0 else probe["lengths"][j],
                    "x": configs.solver_coords[j] if source == 0 else probe["solver_x"][j]})
    return out


def _lost_link(scenarios: ScenarioSet, positions, lost: int) -> str | None:
    """The rod id of the lost link ``lost`` (an index into ``positions``), None for none."""
    return None if lost == INTACT else scenarios.candidates[int(positions[lost])]


def _round(study: Study, configs, scenarios: ScenarioSet, best: dict, r: int, ckpt, n_jobs,
           bar) -> dict:
    """Round r's probe and maximizations (or their checkpoint) and the points it adds."""
    name = f"refine_r{r}"
    if ckpt.has(name):
        return ckpt.load_json(name)
    started = time.perf_counter()
    box, opts = study.configurations.box, study.refine
    us = sorted(best)
    n_probe = opts.probe_points(_sampled(configs))
    probe = (_evaluate(study, scenarios, [best[u].positions for u in us],
                       _sobol(study, n_probe, [PROBE_STREAM, r]), n_jobs, bar,
                       f"refine (round {r}, probe)", keep=True) if n_probe else None)
    tasks, args = [], []
    for k, u in enumerate(us):
        res = best[u]
        for start in _starts(study, configs, scenarios, res, probe, k):
            tasks.append({"u": u, "value_before": res.objective, "start": start["label"],
                          "load": study.loads[start["load"]].name,
                          "start_beta": start["beta"], "start_value": start["value"],
                          "start_lost": _lost_link(scenarios, res.positions, start["lost"])})
            args.append((study, scenarios.rod_indices, res.positions,
                         (start["lost"], start["load"]),
                         np.clip(box.unit(start["lengths"]), 0.0, 1.0), start["x"],
                         opts.iterations))
    with bar(len(tasks), f"refine (round {r})") as progress:
        points = []
        for task, arg, out in zip(tasks, args,
                                  parallel.parallel_imap(maximize, args, n_jobs=n_jobs)):
            points.append(out)
            task.update(_found(study, scenarios, arg[2], out))
            progress.update()
    added = _select(tasks, points, opts.tol)
    found = {"round": r, "tasks": tasks, "added": [int(k) for k in added],
             "probe": _probe_record(probe, n_probe), "seconds": time.perf_counter() - started}
    ckpt.save_npz(name, solver_x=np.stack([points[k]["solver_x"] for k in added])
                  if added else np.empty(0), x=np.stack([points[k]["x"] for k in added])
                  if added else np.empty(0))
    ckpt.save_json(name, plain(found))
    return found


def _probe_record(probe: dict | None, n: int) -> dict:
    """What the summary keeps of a probe sample: its size and cost."""
    if probe is None:
        return {"points": 0, "unreachable": 0, "direct_solves": 0, "evaluations": 0,
                "seconds": 0.0}
    return {"points": n, "unreachable": int((~probe["usable"]).sum()),
            **{k: probe[k] for k in ("direct_solves", "evaluations", "seconds")}}


def _found(study: Study, scenarios: ScenarioSet, positions, out: dict) -> dict:
    """The plain facts of one maximization of placement ``positions``: the point, its value
    (the measure), β and the load set and lost link of its worst piece, the counters."""
    if out["value"] == -np.inf:                # not even the start could be used
        return {"value": None, "lengths": None, "direct_solves": out["direct_solves"],
                "evaluations": out["evaluations"], "seconds": out["seconds"],
                "message": out["message"]}
    load = int(np.argmax(out["values"]))
    return {"value": out["value"], "beta": float(out["beta"][load]),
            "worst_load": study.loads[load].name,
            "worst_lost": _lost_link(scenarios, positions, int(out["lost"][load])),
            "lengths": [float(x) for x in out["lengths"]], "z": [float(x) for x in out["z"]],
            "nit": out["nit"], "rigid_fit_residual": out["rigid_fit_residual"],
            "direct_solves": out["direct_solves"], "evaluations": out["evaluations"],
            "seconds": out["seconds"], "message": out["message"]}


def _select(tasks: list[dict], points: list[dict], tol: float) -> list[int]:
    """Tasks whose point is worse than their u's objective by more than ``tol``, one per
    cluster of points within :data:`SAME_POINT` (the first in task order)."""
    kept = []
    for k, task in enumerate(tasks):
        if task["value"] is None or task["value"] <= task["value_before"] + tol:
            continue
        z = points[k]["z"]
        if all(np.abs(z - points[j]["z"]).max() >= SAME_POINT for j in kept):
            kept.append(k)
    return kept


def _added_configurations(study: Study, configs: SolvedConfigurations, found: dict, ckpt,
                          r: int) -> SolvedConfigurations:
    """The configurations round r adds, named after the last one (m<M+1>, …)."""
    arrays = ckpt.load_npz(f"refine_r{r}")
    rows = []
    first = len(configs.names) + 1
    for j, k in enumerate(found["added"]):
        task = found["tasks"][k]
        rows.append({"configuration": f"m{first + j}", "source": "refined", "status": SOLVED,
                     "iterations": task["nit"], "round": r, "found_for_u": task["u"],
                     **({f"rigid_fit_residual_{study.model.units.length}":
                         task["rigid_fit_residual"]}
                        if study.reduced is not None else {}),
                     **_lengths(study, arrays["x"][j])})
        task["configuration"] = rows[-1]["configuration"]
    table = pd.DataFrame(rows)
    return SolvedConfigurations(tuple(table["configuration"]), arrays["x"], table,
                                arrays["solver_x"])


def _lengths(study: Study, x: np.ndarray) -> dict:
    """``length_<actuator>_<unit>`` of every actuator of the full model at coordinates x."""
    conf = study.model.with_coords(x)
    unit = study.model.units.length
    return {f"length_{study.model.rod_ids[i]}_{unit}": float(conf.lengths[i])
            for i in study.model.rods_of_kind("actuator")}


def _extended(configs: SolvedConfigurations, added: SolvedConfigurations) -> SolvedConfigurations:
    table = typed(pd.concat([configs.table, added.table], ignore_index=True))
    return SolvedConfigurations(configs.names + added.names,
                                np.concatenate([configs.coords, added.coords]), table,
                                np.concatenate([configs.solver_coords, added.solver_coords]))


def _replace(study: Study, scenarios: ScenarioSet, results: list[SearchResult], best: dict,
             r: int, ckpt, n_jobs, bar) -> tuple[list[SearchResult], dict]:
    """Every result judged on the enlarged set; the methods run again at every u whose best
    placement became worse than its old value + tol (``u``, with their ``evaluations`` and
    ``seconds``)."""
    judged = [reevaluated(study, res, scenarios) for res in results]
    tol = study.refine.tol
    rerun = [u for u in study.links
             if next(j for j in judged if j.u == u and j.method == best[u].method).objective
             > best[u].objective + tol]
    if not rerun:
        return judged, {"u": [], "evaluations": 0, "seconds": 0.0}
    fresh = {(res.method, res.u): res
             for res in run_searches(study, scenarios, ckpt, n_jobs, bar, links=rerun,
                                     tag=f"_r{r}")}
    found = {"u": rerun, "evaluations": sum(res.evaluations for res in fresh.values()),
             "seconds": sum(res.seconds for res in fresh.values())}
    return [fresh.get((res.method, res.u), res) for res in judged], found


def _sampled(configs: SolvedConfigurations) -> int:
    """How many settings the study sampled (reached or not; not the added ones)."""
    return int((configs.table["source"] != "refined").sum())


def _sobol(study: Study, n: int, stream) -> np.ndarray:
    """Lengths (n, d) of a scrambled Sobol' sample of the box, seed ``SeedSequence([seed,
    *stream])``, chained from the point nearest the model's own lengths."""
    spec = study.configurations
    box = spec.box
    seed = np.random.SeedSequence([spec.seed if spec.seed is not None else study.seed,
                                   *stream])
    z = unit_design("sobol", n, box.dim, seed)
    own = study.solver_model.lengths[study.solver_model.rod_indices(box.actuators)]
    return box.lengths(z[chain(z, box.unit(np.clip(own, box.lower, box.upper)))])


def _evaluate(study: Study, scenarios: ScenarioSet, placements: list, lengths: np.ndarray,
              n_jobs, bar, desc: str, keep: bool = False) -> dict:
    """The value of placements at points (n, d) per load set — ``value``, ``beta`` and
    ``lost`` (n, P, L) of :func:`~placement.campaign.phases.workspace.evaluate_points` —, in
    fixed chunks of :data:`CHECK_CHUNK` (each a warm-started chain), with ``usable`` (n,),
    the counters and, with ``keep``, the solver coordinates of every point."""
    started = time.perf_counter()
    n = len(lengths)
    chunks = [slice(k, min(k + CHECK_CHUNK, n)) for k in range(0, n, CHECK_CHUNK)]
    args = [(study, scenarios.rod_indices, placements, lengths[c], None, keep) for c in chunks]
    with bar(len(chunks), desc) as progress:
        parts = []
        for out in parallel.parallel_imap(evaluate_points, args, n_jobs=n_jobs):
            parts.append(out)
            progress.update()
    out = {"lengths": lengths, "usable": np.concatenate([p["usable"] for p in parts]),
           **{key: np.concatenate([p[key] for p in parts]) for key in ("value", "beta", "lost")},
           "direct_solves": sum(p["direct_solves"] for p in parts),
           "evaluations": sum(p["evaluations"] for p in parts),
           "seconds": time.perf_counter() - started}
    if keep:
        out["solver_x"] = np.concatenate([p["solver_x"] for p in parts])
    return out


def _check(study: Study, configs: SolvedConfigurations, scenarios: ScenarioSet,
           record: Refinement, ckpt, n_jobs, bar) -> dict:
    """The value of the sampled and the refined choice at every u on the check sample (per
    load set: the measure, β and the lost link of its worst piece)."""
    if ckpt.has("refine_check"):
        return ckpt.load_json("refine_check")
    n = study.refine.check_points(_sampled(configs))
    us = sorted(record.final)
    placements = ([record.sampled[u].positions for u in us]
                  + [record.final[u].positions for u in us])
    out = _evaluate(study, scenarios, placements, _sobol(study, n, [CHECK_STREAM]), n_jobs,
                    bar, "refine (check)")
    U = len(us)                                                           # (n, 2U, L) each
    check = {"points": n, "lengths": out["lengths"].tolist(), "usable": out["usable"].tolist(),
             "u": us, **{f"{key}_{choice}": out[key][:, part].tolist()
                         for key in ("beta", "value", "lost")
                         for choice, part in (("sampled", slice(None, U)),
                                              ("refined", slice(U, None)))},
             **{k: out[k] for k in ("direct_solves", "evaluations", "seconds")}}
    ckpt.save_json("refine_check", plain(check))
    return ckpt.load_json("refine_check")
