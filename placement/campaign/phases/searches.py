"""Phase 3 of a campaign: every method at every u, each resumable.

Each run is driven by :func:`placement.search.driver.run` with the campaign's checkpoint
folder: its state is saved every ``checkpoint_every`` steps (the study's ``[method]`` table,
default :data:`CHECKPOINT_EVERY`) and a finished run is kept as ``run_<method>_u<u>.json``,
so a resumed campaign ends with the same results as an uninterrupted one. The GA's history
also records, per generation, the worst scenario of the best placement so far
(:class:`~placement.search.driver.WorstScenario`).

Random methods get the seed ``SeedSequence([seed, u])`` (``seed``: the method's own, else the
study's), so results depend on the seed only — not on ``n_jobs``, the backend, or on where a
run was interrupted.
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np
import pandas as pd

from placement.campaign.folder.outputs import plain
from placement.campaign.study.types import STUDY_HINT, Study
from placement.search import Problem, SearchResult, WorstScenario
from placement.search.driver import run
from placement.search.registry import RANDOM_METHODS, method_class, method_options
from placement.search.result import make_result
from placement.search.scenarios import ScenarioSet

#: steps between two checkpoints of a run (the study's ``<method>.checkpoint_every`` overrides)
CHECKPOINT_EVERY = 5

#: options of the study's method tables that the campaign consumes itself
CAMPAIGN_OPTIONS = ("seed", "checkpoint_every")


def run_seed(study: Study, method: str, u: int):
    """The seed of a random method's run at u: ``SeedSequence([seed, u])``; None otherwise."""
    if method not in RANDOM_METHODS:
        return None
    return np.random.SeedSequence([study.options[method].get("seed", study.seed), u])


def run_searches(study: Study, scenarios: ScenarioSet, ckpt, n_jobs, bar, links=None,
                 tag: str = "") -> list[SearchResult]:
    """Every method at every u (study order), then the reference placement if any.

    ``links``: only these u (and no reference); ``tag``: appended to the checkpoint names
    (``run_<method>_u<u><tag>``), so that the runs of a refinement round are kept apart from
    those of the sampled configurations.
    """
    results = []
    runs = [(m, u) for u in (study.links if links is None else links) for m in study.methods]
    with bar(len(runs), "search" + (f" ({tag.strip('_')})" if tag else "")) as progress:
        for method, u in runs:
            problem = Problem(scenarios, u, study.aggregate, study.max_per_component,
                              study.robust, measure=study.measure)
            name = f"run_{method.replace('+', '_')}_u{u}{tag}"
            record = ckpt.recall_json(name, lambda d, p=problem, m=method: _record_fault(p, m, d))
            if record is not None:
                result = _load_result(problem, record)
            else:
                result = _run(study, problem, method, ckpt, n_jobs, bar, tag)
                ckpt.save_json(name, _result_record(result))
            results.append(result)
            progress.update()
    if study.reference is not None and links is None:
        problem = Problem(scenarios, len(study.reference), study.aggregate,
                          robust=study.robust, measure=study.measure)
        results.append(_reference(problem, study.reference))
    return results


def reevaluated(study: Study, result: SearchResult, scenarios: ScenarioSet) -> SearchResult:
    """``result``'s placement judged on another scenario set by the study's objective (its
    aggregate, robust and measure); its search's counters, history, info and time are kept
    (the per-scenario values are not search evaluations)."""
    quota = None if result.method == "reference" else study.max_per_component
    problem = Problem(scenarios, result.u, study.aggregate, quota, study.robust,
                      measure=study.measure)
    objective = problem.objective()
    objective.evaluations = result.evaluations
    objective.scenario_evaluations = result.scenario_evaluations
    r = make_result(problem, result.method, result.positions, objective, time.perf_counter(),
                    result.history, info=result.info, message=result.message)
    return replace(r, seconds=result.seconds)


def _run(study: Study, problem: Problem, method: str, ckpt, n_jobs, bar,
         tag: str = "") -> SearchResult:
    """One method at one u, resumable from the checkpoint's ``<method>_u<u><tag>_s<k>.npz``."""
    table = study.options[method]
    options = method_options(method, {k: v for k, v in table.items()
                                      if k not in CAMPAIGN_OPTIONS})
    cls = method_class(method)
    callbacks = (WorstScenario(),) if cls.step_history else ()
    return run(cls, problem, options, seed=run_seed(study, method, problem.u), n_jobs=n_jobs,
               checkpoint=ckpt, name=f"{method.replace('+', '_')}_u{problem.u}{tag}",
               every=table.get("checkpoint_every", CHECKPOINT_EVERY), callbacks=callbacks,
               progress=lambda total, desc: bar(total, desc, leave=False),
               resources=study.resources, resource_hint=STUDY_HINT)


def _reference(problem: Problem, links) -> SearchResult:
    """The study's reference placement evaluated as it is (method "reference")."""
    started = time.perf_counter()
    objective = problem.objective()
    positions = problem.scenarios.positions(links)
    value = objective.value(positions)
    return make_result(problem, "reference", positions, objective, started,
                       [(1, value, value, objective.evaluations)])


def _result_record(r: SearchResult) -> dict:
    return plain({"method": r.method, "u": r.u, "positions": r.positions.tolist(),
                  "lower_bound": r.lower_bound,
                  "evaluations": r.evaluations, "scenario_evaluations": r.scenario_evaluations,
                  "seconds": r.seconds, "history": r.history.to_dict(orient="list"),
                  "history_columns": list(r.history.columns), "info": r.info,
                  "message": r.message})


#: the keys of a finished run's record
_RECORD_KEYS = {"method", "u", "positions", "lower_bound", "evaluations",
                "scenario_evaluations", "seconds", "history", "history_columns", "info",
                "message"}


def _record_fault(problem: Problem, method: str, d) -> str | None:
    """What is wrong with a finished run's record for ``method`` on ``problem``, or None."""
    if not isinstance(d, dict) or set(d) != _RECORD_KEYS:
        return "not the record of a finished run"
    positions = d["positions"]
    if (d["method"] != method or d["u"] != problem.u or not isinstance(positions, list)
            or len(positions) != problem.u
            or not all(isinstance(p, int) and 0 <= p < problem.n_candidates for p in positions)):
        return f"not a placement of u = {problem.u} by {method}"
    if not (isinstance(d["history"], dict) and isinstance(d["history_columns"], list)
            and set(d["history"]) == set(d["history_columns"])):
        return "its history is not a table"
    if d["lower_bound"] is not None and not isinstance(d["lower_bound"], (int, float)):
        return "its lower bound is not a number"
    return None


def _load_result(problem: Problem, d: dict) -> SearchResult:
    """A finished run from its checkpoint record (per-scenario values recomputed)."""
    objective = problem.objective()
    objective.evaluations = d["evaluations"]
    objective.scenario_evaluations = d["scenario_evaluations"]
    history = pd.DataFrame(d["history"], columns=d["history_columns"])
    for col in history.columns:                 # NaN was stored as null
        if history[col].dtype == object:
            history[col] = pd.to_numeric(history[col])
    r = make_result(problem, d["method"], d["positions"], objective, time.perf_counter(),
                    history, info=d["info"], message=d["message"],
                    lower_bound=d["lower_bound"])
    return replace(r, seconds=d["seconds"])
