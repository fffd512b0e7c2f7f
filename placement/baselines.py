"""Baselines: greedy forward selection, exchange (swap) descent, best of N random sets.

* :func:`greedy` adds, u times, the link that lowers the objective most (all candidates of a
  step in one batched evaluation). Adding a link never raises any β_s, so every step is a
  descent, but the result is in general not optimal.
* :func:`exchange` (the "swap" of greedy+swap, also the GA's polish): from a placement,
  evaluate every single swap (one link out, one candidate in) in one batch and take the best
  while it improves strictly. It ends in a placement that no single swap improves.
* :func:`random_search` is the null baseline: the best of N uniformly random placements,
  N by default the GA's evaluation budget.
"""

from __future__ import annotations

import time

import numpy as np

from .scenarios import PlacementError
from .search import Problem, SearchResult, make_result

#: random placements evaluated per batch by :func:`random_search`
RANDOM_BATCH = 8192


def forward_selection(problem: Problem, objective, start=()) -> tuple[np.ndarray, list]:
    """Greedy completion of ``start`` to u links; returns (positions, history rows)."""
    chosen = [int(i) for i in start]
    rows = []
    while len(chosen) < problem.u:
        pool = problem.allowed(chosen)
        X = np.sort(np.column_stack([np.tile(chosen, (pool.size, 1)).astype(np.intp), pool]), axis=1)
        values = objective(X)
        best = int(np.argmin(values))
        chosen = X[best].tolist()
        rows.append((len(rows) + 1, float(values[best]), float(values.mean()), objective.evaluations))
    return np.array(sorted(chosen), dtype=np.intp), rows


def exchange(problem: Problem, objective, positions, value: float | None = None,
             first_iteration: int = 1) -> tuple[np.ndarray, float, list]:
    """Best-improvement swap descent from ``positions``; returns (positions, value, rows)."""
    S = np.sort(np.asarray(positions, dtype=np.intp))
    if value is None:
        value = objective.value(S)
    rows = []
    u = S.size
    while True:
        outside = np.setdiff1d(np.arange(problem.n_candidates), S)
        X = np.repeat(S[None, :], u * outside.size, axis=0)
        X[np.arange(X.shape[0]), np.repeat(np.arange(u), outside.size)] = np.tile(outside, u)
        X = np.sort(X, axis=1)
        X = X[problem.feasible(X)]
        if X.shape[0] == 0:
            break
        values = objective(X)
        best = int(np.argmin(values))
        rows.append((first_iteration + len(rows), float(min(values[best], value)),
                     float(values.mean()), objective.evaluations))
        if not values[best] < value:
            break
        S, value = X[best], float(values[best])
    return S, float(value), rows


def greedy(problem: Problem, seed=None, n_jobs=None) -> SearchResult:
    """Forward selection (deterministic; ``seed`` and ``n_jobs`` are not used)."""
    started = time.perf_counter()
    objective = problem.objective()
    S, rows = forward_selection(problem, objective)
    return make_result(problem, "greedy", S, objective, started, rows)


def greedy_swap(problem: Problem, seed=None, n_jobs=None) -> SearchResult:
    """Forward selection, then exchange until no single swap improves."""
    started = time.perf_counter()
    objective = problem.objective()
    S, rows = forward_selection(problem, objective)
    greedy_value = rows[-1][1]
    S, value, more = exchange(problem, objective, S, greedy_value, first_iteration=len(rows) + 1)
    return make_result(problem, "greedy+swap", S, objective, started, rows + more,
                       info={"greedy_objective": greedy_value, "swaps": max(len(more) - 1, 0)})


def random_search(problem: Problem, seed=None, n_jobs=None, samples: int | None = None) -> SearchResult:
    """Best of ``samples`` random placements (default: the GA's default evaluation budget)."""
    from .ga import evaluation_budget
    started = time.perf_counter()
    samples = evaluation_budget() if samples is None else int(samples)
    if samples < 1:
        raise PlacementError(f"random search needs at least one sample, got {samples}")
    seq = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
    rng = np.random.default_rng(seq)
    objective = problem.objective()
    best, best_value, rows = None, np.inf, []
    for start in range(0, samples, RANDOM_BATCH):
        X = problem.random_placements(min(RANDOM_BATCH, samples - start), rng)
        values = objective(X)
        k = int(np.argmin(values))
        if values[k] < best_value:
            best, best_value = X[k], float(values[k])
        rows.append((len(rows) + 1, best_value, float(values.mean()), objective.evaluations))
    return make_result(problem, "random", best, objective, started, rows,
                       info={"samples": samples, "seed_entropy": seq.entropy})
