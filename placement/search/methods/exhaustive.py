"""Exhaustive enumeration: every C(c, u) placement, a group of blocks a step.

The sets are enumerated in lexicographic order in blocks of about :data:`BLOCK` sets (a
prefix of u − 2 rods and every pair after it); a step evaluates :data:`GROUP` blocks in
parallel (joblib), each one vectorized. Blocks do not depend on ``n_jobs`` and ties go to the
lexicographically first set, so the answer never depends on the parallel setting. The result
is the certified optimum: its ``lower_bound`` is its own value (gap 0).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from placement.errors import PlacementError
from placement.parallel import parallel_map
from placement.search.driver import SearchMethod
from placement.search.options import check_options, option
from placement.search.problem import Problem
from placement.search.resources import Demand
from placement.search.state import RunState

#: default largest C(c, u) that the method agrees to enumerate
EXHAUSTIVE_LIMIT = 5_000_000
#: placements per enumeration block (a joblib task)
BLOCK = 250_000
#: blocks evaluated per step (in parallel)
GROUP = 8


@dataclass(frozen=True)
class ExhaustiveOptions:
    """Options of the ``"exhaustive"`` method."""

    limit: int = option(EXHAUSTIVE_LIMIT, "int", lower=1,
                        doc="largest C(c, u) enumerated (refused above)")
    block: int = option(BLOCK, "int", lower=1, doc="placements per block (a parallel task)")

    def __post_init__(self):
        check_options(self, "exhaustive", PlacementError)


def _check_total(c: int, u: int, limit: int) -> None:
    """Refuse C(c, u) placements above ``limit`` (the option that raises it named)."""
    total = math.comb(c, u)
    if total > limit:
        raise PlacementError(f"exhaustive search over C({c}, {u}) = {total:,} placements "
                             f"exceeds the limit of {limit:,} (raise it with limit=..., or "
                             f"use method 'bnb' or 'ga')")


def _pairs(c: int) -> tuple[np.ndarray, np.ndarray]:
    """All pairs i < j < c in lexicographic order (n, 2) and ``start[a]``: first pair with i ≥ a."""
    i, j = np.triu_indices(c, k=1)
    pairs = np.column_stack([i, j]).astype(np.intp)
    start = np.searchsorted(i, np.arange(c + 1))
    return pairs, start


def _prefix_blocks(c: int, u: int, block: int) -> list[np.ndarray]:
    """Lexicographic prefixes (first u−2 elements) grouped into blocks of about ``block`` sets."""
    k = u - 2
    if k <= 0:
        return [np.zeros((1, 0), dtype=np.intp)]
    prefixes = np.array(list(itertools.combinations(range(c - 2), k)), dtype=np.intp)
    tail = c - 1 - prefixes[:, -1]
    counts = tail * (tail - 1) // 2
    cum = np.cumsum(counts)
    cuts = np.searchsorted(cum, np.arange(block, int(cum[-1]), block), side="left") + 1
    return [p for p in np.split(prefixes, np.unique(cuts)) if p.size]


def _expand(prefixes: np.ndarray, c: int, u: int) -> np.ndarray:
    """Every set of size u that extends one of ``prefixes`` (n, u−2) by a pair, lex order."""
    if u == 1:
        return np.arange(c, dtype=np.intp)[:, None]
    pairs, start = _pairs(c)
    if prefixes.shape[1] == 0:
        return pairs
    first = start[prefixes[:, -1] + 1]
    counts = pairs.shape[0] - first
    offsets = np.cumsum(counts) - counts
    rows = np.repeat(np.arange(prefixes.shape[0]), counts)
    idx = np.arange(int(counts.sum())) - offsets[rows] + first[rows]
    return np.hstack([prefixes[rows], pairs[idx]])


def _exhaustive_block(problem: Problem, prefixes: np.ndarray):
    """(best value, best set, evaluations, scenario evaluations) of one block (joblib task)."""
    objective = problem.objective()
    X = _expand(prefixes, problem.n_candidates, problem.u)
    if problem.constrained:
        X = X[problem.feasible(X)]
    if X.shape[0] == 0:
        return np.inf, None, 0, 0
    values = objective(X)
    k = int(np.argmin(values))
    return float(values[k]), X[k], objective.evaluations, objective.scenario_evaluations


class Exhaustive(SearchMethod):
    """Every feasible placement; refused when C(c, u) exceeds ``limit`` (raise it to go on)."""

    name = "exhaustive"
    Options = ExhaustiveOptions

    @classmethod
    def demand(cls, options, u, n_candidates, n_configurations, n_loads) -> Demand:
        """Every C(c, u) placement; more than the ``limit`` option is refused here, so that a
        study is refused before any work."""
        _check_total(n_candidates, u, options.limit)
        return Demand(evaluations=math.comb(n_candidates, u))

    def __init__(self, problem, options=None, n_jobs=None):
        super().__init__(problem, options, n_jobs)
        c, u = problem.n_candidates, problem.u
        self.total = math.comb(c, u)
        try:
            _check_total(c, u, self.options.limit)
        except PlacementError as exc:
            raise PlacementError(f"{problem.scenarios.source}: {exc}") from None
        self.blocks = _prefix_blocks(c, u, self.options.block)
        self.max_steps = -(-len(self.blocks) // GROUP)

    def start(self, seed) -> RunState:
        return RunState(data={"next": np.array(0)})

    def advance(self, state: RunState) -> RunState:
        objective = self.counted(state)
        first = int(state.data["next"])
        group = self.blocks[first:first + GROUP]
        parts = parallel_map(_exhaustive_block, [(self.problem, p) for p in group],
                             n_jobs=self.n_jobs)
        best, value, rows = state.best, state.value, []
        for k, (v, X, n_eval, n_scen) in enumerate(parts):
            objective.evaluations += n_eval
            objective.scenario_evaluations += n_scen
            if v < value:
                best, value = X, v
            rows.append((first + k + 1, value, np.nan, objective.evaluations))
        left = first + len(group) < len(self.blocks)
        return state.advanced(objective, rows, best=best, value=value,
                              data={"next": np.array(first + len(group))},
                              message="" if left else f"all {objective.evaluations:,} "
                                                      f"feasible placements evaluated")

    def result_info(self, state, seq) -> dict:
        return {"placements": self.total, "blocks": len(self.blocks)}

    def lower_bound(self, state) -> float:
        return state.value   # every feasible placement was evaluated
