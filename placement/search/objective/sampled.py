"""Force/stroke limits with random load sets: a seeded Monte Carlo estimate of the pooled β.

Without limits a random load set's β is the pooled ratio of expectations ``E[v] / E[V]``,
in closed form over its load columns (:mod:`placement.search.scenarios`). With limits each
realization's correction is a box QP, and the expectation of its optimum has no closed form.
The objective then estimates the same ratio from the realizations of
:mod:`placement.search.realizations` (``n`` per random set, seeded, the same for every
placement — common random numbers, so that the search compares placements on one sample —
and for every configuration and process):

    β̂_s(S) = 1 − Σ_i q*_{s,i}(S) / Σ_i 2V_{s,i},

``q*_{s,i} = −2 min_{|f| ≤ b} (½ fᵀ Φ_SS f + g_{s,i,S}ᵀ f)`` the bounded reduction of
realization i (its unbounded one where no limit binds: the forces ``−Φ_SS⁺ g`` of the same
semidefinite factorization are inside the box), ``2V_{s,i}`` its initial measure — the ratio
of the sample means that :func:`vgtcore.correction.random_errors.monte_carlo` reports. Fixed
load sets of the same scenario set are one column each and get the bounded β of
:mod:`placement.search.objective.bounded` exactly. Every item of every chunk is solved (the
worst-case shortcut of the fixed sets bounds one column, not a pooled sum).

The factorization is the objective's own (its semidefinite Cholesky and pivot thresholds,
handed over as ``kernel`` = ``(semidefinite_reduction, pivot_threshold)`` by
:mod:`~placement.search.objective.batched`, which imports this module).

The estimate has a sampling error. :func:`standard_errors` gives, per scenario, the delta
method's standard error of the ratio, ``SE = s_d √n / Σ_i 2V_i`` with ``s_d`` the sample
standard deviation of ``d_i = 2v_i − β̂ 2V_i``, and for the aggregate: under the worst case
the standard error of the worst scenario's estimate (the maximum of estimates is biased
upwards where scenarios are within a few standard errors of each other, which it does not
include), under the mean that of the mean of the estimates (the realizations of all
scenarios paired by their index). The residual measure's standard error is the ratio's
times the measure's derivative (the delta method again).
"""

from __future__ import annotations

import numpy as np

from placement.search.objective.bounded import forces_from_factor
from vgtcore.correction.bounded import box_qp_values


def blocks(scenarios, X: np.ndarray) -> np.ndarray:
    """Φ_SS (u, u, P, M) of the placements X (P, u)."""
    cols = X.T
    if not scenarios.lazy:
        return scenarios.Phi[:, cols[:, None, :], cols[None, :, :]].transpose(1, 2, 3, 0)
    if cols.shape[0] == 1:
        return scenarios.diagonal().T[cols[0]][None, None]
    return scenarios.Phi.gather(cols)


def reductions(objective, X: np.ndarray, kernel) -> np.ndarray:
    """q (P, M, C'): the bounded reduction of every realized column (module docstring) of
    the placements X (P, u), by chunks of placements and blocks of realized columns that
    keep the temporaries near ``objective.chunk_bytes``; the box QPs are counted in
    ``objective.bounded_items``."""
    semidefinite_reduction, pivot_threshold = kernel
    sc = objective.scenarios
    real = sc.realizations
    P, u = X.shape
    M, C = objective.M, real.n_columns
    out = np.zeros((P, M, C))
    if u == 0 or P == 0:
        return out
    fixed, per_column = 8 * M * 2 * u * u, 8 * M * (3 * u + 2)     # bytes per placement
    budget = objective.chunk_bytes
    if fixed + per_column * C <= budget:
        step, width = max(1, budget // (fixed + per_column * C)), C
    else:
        step, width = 1, max(1, (budget - fixed) // per_column)
    starts = sc.column_starts
    for first in range(0, P, step):
        part = X[first:first + step]
        A = blocks(sc, part)                                              # (u, u, n, M)
        g = sc.g[:, :, part].transpose(3, 1, 2, 0)                        # (u, C, n, M)
        threshold = pivot_threshold(A[np.arange(u), np.arange(u)], objective.floor)
        bounds = sc.bounds.T[part.T]                                      # (u, n, M)
        for lo in range(0, C, width):
            hi = min(C, lo + width)
            G = real.realize(g, starts, lo, hi)                           # (u, hi − lo, n, M)
            W = np.concatenate([A, G], axis=1)
            columns = []
            q = semidefinite_reduction(W, u, threshold, columns=columns).transpose(1, 2, 0)
            f = forces_from_factor(columns, u)                            # (u, hi − lo, n, M)
            _bounded(q, A, G, f, bounds)
            objective.bounded_items += int(np.count_nonzero(
                (np.abs(f) > bounds[:, None]).any(axis=0)))
            out[first:first + part.shape[0], :, lo:hi] = q
    return out


#: entries of the gathered blocks A of one call of the box QP (bounds its memory)
ITEM_ENTRIES = 2**22


def _bounded(q, A, G, f, bounds) -> None:
    """Write into q (n, M, C) the box QP reduction ``−2 q*`` of every (placement,
    configuration, column) whose unbounded forces f (u, C, n, M) leave the box ``bounds``
    (u, n, M) — from the working set the violated bounds give, as
    :func:`~placement.search.objective.bounded.binding_items` does, in calls of at most
    :data:`ITEM_ENTRIES` entries of A (the same A for every column of an item's
    placement and configuration is gathered per item)."""
    u = A.shape[0]
    over = np.abs(f) > bounds[:, None]                                    # (u, C, n, M)
    l, p, m = np.nonzero(over.any(axis=0))
    step = max(1, ITEM_ENTRIES // (u * u))
    for k in range(0, p.size, step):
        i = slice(k, k + step)
        pi, mi, li = p[i], m[i], l[i]
        fo, oo = f[:, li, pi, mi], over[:, li, pi, mi]
        start = np.where(oo, np.sign(fo), 0).astype(np.int8)
        q[pi, mi, li] = -2.0 * box_qp_values(A[:, :, pi, mi], G[:, li, pi, mi],
                                              bounds[:, pi, mi], start, check=False)


def estimates(objective, X: np.ndarray, kernel):
    """(β̂ (P, M, L), q (P, M, C')) of the placements X (P, u): the pooled estimate of every
    scenario and the realized reductions it is made of."""
    real = objective.scenarios.realizations
    q = reductions(objective, X, kernel)
    beta = np.where(objective.scenarios.twoV > 0,
                    1.0 - real.pool(q, axis=2) / real.denominator, 0.0)
    return beta, q


def sampled_evaluate(objective, X: np.ndarray, per_scenario: bool, kernel):
    """``(values, worst, beta, None, measured)`` of the placements X (P, u) (intact): the
    aggregate of the measure of the estimates; β and the measure (P, M, L) when
    ``per_scenario`` (else None). Counted as P evaluations."""
    P = X.shape[0]
    beta = estimates(objective, X, kernel)[0]
    meas = objective.measured(beta)
    flat = meas.reshape(P, -1)
    values = flat.max(axis=1) if objective.aggregate == "max" else flat.mean(axis=1)
    objective.evaluations += P
    objective.scenario_evaluations += P * objective.M * objective.L
    return (values, flat.argmax(axis=1), beta if per_scenario else None, None,
            meas if per_scenario else None)


def _derivative(objective, beta: np.ndarray) -> np.ndarray:
    """d measure / dβ (…, M, L) at ``beta``: 1 for the ratio; for the residual a difference
    quotient (exact for the energy units, 1e-7 relative for the points' square root)."""
    if objective.measure == "ratio":
        return np.ones_like(beta)
    h = 1e-7 * np.maximum(np.abs(beta), 1e-300)
    low = np.maximum(beta - h, 0.0)
    return (objective.measured(beta + h) - objective.measured(low)) / (beta + h - low)


def standard_errors(objective, X: np.ndarray, kernel):
    """Standard errors of the estimates of the placements X (P, u), intact (module
    docstring): ``(of β (P, M, L), of the measure (P, M, L), of the aggregate (P,))``; 0 for
    fixed load sets. Not counted as evaluations."""
    sc = objective.scenarios
    real = sc.realizations
    counts = objective.bounded_items
    beta, q = estimates(objective, X, kernel)
    objective.bounded_items = counts
    P, M, L = beta.shape
    n = real.samples
    slope = _derivative(objective, beta)
    se = np.zeros((P, M, L))
    influence = np.zeros((P, M, L, n))      # n (2v_i − β̂ 2V_i) / Σ 2V: the estimate's terms
    for l, w in enumerate(real.widths):
        if not w:
            continue
        t = real.starts[l]
        twoV = real.column_twoV[None, :, t:t + n]                         # (1, M, n)
        d = twoV * (1.0 - beta[:, :, l, None]) - q[:, :, t:t + n]        # (P, M, n)
        scale = n / real.denominator[None, :, l, None]
        influence[:, :, l] = d * scale
        se[:, :, l] = np.std(d, axis=2, ddof=1) * scale[..., 0] / np.sqrt(n)
    se = np.where(sc.twoV > 0, se, 0.0)
    measure_se = np.abs(slope) * se
    if objective.aggregate == "max":
        worst = objective.measured(beta).reshape(P, -1).argmax(axis=1)
        value_se = measure_se.reshape(P, -1)[np.arange(P), worst]
    else:
        terms = (slope[..., None] * influence).reshape(P, M * L, n).mean(axis=1)   # (P, n)
        value_se = np.std(terms, axis=1, ddof=1) / np.sqrt(n)
    return se, measure_se, value_se


def failure_errors(objective, X: np.ndarray, lost: np.ndarray, kernel):
    """:func:`standard_errors` of the placements X (P, u) with the link ``lost`` (P,) of
    each left out (the worst failure under one-failure); a placement of one link loses
    everything and has no sampling error."""
    P, u = X.shape
    if u == 1:
        zero = np.zeros((P, objective.M, objective.L))
        return zero, zero.copy(), np.zeros(P)
    keep = np.ones(X.shape, dtype=bool)
    keep[np.arange(P), lost] = False
    return standard_errors(objective, X[keep].reshape(P, u - 1), kernel)
