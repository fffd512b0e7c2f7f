"""The batched kernels of the box QP (:mod:`vgtcore.correction.bounded`), batch-last.

The semidefinite Cholesky face solve (:func:`sd_solve`), ``A x`` (:func:`matvec`), the scale σ
of the relative KKT test (:func:`kkt_scale`, :func:`kkt`, :func:`kkt_tests`) and the step to the box
(:func:`step_to_box`): what the vectorized passes, the per-item fallback and the minimum-norm stage
share. Arrays are batch-last: A (u, u, m), vectors (u, m).
"""

from __future__ import annotations

import numpy as np


def sd_solve(A: np.ndarray, r: np.ndarray, free, threshold_tol: float, floor):
    """``M x = r`` for a batch of PSD systems, batch-last: A (u, u, m), r (u, m).

    M is A on the ``free`` links (u, m) and the identity on the others (``free=None``: all
    free); r must be 0 off the free links. Semidefinite Cholesky ``M = L Lᵀ``, right-looking
    on the packed lower triangle (u(u+1)/2 rows of m, so one copy of half of A), with the
    forward solve folded in: a pivot d_k not above ``max(threshold_tol · M_kk, floor)``
    drops column k (its column of L and x_k are 0), then back substitution.
    Returns x (u, m), the pivots (u, m), the dropped mask (u, m) and diag(M) (u, m).
    """
    u, m = r.shape
    rows, cols = tril(u)
    W = A[rows, cols]                                        # packed lower triangle (T, m)
    start = np.arange(u) * (np.arange(u) + 1) // 2          # row of (j, 0) in W
    dpos = start + np.arange(u)                              # rows of W holding M_kk
    if free is not None:
        w = free.astype(float)
        for j in range(u):                                   # zero the rows and columns off F
            row = W[start[j]:start[j] + j + 1]
            row *= w[j]
            row *= w[: j + 1]
        W[dpos] = np.where(free, A[np.arange(u), np.arange(u)], 1.0)
    Md = W[dpos]
    threshold = np.maximum(threshold_tol * Md, floor)
    y = r.copy()
    inv = np.empty((u, m))
    pivots = np.empty((u, m))
    tmp = np.empty((u, m))
    L = []
    for k in range(u):
        d = W[start[k] + k]
        pivots[k] = d
        keep = d > threshold[k]
        rk = np.divide(1.0, np.sqrt(np.where(keep, d, 1.0)), out=np.zeros(m), where=keep)
        inv[k] = rk
        y[k] *= rk
        col = W[start[k + 1:] + k] * rk                      # column k of L, below the pivot
        L.append(col)
        for j in range(k + 1, u):                            # trailing lower triangle, row j
            t = tmp[: j - k]
            np.multiply(col[j - k - 1], col[: j - k], out=t)
            W[start[j] + k + 1:start[j] + j + 1] -= t
        if k + 1 < u:
            np.multiply(col, y[k], out=tmp[: u - k - 1])
            y[k + 1:] -= tmp[: u - k - 1]
    x = np.empty((u, m))
    for k in range(u - 1, -1, -1):
        if k + 1 < u:
            np.multiply(L[k], x[k + 1:], out=tmp[: u - k - 1])
            x[k] = (y[k] - tmp[: u - k - 1].sum(axis=0)) * inv[k]
        else:
            x[k] = y[k] * inv[k]
    return x, pivots, inv == 0, Md


def tril(u: int):
    """Row and column indices of the lower triangle, row by row: (j, 0), (j, 1) … (j, j)."""
    rows, cols = np.tril_indices(u)
    return rows, cols


def matvec(A: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``A x`` batch-last: A (u, u, m), x (u, m)."""
    return np.einsum("ijm,jm->im", A, x)


def kkt_scale(AT: np.ndarray, bT: np.ndarray, f: np.ndarray) -> np.ndarray:
    """σ (m,) = ``max_j (|b_j| + Σ_k |A_jk f_k|)``, at least 1e-300; row by row (no ``|A|`` copy)."""
    af = np.abs(f)
    sigma = np.full(f.shape[1], 1e-300)
    for j in range(AT.shape[0]):
        np.maximum(sigma, np.abs(bT[j]) + np.einsum("km,km->m", np.abs(AT[j]), af), out=sigma)
    return sigma


def kkt(grad, f, c, sigma) -> np.ndarray:
    """Relative KKT residual (m,) from γ, f, c (u, m) and σ (m,) (see :func:`kkt_residual`)."""
    upper = f >= c
    lower = f <= -c
    stat = np.where(upper & lower, 0.0,
                    np.where(upper, np.maximum(grad, 0.0),
                             np.where(lower, np.maximum(-grad, 0.0), np.abs(grad))))
    infeasible = np.maximum(np.abs(f) - c, 0.0).max(axis=0)
    size = np.maximum(np.abs(f).max(axis=0), 1e-300)
    return np.maximum(stat.max(axis=0) / sigma, infeasible / size)


def step_to_box(f, p, over, c, s):
    """Step from f towards p (u, m) up to the first bound that blocks; add the blocking ones.

    ``over`` marks the free links that p puts outside their limits. Returns (f, s).
    """
    d = p - f
    target = np.where(p > 0, c, -c)
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = np.where(over, (np.where(over, target, 0.0) - f) / np.where(over, d, 1.0), np.inf)
    alpha = np.clip(ratio.min(axis=0), 0.0, 1.0)
    block = over & (ratio <= alpha)
    fin = np.isfinite(c)
    cz = np.where(fin, c, 0.0)
    f = np.where(block, target, f + alpha * d)
    f = np.where(fin, np.clip(f, -cz, cz), f)
    s = np.where(block, np.sign(p).astype(np.int8), s)
    return f, s


def kkt_tests(A, b, p, s, free, pin, tol, relaxed=None, relaxed_tol=None):
    """The KKT tests of face solutions p (u, k) with working set s: ``vals`` (u, k) the
    multiplier test s_j γ_j on the working bounds (−inf elsewhere), ``viol`` (u, k) where it
    is above ``tol · σ``, ``stuck`` (k,) where stationarity on the free set fails
    (``relaxed`` (u, k): links whose stationarity is tested at ``relaxed_tol`` instead).

    σ (:func:`kkt_residual`) needs ``|A| |p|``; it lies between ``σ_lo = max_j (|b_j| +
    A_jj |p_j|)`` and ``σ_hi = max_j |b_j| + max_j √A_jj Σ_k √A_kk |p_k|`` (``|A_jk| ≤
    √(A_jj A_kk)``), both O(u) per item, so σ itself is formed only for the items with a test
    value between ``tol σ_lo`` and ``tol σ_hi`` (where the choice decides).
    """
    u = b.shape[0]
    grad = matvec(A, p) + b
    vals = np.where(~free & ~pin, s * grad, -np.inf)
    stat = np.where(free & ~pin, np.abs(grad), 0.0)
    if relaxed is not None:
        stat = np.where(relaxed, stat * (tol / relaxed_tol), stat)
    diag = np.arange(u)
    d = A[diag, diag]
    ab, ap = np.abs(b), np.abs(p)
    lo = np.maximum((ab + d * ap).max(axis=0), 1e-300)
    root = np.sqrt(d)
    hi = ab.max(axis=0) + root.max(axis=0) * (root * ap).sum(axis=0)
    test = np.maximum(vals, stat)
    sigma = lo
    grey = ((test > tol * lo) & (test <= tol * hi)).any(axis=0)
    if grey.any():
        k = np.flatnonzero(grey)
        sigma = lo.copy()
        sigma[k] = kkt_scale(np.take(A, k, axis=2), b[:, k], p[:, k])
    limit = tol * sigma
    return vals, vals > limit, (stat > limit).any(axis=0)

