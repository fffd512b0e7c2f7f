"""One failed link with force or stroke limits: the bounded correction of every S \\ {k}.

Without limits the objective gets the u values of a placement with one link lost from the
factorization of the intact one (Schur complements, :mod:`placement.search.objective.failures`).
Those are values of the *unbounded* correction; with limits a lost link is a passive rod (it
gives no force) and the others keep their bounds, so the value of S with link k lost is the
bounded correction of S \\ {k} — a box QP on the u − 1 links left, with their bounds —

    value(S) = max_k  aggregate_s measure(β*_s(S \\ {k})),

β*_s the bounded β of eq 27 (:mod:`placement.search.objective.bounded`; with random load sets
its Monte Carlo estimate, :mod:`placement.search.objective.sampled`). There is no downdate of a
box QP, so the u smaller placements of every placement are evaluated as placements, through
the objective's own bounded path, in one batched call (P·u placements of u − 1 links); a
placement of one link loses everything (β = 1 wherever there is something to correct).
Adding a link never raises the value (each S ∪ {j} \\ {k} contains S \\ {k}, and f_j = 0 is
feasible), so monotonicity and the pool bounds built on it hold with limits too
(``docs/bounds.md``).

The functions take the :class:`~placement.search.objective.batched.Objective` and return plain
arrays; the objective counts a placement's evaluation once, whatever the u smaller ones cost.
"""

from __future__ import annotations

import numpy as np

from placement.search.objective.failures import worst_failure


def smaller_placements(X: np.ndarray) -> np.ndarray:
    """(P, u, u − 1): row p with its link k left out, for every k (order kept)."""
    P, u = X.shape
    keep = np.array([[j for j in range(u) if j != k] for k in range(u)],
                    dtype=np.intp).reshape(u, u - 1)
    return X[:, keep]


def lost_betas(objective, X: np.ndarray) -> np.ndarray:
    """β (P, u, M, L) of the placements X (P, u) with each of their links lost in turn, each
    the bounded correction of the links left (not counted: the caller counts)."""
    P, u = X.shape
    M, L = objective.M, objective.L
    if u == 1:
        return np.broadcast_to(np.where(objective.scenarios.twoV > 0, 1.0, 0.0),
                               (P, 1, M, L)).copy()
    counts = objective.evaluations, objective.scenario_evaluations
    smaller = smaller_placements(X).reshape(P * u, u - 1)
    beta = objective.evaluate(smaller, per_scenario=True, intact=True).beta
    objective.evaluations, objective.scenario_evaluations = counts
    return beta.reshape(P, u, M, L)


def bounded_failures(objective, X: np.ndarray, per_scenario: bool):
    """``(values (P,), worst (P,), beta, lost (P,), measured)`` of the placements X (P, u)
    under ``one-failure`` with limits (module docstring): the worst lost link by the
    aggregate of the measure (first on ties), its arg-worst flat scenario and, when
    ``per_scenario``, its β and measure (P, M, L) (else None). Counted as P evaluations."""
    P, u = X.shape
    M, L = objective.M, objective.L
    counts = objective.evaluations, objective.scenario_evaluations
    if per_scenario or u == 1:
        beta = lost_betas(objective, X)
        values, lost, chosen, worst = worst_failure(beta, objective.aggregate, objective.measured)
        measured = objective.measured(chosen) if per_scenario else None
        out = (values, worst, chosen if per_scenario else None, lost, measured)
    else:
        smaller = smaller_placements(X).reshape(P * u, u - 1)
        ev = objective.evaluate(smaller, intact=True)    # the exact aggregate of each
        per_link = ev.values.reshape(P, u)
        lost = np.argmax(per_link, axis=1)
        rows = np.arange(P)
        out = (per_link[rows, lost], ev.worst.reshape(P, u)[rows, lost], None, lost, None)
    objective.evaluations = counts[0] + P
    objective.scenario_evaluations = counts[1] + P * M * L
    return out
