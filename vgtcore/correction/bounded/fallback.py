"""The exact per-item fallback of the box QP (:mod:`vgtcore.correction.bounded`).

An item that the vectorized passes did not finish within their cap, or whose face system
was inconsistent (b with a component outside range(A)), is solved alone by the primal
active-set loop with minimum-norm face solves by eigenvalues of the Jacobi-scaled face,
Bland's rule against cycling, and a descent step along the null space on an inconsistent
face (:class:`~vgtcore.correction.bounded.errors.BoxQPError` when no bound stops it).
"""

from __future__ import annotations

import numpy as np

from .errors import BoxQPError
from .kernels import kkt_scale, step_to_box
from .tolerances import FALLBACK_PASSES, RANK_TOL


def face_solve(A_FF: np.ndarray, r: np.ndarray, D: np.ndarray):
    """Minimum-norm ``x`` with ``A_FF x = r`` and a null direction ``n`` of A_FF along which
    the face's q decreases (0 when r lies in range(A_FF)). Rank decisions on the Jacobi-scaled
    ``D A_FF D`` (unit diagonal, eigenvalues ≤ RANK_TOL times the largest are null), so that
    they do not depend on the units of the links, like the pivot test of the batch."""
    w, V = np.linalg.eigh(D[:, None] * A_FF * D[None, :])
    keep = w > RANK_TOL * max(float(w.max(initial=0.0)), 1e-300)
    y = D * r
    Vk, Vn = V[:, keep], V[:, ~keep]
    return D * (Vk @ ((Vk.T @ y) / w[keep])), D * (Vn @ (Vn.T @ y))


def item_active_set(A: np.ndarray, b: np.ndarray, c: np.ndarray, tol: float):
    """One item by the primal active-set loop: minimum-norm face solves (eigenvalues, on the
    Jacobi-scaled face), Bland's rule, a descent step along the null space on an inconsistent
    face. Returns (f, exact): raises BoxQPError when q is unbounded below; if a working set
    comes back (a cycle: only ill-conditioning can make one) or FALLBACK_PASSES run out,
    returns the feasible point of lowest q met and exact = False."""
    u = b.size
    pinned = c == 0
    d = np.diagonal(A)
    D = np.where(d > 0, 1.0 / np.sqrt(np.where(d > 0, d, 1.0)), 1.0)  # Jacobi scaling
    s = pinned.astype(np.int8)
    f = np.zeros(u)
    cz = np.where(np.isfinite(c), c, 0.0)
    seen = set()
    best = (0.0, f)
    for _ in range(FALLBACK_PASSES):
        F = np.flatnonzero(s == 0)
        fB = s * cz
        r = -(b[F] + A[F] @ fB)
        x, n = face_solve(A[np.ix_(F, F)], r, D[F])
        sigma = float(kkt_scale(A[:, :, None], b[:, None], f[:, None])[0])
        if np.abs(r - A[np.ix_(F, F)] @ x).max(initial=0.0) > tol * sigma and n.any():
            dvec = np.zeros(u)                                   # inconsistent: go down n
            dvec[F] = np.where(np.abs(n) > 1e-14 * np.abs(n).max(), n, 0.0)
            moving = dvec != 0
            with np.errstate(divide="ignore", invalid="ignore"):
                ratio = np.where(moving, (np.where(dvec > 0, c, -c) - f)
                                 / np.where(moving, dvec, 1.0), np.inf)
            t = ratio.min()
            if not np.isfinite(t):
                raise BoxQPError("box_qp: q is unbounded below (b has a component outside "
                                 "range(A) along links without a limit)")
            block = moving & (ratio <= t)
            f = np.where(block, np.where(dvec > 0, c, -c), f + t * dvec)
            s = np.where(block, np.sign(dvec).astype(np.int8), s)
            continue
        p = fB.astype(float)
        p[F] = x
        over = (s == 0) & (np.abs(p) > c)
        if over.any():
            f, s = (a[:, 0] for a in step_to_box(f[:, None], p[:, None], over[:, None], c[:, None],
                                           s[:, None]))
            continue
        f = p
        value = 0.5 * f @ A @ f + b @ f
        if value < best[0]:
            best = (value, f)
        grad = A @ f + b
        sigma = float(kkt_scale(A[:, :, None], b[:, None], f[:, None])[0])
        viol = (s != 0) & ~pinned & (s * grad > tol * sigma)
        if not viol.any():
            return f, True
        key = s.tobytes()
        if key in seen:                                          # a cycle
            break
        seen.add(key)
        s[np.flatnonzero(viol)[0]] = 0                           # Bland: smallest index
    return best[1], False

