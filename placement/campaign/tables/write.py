"""Phase 4 of a campaign: the CSV tables and ``summary.json``.

``placements.csv``, ``scenarios.csv``, ``history.csv``, ``links.csv`` (force and stroke of
every link in every scenario, 10 significant digits), ``sizing.csv`` (per u, the worst total
axial load and stroke of each link of the best placement,
:mod:`placement.campaign.tables.sizing`), ``configurations.csv``, ``nodes.csv`` /
``rods.csv`` (what the geometry plots need), ``coordinates.csv`` (every configuration's node
coordinates, :mod:`placement.campaign.study.coordinates`), ``failures.csv`` and, with random load
sets, ``random_errors.csv`` (:mod:`placement.campaign.tables.error_sources`), and ``summary.json``;
the columns of each are listed in ``docs/campaign.md``. A study with the residual measure,
force or stroke limits or a requirement adds what they need
(:mod:`placement.campaign.tables.actuators`); one without them writes exactly the tables it
wrote before they existed.
"""

from __future__ import annotations

import math
import os
import platform
from importlib import metadata
from pathlib import Path

import numpy as np
import pandas as pd

from placement.campaign.folder.outputs import plain, write_csv, write_json
from placement.campaign.phases.configurations import SolvedConfigurations
from placement.campaign.phases.searches import run_seed
from placement.campaign.study.coordinates import coordinates_frame
from placement.campaign.study.types import Study
from placement.campaign.tables.actuators import (
    link_limits_columns,
    placement_columns,
    result_keys,
    scenario_columns,
    summary_keys,
)
from placement.campaign.tables.columns import keyed, links_text, with_unit
from placement.campaign.tables.error_sources import failure_table, random_table
from placement.campaign.tables.refinement import (
    check_table,
    refine_history,
    refinement_summary,
    refinement_table,
)
from placement.campaign.tables.sizing import sizing_table
from placement.search import ScenarioSet, SearchResult
from placement.search.lower_bounds import relative_gap
from vgtcore.correction.direct import corrected_displacements
from vgtcore.correction.random_errors import correct_fields, dominant_realization
from vgtcore.model import DIRECTIONS
from vgtcore.statics import Statics


def write_outputs(study: Study, out: Path, configs: SolvedConfigurations, scenarios: ScenarioSet,
                  results: list[SearchResult], seconds: float, resumed: bool = False,
                  inputs: dict | None = None, refinement=None) -> dict:
    """Write every CSV file and ``summary.json`` (and the refinement's tables, when there is
    one: :mod:`placement.campaign.tables.refinement`); return the summary. ``inputs``: the study's
    input files, ``{path relative to the study file's folder: {"sha256", "copy"}}``."""
    model = study.model
    featured = _featured(results, study)
    write_csv(out / "placements.csv", _placements(study, scenarios, results, featured))
    write_csv(out / "scenarios.csv", _scenarios(study, scenarios, results))
    history = _history(results, scenarios.labels)
    if refinement is not None:
        history = _with_rows(history, refine_history(refinement))
        write_csv(out / "refinement.csv", refinement_table(refinement))
        write_csv(out / "check.csv", check_table(refinement))
    write_csv(out / "history.csv", history)
    write_csv(out / "links.csv", _links(study, configs, scenarios, results), digits=10)
    write_csv(out / "sizing.csv", sizing_table(study, configs, scenarios, _best_results(results)),
              digits=10)
    write_csv(out / "configurations.csv", configs.table)
    write_csv(out / "coordinates.csv", coordinates_frame(model, configs.names, configs.coords))
    failures, lost = failure_table(study, scenarios, results)
    write_csv(out / "failures.csv", failures)
    random = {}
    if scenarios.random:
        table, random = random_table(study, configs, scenarios, results)
        write_csv(out / "random_errors.csv", table)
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
    for r, entry in zip(results, summary["results"]):
        entry["failures"] = lost[id(r)]
        if random:
            entry["random_errors"] = random[id(r)]
    if not configs.unreachable.empty:
        summary["unreachable"] = _unreachable(configs)
    if refinement is not None:
        summary["refinement"] = refinement_summary(refinement)
    summary.update({"inputs": inputs or {}, "compute_seconds": seconds, "resumed": resumed})
    summary.update(summary_keys(study, scenarios, results, _best_results(results)))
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
            "method": r.method, "u": r.u, "links": links_text(r.links),
            "objective": r.objective, "lower_bound": r.lower_bound, "gap": r.gap,
            "objective_kind": study.objective,
            "aggregate": study.aggregate, "worst_scenario": worst + 1,
            "worst_configuration": r.worst[0], "worst_load_set": r.worst[1],
            "worst_beta": float(r.per_scenario["beta"].iloc[worst]),
            "evaluations": r.evaluations, "scenario_evaluations": r.scenario_evaluations,
            "seconds": r.seconds,
            "seed": pd.NA if seed is None else int(seed.entropy[0]),
            "featured": r is featured, **placement_columns(study, scenarios, r, worst)})
    return pd.DataFrame(rows).astype({"seed": "Int64"})


def _scenarios(study: Study, scenarios: ScenarioSet,
               results: list[SearchResult]) -> pd.DataFrame:
    """scenarios.csv: β of every result in every scenario."""
    rows = []
    for r in results:
        for k, ((m, l), beta) in enumerate(zip(scenarios.labels, r.per_scenario["beta"])):
            rows.append({"method": r.method, "u": r.u, "scenario": k + 1, "configuration": m,
                         "load_set": l, "beta": float(beta), **scenario_columns(study, r, k)})
    return pd.DataFrame(rows)


def _summary(study: Study, configs: SolvedConfigurations, scenarios: ScenarioSet,
             results: list[SearchResult], featured: SearchResult, points: dict) -> dict:
    """summary.json without the run's timing."""
    return {
        "study": study.name, "description": study.description,
        "seed": study.seed, "versions": _versions(), "units": study.model.units.as_dict(),
        "model": os.path.relpath(study.model.source, study.path.parent),
        "objective": study.objective, "aggregate": study.aggregate, "robust": study.robust,
        "configurations": len(configs.names), "load_sets": list(scenarios.loads),
        **({"random_load_sets": {scenarios.loads[l]: {"error_columns": int(w)} for l, w in
                                 enumerate(scenarios.error_columns) if w},
            "monte_carlo": dict(study.monte_carlo)} if scenarios.random else {}),
        "scenarios": scenarios.n_scenarios, "candidates": scenarios.n_candidates,
        "results": [plain({
            "method": r.method, "u": r.u, "links": list(r.links), "objective": r.objective,
            "lower_bound": r.lower_bound, "gap": r.gap,
            "evaluations": r.evaluations, "seconds": r.seconds,
            "worst": {"configuration": r.worst[0], "load_set": r.worst[1]},
            "beta_per_scenario": keyed(scenarios.labels, r.per_scenario["beta"]),
            **({"precision_points": points[id(r)]} if points else {}),
            **result_keys(study, scenarios, r),
            "info": r.info}) for r in results],
        "best": _best_per_u(results),
        "featured": {"method": featured.method, "u": featured.u,
                     "links": list(featured.links), "objective": featured.objective,
                     "lower_bound": featured.lower_bound, "gap": featured.gap,
                     "worst": {"configuration": featured.worst[0],
                               "load_set": featured.worst[1]}},
    }


def _unreachable(configs: SolvedConfigurations) -> list[dict]:
    """The settings (or targets) that could not be assembled: what was asked, and why (keys
    without the column's kind and unit: ``length_a1_m`` → ``a1``, ``target_T_x_m`` →
    ``T_x``)."""
    rows = configs.unreachable
    asked = [c for c in rows.columns if c.startswith(("length_", "target_"))]
    key = {c: c.split("_", 1)[1].rsplit("_", 1)[0] for c in asked}
    return [plain({"setting": {key[c]: row[c] for c in asked if pd.notna(row[c])},
                   "reason": row["reason"]}) for _, row in rows.iterrows()]


def _with_rows(history: pd.DataFrame, rows: pd.DataFrame) -> pd.DataFrame:
    """history.csv with more rows (their extra columns after the others)."""
    if rows.empty:
        return history
    frame = pd.concat([history, rows], ignore_index=True)
    return frame.reindex(columns=list(history.columns)
                         + [c for c in rows.columns if c not in history.columns])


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
    """Per u: the best placement, the best lower bound any result of that u proved, and the
    gap between the two."""
    out = []
    for best in _best_results(results):
        bound = min(best.objective, max(r.lower_bound for r in results if r.u == best.u))
        out.append({"u": best.u, "method": best.method, "objective": best.objective,
                    "lower_bound": bound, "gap": relative_gap(best.objective, bound),
                    "links": list(best.links),
                    "by_method": {r.method: r.objective for r in results if r.u == best.u}})
    return out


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
            h["worst_scenario"] = pd.array(k + 1, dtype="Int64")
        h.insert(0, "u", r.u)
        h.insert(0, "method", r.method)
        frames.append(h)
    base = ["method", "u", "start", "generation", "evaluations", "best", "mean",
            "worst_scenario", "worst_configuration", "worst_load_set", "worst_beta"]
    frame = pd.concat(frames, ignore_index=True) if frames else pd.DataFrame(columns=base)
    extra = [c for c in frame.columns if c not in base]
    frame = frame.reindex(columns=base + extra)
    return frame.astype({"worst_scenario": "Int64"})


def _links(study: Study, configs: SolvedConfigurations, scenarios: ScenarioSet,
           results: list[SearchResult]) -> pd.DataFrame:
    """Force and stroke (model units) of every link of every best placement in every scenario.

    f = −Φ_SS⁺ g_S (eq 25, fast form) and stroke e = f / (EA/L) at that configuration: of
    each load set's mean load, and with random load sets also ``sd_force_<F>`` /
    ``sd_stroke_<L>``,
    their standard deviations over the errors. Rows: per result, scenario-major
    (configuration, then load set), then link.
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
        spread = {}
        if scenarios.random:
            s = np.stack([scenarios.force_deviations(m, r.positions) for m in range(M)])
            spread = {with_unit("sd_force", model.units.force): s.ravel(),
                      with_unit("sd_stroke", model.units.length):
                      (s / k[:, None, r.positions]).ravel()}
        frames.append(pd.DataFrame({
            "method": r.method, "u": u, "scenario": np.repeat(scenario_of, u),
            "configuration": np.repeat(scenarios.configurations, L * u),
            "load_set": np.tile(np.repeat(scenarios.loads, u), M),
            "link": np.tile([scenarios.candidates[p] for p in r.positions], M * L),
            with_unit("force", model.units.force): f.ravel(),
            with_unit("stroke", model.units.length): e.ravel(), **spread,
            **link_limits_columns(study, configs, scenarios, r, f)}))
    return pd.concat(frames, ignore_index=True)


def _corrected(study: Study, configs: SolvedConfigurations, scenarios: ScenarioSet,
               result: SearchResult, factored: dict):
    """(configuration model, δ, δ*) of ``result`` at its worst scenario, (n_nodes, dim) each.

    δ = K⁻¹ F (eq 1) and δ* = δ + K⁻¹ H_S f with the link forces f of the fast form (eq 21).
    A random load set has no single shape: it is shown by its representative realization
    (:func:`vgtcore.correction.random_errors.dominant_realization`, the mean plus the dominant error
    pattern at one standard deviation), corrected by the direct formulas (eqs 19-30).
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
    rods = scenarios.rod_indices[result.positions]
    if scenarios.random and scenarios.error_columns[l]:
        delta = statics.solve(dominant_realization(statics, study.loads[l].cases, study.objective))
        f = correct_fields(statics, delta[:, None], rods, study.objective)[2][:, 0]
    else:
        delta = statics.solve(study.loads[l].vector(conf))
        f = scenarios.forces(m, result.positions)[l]
    after = corrected_displacements(statics, delta, rods, f)
    shape = (model.n_nodes, model.dim)
    return conf, delta.reshape(shape), after.reshape(shape)


def _shape(study: Study, configs: SolvedConfigurations, scenarios: ScenarioSet, featured,
           factored: dict):
    """nodes.csv and rods.csv: the featured placement at its worst scenario."""
    model = study.model
    conf, d0, d1 = _corrected(study, configs, scenarios, featured, factored)
    axes = DIRECTIONS[:model.dim]
    unit = model.units.length
    precision = np.zeros(model.n_nodes, dtype=bool)
    precision[[p.node for p in model.precision_points]] = True
    nodes = pd.DataFrame({"node": model.node_ids,
                          **{f"{a}_{unit}": conf.coords[:, k] for k, a in enumerate(axes)},
                          **{f"u{a}_before_{unit}": d0[:, k] for k, a in enumerate(axes)},
                          **{f"u{a}_after_{unit}": d1[:, k] for k, a in enumerate(axes)},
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
    """``|δ*| / |δ|`` at the precision points (their corrected DOFs): per point, and together
    as ``percent`` = ``100 √(Σ ξ |δ*|² / Σ ξ |δ|²)`` (= 100 √β_m for the points objective).
    The lengths are ``before_<unit>`` and ``after_<unit>`` in the model's length unit."""
    unit = model.units.length
    per, b2, a2 = {}, 0.0, 0.0
    for p in model.precision_points:
        dofs = list(p.dofs)
        b = float(np.linalg.norm(d0[p.node, dofs]))
        a = float(np.linalg.norm(d1[p.node, dofs]))
        per[model.node_ids[p.node]] = {f"before_{unit}": b, f"after_{unit}": a,
                                       "percent": 100 * a / b if b > 0 else 0.0}
        b2, a2 = b2 + p.weight * b * b, a2 + p.weight * a * a
    return {"percent": 100 * math.sqrt(a2 / b2) if b2 > 0 else 0.0, "points": per}


def _versions() -> dict:
    out = {"python": platform.python_version()}
    for pkg in ("vgt", "numpy", "scipy", "pandas", "pygad", "joblib", "matplotlib", "plotly"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = None
    return out
