"""What the tables gain with real actuators: the measure, the limits and the requirement.

Each function returns the extra columns or keys of one table, and nothing for a study that
uses none of them, so that such a study's outputs are what they were without this module:

* ``placements.csv``: with the residual measure ``measure``, ``unit`` and ``worst_residual_<unit>``
  (the residual of the worst scenario, the one ``worst_*`` names); with a requirement,
  ``requirement`` (its value, on every row: what ``beta_u.png`` draws);
* ``scenarios.csv``: ``residual_<unit>`` beside ``beta``;
* ``links.csv``, with limits: ``bound_<F>`` (in the model's force unit, b = min(max_force,
  k · max_stroke) at that configuration), ``limit`` (``force`` or ``stroke``: which one sets b;
  empty without a limit), ``utilization`` = ``|f| / b`` and ``saturated`` (the link is at its
  bound);
* ``summary.json``: ``measure`` and ``unit``, per result ``residual_per_scenario``
  ({configuration: {load set: residual}}) and, with
  limits, ``saturated`` (per link, the scenarios in which it is at its bound); ``limits``
  (the study's overrides, how many candidates have a limit and the range of the bounds);
  with a requirement, ``requirement`` (``value``, ``unit``, ``message``) and ``required``
  (``{"u", "links", "value"}`` of the smallest u whose best placement meets it, or null).

With limits and random load sets the objective is a Monte Carlo estimate
(:mod:`placement.search.objective.sampled`), and the tables say so: ``placements.csv``
``estimate`` (``monte carlo``) and ``standard_error`` (of the objective), ``scenarios.csv``
``beta_standard_error`` (and that of the residual), ``summary.json`` ``estimate``
(``method``, ``samples``, ``seed``) and per result ``standard_error``.
"""

from __future__ import annotations

import numpy as np

from placement.campaign.study.types import Study
from placement.campaign.tables.columns import keyed, with_unit
from placement.search import ScenarioSet, SearchResult
from placement.search.objective.measures import unit
from placement.search.requirement import smallest_u

#: a link whose ``|f|`` is within this fraction of its bound is saturated
SATURATED = 1e-9


def placement_columns(study: Study, scenarios: ScenarioSet, r: SearchResult, worst: int) -> dict:
    """The extra columns of one ``placements.csv`` row (``worst``: its worst scenario)."""
    out = {}
    if study.measure != "ratio":
        units = _unit(study)
        out.update({"measure": study.measure, "unit": units,
                    with_unit("worst_residual", units):
                        float(r.per_scenario[study.measure].iloc[worst])})
    if study.require is not None:
        out["requirement"] = study.require
    if r.standard_error is not None:
        out.update(estimate="monte carlo", standard_error=r.standard_error)
    return out


def scenario_columns(study: Study, r: SearchResult, k: int) -> dict:
    """The extra columns of the ``scenarios.csv`` row of result ``r`` in scenario k."""
    out = {}
    if r.measure != "ratio":
        out[with_unit(r.measure, _unit(study))] = float(r.per_scenario[r.measure].iloc[k])
    if r.standard_error is not None:
        out["beta_standard_error"] = float(r.per_scenario["beta_standard_error"].iloc[k])
        if r.measure != "ratio":
            out[with_unit(f"{r.measure}_standard_error", _unit(study))] = float(
                r.per_scenario[f"{r.measure}_standard_error"].iloc[k])
    return out


def _unit(study: Study) -> str:
    """The unit of the study's measure in its model's units."""
    return unit(study.objective, study.measure, study.model.units)


def link_limits_columns(study: Study, configs, scenarios: ScenarioSet, r: SearchResult,
                        f: np.ndarray) -> dict:
    """The extra ``links.csv`` columns of result ``r`` (``f`` (M, L, u) its link forces)."""
    if scenarios.bounds is None:
        return {}
    M, L, u = f.shape
    bound = np.broadcast_to(scenarios.bounds[:, None, r.positions], (M, L, u))
    limits = study.limits.resolved
    rods = scenarios.rod_indices[r.positions]
    kinds = [limits.kinds(study.model.with_coords(x), rods) for x in configs.coords]
    kind = np.broadcast_to(np.array([[k or "" for k in row] for row in kinds])[:, None],
                           (M, L, u))
    with np.errstate(divide="ignore", invalid="ignore"):
        utilization = np.where(np.isfinite(bound), np.abs(f) / bound, 0.0)
    return {with_unit("bound", study.model.units.force): bound.ravel(), "limit": kind.ravel(),
            "utilization": utilization.ravel(),
            "saturated": (utilization >= 1.0 - SATURATED).ravel()}


def summary_keys(study: Study, scenarios: ScenarioSet, results: list[SearchResult],
                 best: list[SearchResult]) -> dict:
    """The extra keys of ``summary.json`` (``best``: the best result of each u)."""
    out = {}
    if study.measure != "ratio":
        out.update(measure=study.measure, unit=_unit(study))
    if scenarios.bounds is not None:
        finite = scenarios.bounds[np.isfinite(scenarios.bounds)]
        out["limits"] = {"study": study.limits.record(),
                         "limited_candidates": int(np.isfinite(scenarios.bounds).any(axis=0).sum()),
                         "bound_min": float(finite.min()), "bound_max": float(finite.max())}
    if scenarios.sampled:
        out["estimate"] = {"method": "monte carlo", **scenarios.monte_carlo.record(),
                           "note": "with force or stroke limits a random load set's beta has "
                                   "no closed form: every objective value is a seeded Monte "
                                   "Carlo estimate (the same realizations for every "
                                   "placement), its standard error beside it"}
    if study.require is not None:
        answer = smallest_u(best, study.require, _unit(study))
        out["requirement"] = {"value": study.require, "unit": answer.unit,
                              "message": answer.message}
        out["required"] = answer.record()
    return out


def result_keys(study: Study, scenarios: ScenarioSet, r: SearchResult) -> dict:
    """The extra keys of one result in ``summary.json``."""
    out = {}
    if r.measure != "ratio":
        out["residual_per_scenario"] = keyed(scenarios.labels, r.per_scenario[r.measure])
    if r.standard_error is not None:
        out["standard_error"] = r.standard_error
    if scenarios.bounds is not None:
        f = np.stack([scenarios.forces(m, r.positions)
                      for m in range(scenarios.n_configurations)])                 # (M, L, u)
        at = np.abs(f) >= (1.0 - SATURATED) * scenarios.bounds[:, None, r.positions]
        out["saturated"] = {scenarios.candidates[p]: int(at[:, :, j].sum())
                            for j, p in enumerate(r.positions)}
    return out
