"""Phase 4 of a campaign: the CSV tables and ``summary.json``.

``placements.csv``, ``scenarios.csv``, ``history.csv``, ``links.csv`` (force and stroke of
every link in every scenario, 10 significant digits), ``configurations.csv``, ``nodes.csv`` /
``rods.csv`` (what the geometry plots need) and ``summary.json``; the columns of each are
listed in ``docs/campaign.md``. A study with the residual measure, force or stroke limits or
a requirement adds what they need (:mod:`placement.campaign.actuator_tables`); one without
them writes exactly the tables it wrote before they existed.
"""

from __future__ import annotations

import math
import os
import platform
from importlib import metadata
from pathlib import Path

import numpy as np
import pandas as pd

from vgtcore.correction import corrected_displacements
from vgtcore.model import DIRECTIONS
from vgtcore.statics import Statics

from placement.campaign.actuator_tables import (link_limits_columns, placement_columns,
                                                 result_keys, scenario_columns, summary_keys)
from placement.campaign.outputs import plain, write_csv, write_json
from placement.campaign.study import Study
from placement.search import SearchResult, ScenarioSet
from placement.campaign.configurations import SolvedConfigurations
from placement.campaign.searches import run_seed


def write_outputs(study: Study, out: Path, configs: SolvedConfigurations, scenarios: ScenarioSet,
                  results: list[SearchResult], seconds: float, resumed: bool = False) -> dict:
    """Write every CSV file and ``summary.json``; return the summary."""
    model = study.model
    featured = _featured(results, study)
    write_csv(out / "placements.csv", _placements(study, scenarios, results, featured))
    write_csv(out / "scenarios.csv", _scenarios(scenarios, results))
    write_csv(out / "history.csv", _history(results, scenarios.labels))
    write_csv(out / "links.csv", _links(study, configs, scenarios, results), digits=10)
    write_csv(out / "configurations.csv", configs.table)
    factored = {}
    nodes, rods = _shape(study, configs, scenarios, featured, factored)
    write_csv(out / "nodes.csv", nodes)
    write_csv(out / "rods.csv", rods)
    points = {}
    if model.precision_points:
        points = {id(r): point_displacements(model, *_corrected(study, configs, scenarios, r,
                                                                 factored)[1:])
                  for r in results}
    summary = _summary(study, configs, scenarios, results, featured, points)
    summary.update(summary_keys(study, scenarios, results, _best_results(results)))
    summary.update({"compute_seconds": seconds, "resumed": resumed})
    if points:
        summary["precision_points"] = {
            "method": featured.method, "u": featured.u, "links": list(featured.links),
            "configuration": featured.worst[0], "load_set": featured.worst[1],
            **points[id(featured)]}
    write_json(out / "summary.json", summary)
    return summary


def _placements(study: Study, scenarios: ScenarioSet, results: list[SearchResult],
                featured: SearchResult) -> pd.DataFrame:
    """placements.csv: one row per result."""
    labels = scenarios.labels
    rows = []
    for r in results:
        worst = labels.index(r.worst)
        seed = run_seed(study, r.method, r.u)
        rows.append({
            "method": r.method, "u": r.u, "links": " ".join(r.links),
            "objective": r.objective, "objective_kind": study.objective,
            "aggregate": study.aggregate, "worst_scenario": worst + 1,
            "worst_configuration": r.worst[0], "worst_load_set": r.worst[1],
            "worst_beta": float(r.per_scenario["beta"].iloc[worst]),
            "evaluations": r.evaluations, "scenario_evaluations": r.scenario_evaluations,
            "seconds": r.seconds,
            "seed": "" if seed is None else int(seed.entropy[0]),
            "featured": r is featured, **placement_columns(study, scenarios, r, worst)})
    return pd.DataFrame(rows)


def _scenarios(scenarios: ScenarioSet, results: list[SearchResult]) -> pd.DataFrame:
    """scenarios.csv: β of every result in every scenario."""
    rows = []
    for r in results:
        for k, ((m, l), beta) in enumerate(zip(scenarios.labels, r.per_scenario["beta"])):
            rows.append({"method": r.method, "u": r.u, "scenario": k + 1, "configuration": m,
                         "load_set": l, "beta": float(beta), **scenario_columns(r, k)})
    return pd.DataFrame(rows)


def _summary(study: Study, configs: SolvedConfigurations, scenarios: ScenarioSet,
             results: list[SearchResult], featured: SearchResult, points: dict) -> dict:
    """summary.json without the run's timing."""
    return {
        "study": study.name, "description": study.description,
        "seed": study.seed, "versions": _versions(),
        "model": os.path.relpath(study.model.source, study.path.parent),
        "objective": study.objective, "aggregate": study.aggregate,
        "configurations": len(configs.names), "load_sets": list(scenarios.loads),
        "scenarios": scenarios.n_scenarios, "candidates": scenarios.n_candidates,
        "results": [plain({
            "method": r.method, "u": r.u, "links": list(r.links), "objective": r.objective,
            "evaluations": r.evaluations, "seconds": r.seconds,
            "worst": {"configuration": r.worst[0], "load_set": r.worst[1]},
            "beta_per_scenario": [float(b) for b in r.per_scenario["beta"]],
            **({"precision_points": points[id(r)]} if points else {}),
            **result_keys(study, scenarios, r),
            "info": r.info}) for r in results],
        "best": _best_per_u(results),
        "featured": {"method": featured.method, "u": featured.u,
                     "links": list(featured.links), "objective": featured.objective,
                     "worst": {"configuration": featured.worst[0],
                               "load_set": featured.worst[1]}},
    }


def _featured(results: list[SearchResult], study: Study) -> SearchResult:
    """The placement the geometry plots show: the best search result at the largest u."""
    last = max(study.links)
    pool = [r for r in results if r.u == last and r.method != "reference"]
    return min(pool, key=lambda r: r.objective)        # first in study order on ties


def _best_results(results: list[SearchResult]) -> list[SearchResult]:
    """The best search result of each u (the first in study order on ties), by u."""
    out = []
    for u in sorted({r.u for r in results if r.method != "reference"}):
        pool = [r for r in results if r.u == u and r.method != "reference"]
        out.append(min(pool, key=lambda r: r.objective))
    return out


def _best_per_u(results: list[SearchResult]) -> list[dict]:
    return [{"u": best.u, "method": best.method, "objective": best.objective,
             "links": list(best.links),
             "by_method": {r.method: r.objective for r in results if r.u == best.u}}
            for best in _best_results(results)]


def _history(results: list[SearchResult], labels) -> pd.DataFrame:
    frames = []
    for r in results:
        h = r.history.copy()
        if h.empty:
            continue
        h = h.rename(columns={"iteration": "generation"})
        if "start" not in h.columns:
            h.insert(0, "start", 0)
        if "worst_scenario" in h.columns:
            k = h["worst_scenario"].astype(int).to_numpy()
            h["worst_configuration"] = [labels[i][0] for i in k]
            h["worst_load_set"] = [labels[i][1] for i in k]
            h["worst_scenario"] = k + 1
        h.insert(0, "u", r.u)
        h.insert(0, "method", r.method)
        frames.append(h)
    base = ["method", "u", "start", "generation", "evaluations", "best", "mean",
            "worst_scenario", "worst_configuration", "worst_load_set", "worst_beta"]
    frame = pd.concat(frames, ignore_index=True) if frames else pd.DataFrame(columns=base)
    extra = [c for c in frame.columns if c not in base]
    return frame.reindex(columns=base + extra)


def _links(study: Study, configs: SolvedConfigurations, scenarios: ScenarioSet,
           results: list[SearchResult]) -> pd.DataFrame:
    """Force (N) and stroke (m) of every link of every best placement in every scenario.

    f = −Φ_SS⁺ g_S (eq 25, fast form) and stroke e = f / (EA/L) at that configuration.
    Rows: per result, scenario-major (configuration, then load set), then link.
    """
    model = study.model
    M, L = scenarios.n_configurations, scenarios.n_loads
    k = np.stack([model.with_coords(x).axial_stiffness[scenarios.rod_indices]
                  for x in configs.coords])                                   # (M, c)
    scenario_of = np.arange(M * L) + 1
    frames = []
    for r in results:
        u = r.u
        f = np.stack([scenarios.forces(m, r.positions) for m in range(M)])       # (M, L, u)
        e = f / k[:, None, r.positions]
        frames.append(pd.DataFrame({
            "method": r.method, "u": u, "scenario": np.repeat(scenario_of, u),
            "configuration": np.repeat(scenarios.configurations, L * u),
            "load_set": np.tile(np.repeat(scenarios.loads, u), M),
            "link": np.tile([scenarios.candidates[p] for p in r.positions], M * L),
            "force": f.ravel(), "stroke": e.ravel(),
            **link_limits_columns(study, configs, scenarios, r, f)}))
    return pd.concat(frames, ignore_index=True)


def _corrected(study: Study, configs: SolvedConfigurations, scenarios: ScenarioSet,
               result: SearchResult, factored: dict):
    """(configuration model, δ, δ*) of ``result`` at its worst scenario, (n_nodes, dim) each.

    δ = K⁻¹ F (eq 1) and δ* = δ + K⁻¹ H_S f with the link forces f of the fast form (eq 21).
    ``factored`` maps configuration index → (model, Statics): K is factorized once per
    configuration however many results have their worst scenario there.
    """
    model = study.model
    m = scenarios.configurations.index(result.worst[0])
    l = scenarios.loads.index(result.worst[1])
    if m not in factored:
        conf = model.with_coords(configs.coords[m])
        factored[m] = (conf, Statics(conf))
    conf, statics = factored[m]
    delta = statics.solve(study.loads[l].vector(conf))
    f = scenarios.forces(m, result.positions)[l]
    after = corrected_displacements(statics, delta, scenarios.rod_indices[result.positions], f)
    shape = (model.n_nodes, model.dim)
    return conf, delta.reshape(shape), after.reshape(shape)


def _shape(study: Study, configs: SolvedConfigurations, scenarios: ScenarioSet, featured,
           factored: dict):
    """nodes.csv and rods.csv: the featured placement at its worst scenario."""
    model = study.model
    conf, d0, d1 = _corrected(study, configs, scenarios, featured, factored)
    axes = DIRECTIONS[:model.dim]
    precision = np.zeros(model.n_nodes, dtype=bool)
    precision[[p.node for p in model.precision_points]] = True
    nodes = pd.DataFrame({"node": model.node_ids,
                          **{a: conf.coords[:, k] for k, a in enumerate(axes)},
                          **{f"u{a}_before": d0[:, k] for k, a in enumerate(axes)},
                          **{f"u{a}_after": d1[:, k] for k, a in enumerate(axes)},
                          "supported": ["".join(a for k, a in enumerate(axes) if fx[k])
                                        for fx in model.fixed],
                          "precision": precision})
    candidate = np.zeros(model.n_rods, dtype=bool)
    candidate[scenarios.rod_indices] = True
    chosen = np.zeros(model.n_rods, dtype=bool)
    chosen[scenarios.rod_indices[featured.positions]] = True
    rods = pd.DataFrame({"rod": model.rod_ids,
                         "node_a": [model.node_ids[a] for a in model.rod_nodes[:, 0]],
                         "node_b": [model.node_ids[b] for b in model.rod_nodes[:, 1]],
                         "kind": model.kind, "component": model.component,
                         "candidate": candidate, "chosen": chosen})
    return nodes, rods


def point_displacements(model, d0: np.ndarray, d1: np.ndarray) -> dict:
    """|δ*| / |δ| at the precision points (their corrected DOFs): per point, and together
    as ``percent`` = 100 √(Σ ξ |δ*|² / Σ ξ |δ|²) (= 100 √β_m for the points objective)."""
    per, b2, a2 = {}, 0.0, 0.0
    for p in model.precision_points:
        dofs = list(p.dofs)
        b = float(np.linalg.norm(d0[p.node, dofs]))
        a = float(np.linalg.norm(d1[p.node, dofs]))
        per[model.node_ids[p.node]] = {"before_m": b, "after_m": a,
                                       "percent": 100 * a / b if b > 0 else 0.0}
        b2, a2 = b2 + p.weight * b * b, a2 + p.weight * a * a
    return {"percent": 100 * math.sqrt(a2 / b2) if b2 > 0 else 0.0, "points": per}


def _versions() -> dict:
    out = {"python": platform.python_version()}
    for pkg in ("vgt", "numpy", "scipy", "pandas", "pygad", "joblib", "matplotlib"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = None
    return out
