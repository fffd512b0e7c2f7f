"""The minimum-norm stage of the box QP (:mod:`vgtcore.correction.bounded`).

Where A over the unpinned links is singular the optimal forces are not unique; this stage
projects the origin onto the optimal set (a least-distance problem over the null space of
the links inside their limits), by a vectorized primal active-set loop, with
Lawson & Hanson's reduction to NNLS per item as its fallback, then polishes the point by one
more minimum-norm face solve. The moves stay in null(A_ZZ), so q, γ and the KKT conditions
are unchanged.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import nnls

from .kernels import kkt_scale, sd_solve, step_to_box
from .tolerances import PIVOT_TOL, RANK_TOL


def min_norm_stage(AT, bT, cT, f, tol, cap):
    """Minimum-norm optimum of singular items (:mod:`vgtcore.correction.bounded`). Batch-last (u, ·, m).

    Returns (f (u, m), passes, items finished per item).
    """
    u, m = bT.shape
    grad = np.einsum("ijm,jm->im", AT, f) + bT
    Z = (cT > 0) & (np.abs(grad) <= tol * kkt_scale(AT, bT, f))
    A = AT.transpose(2, 0, 1)                                    # (m, u, u)
    N = null_basis(A, Z.T)                                      # (m, u, u)
    P = np.einsum("mik,mjk->ijm", N, N) * (Z[:, None] & Z[None, :])             # (u, u, m)
    x0 = f - np.einsum("ijm,jm->im", P, f)
    x = f.copy()
    t = np.zeros((u, m), dtype=np.int8)
    todo = np.arange(m)
    passes = 0
    while todo.size and passes < cap:
        passes += 1
        Pw, x0w, xw, tw, c = P[:, :, todo], x0[:, todo], x[:, todo], t[:, todo], cT[:, todo]
        W = tw != 0
        rhs = np.where(W, tw * np.where(W, c, 0.0) - x0w, 0.0)
        if W.any():
            y, _, _, _ = sd_solve(Pw, rhs, W, PIVOT_TOL, 0.0)
            y = np.where(W, y, 0.0)
            p = x0w + np.einsum("ijm,jm->im", Pw, y)
            p = np.where(W, tw * np.where(W, c, 0.0), p)
        else:
            y = rhs
            p = x0w
        over = ~W & (np.abs(p) > c)
        out = over.any(axis=0)
        finished = np.zeros(todo.size, dtype=bool)
        if out.any():
            xn, tn = step_to_box(xw[:, out], p[:, out], over[:, out], c[:, out], tw[:, out])
            x[:, todo[out]] = xn
            t[:, todo[out]] = tn
        inside = np.flatnonzero(~out)
        if inside.size:
            x[:, todo[inside]] = p[:, inside]
            viol = np.where(W[:, inside], tw[:, inside] * y[:, inside], -np.inf)
            worst = viol.argmax(axis=0)
            size = np.maximum(np.abs(p[:, inside]).max(axis=0), 1e-300)
            release = viol[worst, np.arange(inside.size)] > tol * size
            t[worst[release], todo[inside[release]]] = 0
            finished[inside] = ~release
        todo = todo[~finished]
    for i in todo:
        x[:, i] = item_min_norm(x0[:, i], N[i][:, np.abs(N[i]).max(axis=0) > 0], Z[:, i],
                                 cT[:, i])
    return polish(A, bT, cT, x), passes, todo.size


def polish(A, bT, cT, x):
    """The minimum-norm optimum is the minimum-norm solution of its own face: solve that
    face again, ``x_F = −A_FF⁺ (b_F + A_FB x_B)`` with F the links strictly inside their
    limits, and keep it where it is feasible. This removes what the projection loop let into
    range(A) (it adds P-columns weighted by y, and y can be large when P_WW is
    ill-conditioned), so stationarity holds to round-off again.
    A (m, u, u) batch-first; bT, cT, x (u, m). Returns x (u, m)."""
    F = (np.abs(x) < cT).T                                      # (m, u)
    D, w, V, null = scaled_eigh(A, F)
    xB = np.where(F, 0.0, x.T)
    r = np.where(F, -(bT.T + np.einsum("mij,mj->mi", A, xB)), 0.0)
    inv = np.divide(1.0, w, out=np.zeros_like(w), where=~null)
    p = D * np.einsum("mik,mk,mjk,mj->mi", V, inv, V, D * r)   # a solution of the face
    N = null_basis(A, F, (D, w, V, null))
    p -= np.einsum("mik,mjk,mj->mi", N, N, p)                   # its minimum-norm one
    p = np.where(F, p, x.T).T
    good = (np.abs(p) <= cT * (1 + 1e-12)).all(axis=0)
    return np.where(good, np.clip(p, -cT, cT), x)


def scaled_eigh(A, mask):
    """Eigen-decomposition of the Jacobi-scaled ``D A D`` (D = diag(A)^−½, 1 where A_jj = 0)
    on mask×mask, identity elsewhere; A (m, u, u), mask (m, u). Returns (D (m, u), w, V,
    null (m, u): eigenvalues ≤ RANK_TOL times the largest). Scaled, the rank decision does
    not depend on the units of the links (as the pivot test relative to A_kk)."""
    u = A.shape[-1]
    d = np.diagonal(A, axis1=1, axis2=2)
    D = np.where(d > 0, 1.0 / np.sqrt(np.where(d > 0, d, 1.0)), 1.0)
    M = A * (D * mask)[:, :, None] * (D * mask)[:, None, :]
    diag = np.arange(u)
    M[:, diag, diag] = np.where(mask, d * D * D, 1.0)
    w, V = np.linalg.eigh(M)
    null = w <= RANK_TOL * np.maximum(w.max(axis=1, keepdims=True), 1e-300)
    return D, w, V, null


def null_basis(A, mask, eig=None):
    """Orthonormal basis of null(A_FF), F = mask (m, u), in the links' own units: the null
    vectors of the scaled matrix (:func:`scaled_eigh`) times D, orthonormalized by QR with
    the null columns first. Returns N (m, u, u) whose first dim-null columns are the basis
    and whose other columns are 0."""
    D, _, V, null = scaled_eigh(A, mask) if eig is None else eig
    u = A.shape[-1]
    order = np.argsort(~null, axis=1, kind="stable")
    Y = np.take_along_axis(D[:, :, None] * V * null[:, None, :], order[:, None, :], axis=2)
    Q = np.linalg.qr(Y)[0]
    return Q * (np.arange(u) < null.sum(axis=1)[:, None])[:, None, :]


def item_min_norm(x0: np.ndarray, N: np.ndarray, Z: np.ndarray, c: np.ndarray) -> np.ndarray:
    """The point of ``{x0 + N z} ∩ box`` nearest the origin, by Lawson & Hanson's reduction of
    least distance to NNLS (*Solving Least Squares Problems*, ch. 23): ``min |z| s.t. G z ≥ h``."""
    N = np.where(Z[:, None], N, 0.0)
    rows = Z & np.isfinite(c) & (np.abs(N).max(axis=1, initial=0.0) > 0)
    k = N.shape[1]
    if k == 0 or not rows.any():
        return x0
    G = np.vstack([-N[rows], N[rows]])
    h = np.concatenate([x0[rows] - c[rows], -c[rows] - x0[rows]])
    E = np.vstack([G.T, h[None, :]])
    e = np.zeros(k + 1)
    e[-1] = 1.0
    y, _ = nnls(E, e, maxiter=50 * E.shape[1])
    res = E @ y - e
    z = -res[:k] / res[k] if res[k] != 0 else np.zeros(k)
    return np.clip(x0 + N @ z, -c, c)
