"""The result of a placement search: one type for every method.

:func:`make_result` assembles a :class:`SearchResult` for the positions a method chose; the
per-scenario values are recomputed there (not counted as search evaluations), so every method
reports them the same way. Every result carries a ``lower_bound`` on the optimum of its
problem and the ``gap`` of its objective to it: a method that proves its answer optimal
(``exhaustive``, a ``bnb`` that exhausted its tree) passes its own value, every other result
gets the root bound of :func:`placement.search.lower_bounds.root_bound`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from placement.search.lower_bounds import relative_gap, root_bound
from placement.search.objective.batched import KERNEL, Objective
from placement.search.objective.sampled import failure_errors, standard_errors
from placement.search.problem import Problem

HISTORY_COLUMNS = ("iteration", "best", "mean", "evaluations")
#: the ``per_scenario`` column, under one-failure with the residual measure, of the largest
#: residual over the loss of each one of the links (what a requirement is checked against)
AFTER_ANY_FAILURE = "residual_after_any_failure"


@dataclass(frozen=True)
class SearchResult:
    """Outcome of one placement search.

    ``links``: rod ids of the chosen set, sorted; ``positions``: their candidate positions
    (ascending); ``objective``: the aggregate value (of the ``measure``); ``per_scenario``:
    DataFrame of β indexed by (configuration, load), with a ``residual`` column too when the
    measure is the residual (under ``one-failure``: of the worst failure, and
    :data:`AFTER_ANY_FAILURE` the largest residual over the loss of each link); ``worst``: the
    arg-worst (configuration, load) by the measure;
    ``evaluations``: placements evaluated on all scenarios; ``scenario_evaluations``:
    placement × scenario pairs; ``seconds``: wall time; ``history``: DataFrame with
    columns iteration, best, mean, evaluations (plus method-specific ones); ``info``:
    method-specific facts (nodes explored for bnb, stop reason for ga, ...);
    ``lower_bound``: a value no placement of the problem goes below (up to round-off);
    ``gap``: ``(objective − lower_bound) / objective``, 0 for a proven optimum;
    ``standard_error``: with force or stroke limits and random load sets the objective is a
    Monte Carlo estimate (:mod:`placement.search.objective.sampled`, the sample
    ``scenarios.monte_carlo``) and this its standard error, with ``per_scenario`` columns
    ``beta_standard_error`` (and ``<measure>_standard_error``); None: the value is exact.
    """

    method: str
    u: int
    links: tuple[str, ...]
    positions: np.ndarray
    objective: float
    per_scenario: pd.DataFrame
    worst: tuple[str, str]
    evaluations: int
    scenario_evaluations: int
    seconds: float
    history: pd.DataFrame
    info: dict = field(default_factory=dict)
    message: str = ""
    lower_bound: float = 0.0
    gap: float = 1.0
    measure: str = "ratio"
    standard_error: float | None = None

    def per_scenario_dict(self) -> dict[tuple[str, str], float]:
        """``{(configuration, load): value}`` of the measure (β for the ratio)."""
        column = "beta" if self.measure == "ratio" else self.measure
        return {key: float(v) for key, v in self.per_scenario[column].items()}


def make_result(problem: Problem, method: str, positions, objective: Objective, started: float,
                history, info: dict | None = None, message: str = "",
                lower_bound: float | None = None) -> SearchResult:
    """Assemble a :class:`SearchResult` for ``positions``; counts come from ``objective``.

    The per-scenario values are recomputed here (not counted as search evaluations).
    ``lower_bound``: the method's own bound on the optimum (its value when it proved it);
    None: the problem's root bound, computed after the wall time is taken, so that
    ``seconds`` stays the search's own.
    """
    sc = problem.scenarios
    positions = np.sort(np.asarray(positions, dtype=np.intp))
    report = problem.objective().evaluate(positions[None, :], per_scenario=True)
    beta = report.beta[0]
    index = pd.MultiIndex.from_product([sc.configurations, sc.loads], names=["configuration", "load"])
    columns = {"beta": beta.ravel()}
    if problem.measure != "ratio":
        columns[problem.measure] = report.measured[0].ravel()
    if problem.robust != "none" and problem.measure == "residual":
        lost = problem.objective().failures(positions[None, :])[0]          # (u, M, L)
        columns[AFTER_ANY_FAILURE] = problem.objective().measured(lost).max(axis=0).ravel()
    error = None
    if sc.sampled:                                  # a Monte Carlo estimate: its standard error
        X = positions[None, :]
        se = (standard_errors(problem.objective(), X, KERNEL) if report.lost is None
              else failure_errors(problem.objective(), X, report.lost, KERNEL))
        columns["beta_standard_error"] = se[0][0].ravel()
        if problem.measure != "ratio":
            columns[f"{problem.measure}_standard_error"] = se[1][0].ravel()
        error = float(se[2][0])
    per = pd.DataFrame(columns, index=index)
    worst = sc.labels[int(report.worst[0])]
    seconds = time.perf_counter() - started
    value = float(report.values[0])
    bound = min(value, root_bound(problem) if lower_bound is None else float(lower_bound))
    return SearchResult(method=method, u=problem.u,
                        links=tuple(sorted(sc.candidates[i] for i in positions)),
                        positions=positions, objective=value,
                        per_scenario=per, worst=worst, evaluations=objective.evaluations,
                        scenario_evaluations=objective.scenario_evaluations,
                        seconds=seconds, history=history_frame(history),
                        info=dict(info or {}), message=message, lower_bound=bound,
                        gap=relative_gap(value, bound), measure=problem.measure,
                        standard_error=error)


def history_frame(rows) -> pd.DataFrame:
    """History rows (dicts or tuples in HISTORY_COLUMNS order) as a DataFrame."""
    if isinstance(rows, pd.DataFrame):
        return rows.reset_index(drop=True)
    rows = list(rows)
    if rows and isinstance(rows[0], dict):
        return pd.DataFrame(rows)
    return pd.DataFrame(rows, columns=list(HISTORY_COLUMNS))
