"""The optimal values alone, of a batch held batch-last, from a known working set.

:func:`box_qp_values` is the path of callers that need only ``q*`` of many box QPs whose data
already sit batch-last — the placement objective gathers ``Φ_SS`` as (u, u, n) — and that
know a good first working set: the bounds that the unbounded optimum of eq 25 violates.
Starting there skips the unbounded pass that :func:`~vgtcore.correction.bounded.box_qp` begins with
(the caller has made it already) and the two transposes of the batch-first interface. The
passes, the per-item fallback and the tolerances are those of :func:`box_qp`; the optimal
value is unique, so the minimum-norm stage is not needed and not run.

Each item is solved Jacobi-scaled, ``A' = D A D``, ``b' = D b``, ``c' = c / D`` with
``D = diag(A)^−½`` (1 where A_jj = 0): the value is the same (f = D f'), and every link has a
unit diagonal, so that the pivot and KKT tests treat a link whose column is small — a rod
that barely moves the precision points, 10⁻⁷ of the largest column say — as a link and not as
round-off of the others (unscaled, its pivot falls under the noise floor of the largest
A_jj while its gradient stays above the KKT tolerance, and the item would go to the per-item
fallback, whose face solves are Jacobi-scaled for the same reason). A free link whose pivot
is dropped — dependent on the others to ``PIVOT_TOL`` — needs no stationarity here, as in
the batched objective's own factorization: a nearly dependent link could still lower q by
moving along the near-null direction, by at most its gradient times its bound (a relative
1e-10 or so), and :func:`box_qp` would spend a per-item solve on finding that out.
"""

from __future__ import annotations

import numpy as np

from .active_set import active_set
from .errors import BoxQPError
from .fallback import item_active_set
from .kernels import matvec
from .tolerances import CHUNK_ENTRIES, CHUNK_ITEMS, KKT_TOL, NEWTON_PASSES, NOISE_TOL

#: the relative stationarity tolerance of a free link whose pivot was dropped (module docstring)
DROPPED_TOL = 1e-8


def box_qp_values(AT, bT, cT, start=None, *, tol: float = KKT_TOL,
                  max_passes: int | None = None, check: bool = True) -> np.ndarray:
    """``q*`` (n,): the minimum of ``½ fᵀ A f + bᵀ f`` over ``−c ≤ f ≤ c`` for every item.

    Batch-last: ``AT`` (u, u, n) symmetric PSD, ``bT`` (u, n), ``cT`` (u, n) or what
    broadcasts to it (inf: no limit, 0 pins the force); ``start`` (u, n) of −1, 0, +1: the
    bounds to begin at (default none). The same value as ``box_qp(A, b, c).value`` (to its
    KKT tolerance) for the batch-first A, b, c; bad input raises :class:`BoxQPError`.
    ``check=False`` skips the input checks, for data that hold by construction (blocks of
    a symmetric Φ, finite loads, positive bounds of the right shape).
    """
    if check:
        AT, bT, cT = _checked(AT, bT, cT)
    u, n = bT.shape
    value = np.zeros(n)
    if n == 0 or u == 0:
        return value
    cap = 4 * u + 10 if max_passes is None else max(1, int(max_passes))
    newton = min(cap, NEWTON_PASSES + u // 2)
    step = int(np.clip(CHUNK_ENTRIES // (u * u), 256, CHUNK_ITEMS))
    for first in range(0, n, step):
        sl = slice(first, first + step)
        A, b, c = _scaled(AT[:, :, sl], bT[:, sl], cT[:, sl])
        floor = NOISE_TOL * A[np.arange(u), np.arange(u)].max(axis=0)
        s = None if start is None else np.asarray(start)[:, sl]
        f, _, _, rest = active_set(A, b, c, floor, tol, cap, newton, first, s,
                                   dropped_tol=DROPPED_TOL)
        for i in rest:
            try:
                f[:, i], _ = item_active_set(A[:, :, i], b[:, i], c[:, i], tol)
            except BoxQPError as error:
                raise BoxQPError(f"{error} (batch item {first + i})") from None
        fin = np.isfinite(c)
        cz = np.where(fin, c, 0.0)
        f = np.where(fin, np.clip(f, -cz, cz), f)
        value[sl] = np.einsum("im,im->m", f, 0.5 * matvec(A, f) + b)
    return value


def _scaled(A, b, c):
    """``(D A D, D b, c / D)`` with ``D = diag(A)^−½`` (1 where A_jj = 0), batch-last."""
    u = A.shape[0]
    d = A[np.arange(u), np.arange(u)]
    D = np.where(d > 0, 1.0 / np.sqrt(np.where(d > 0, d, 1.0)), 1.0)           # (u, m)
    return A * D[:, None] * D[None, :], b * D, c / D


def _checked(AT, bT, cT):
    """The inputs as float arrays of matching batch-last shapes, checked as :func:`box_qp`
    checks them (a copy of A is symmetrized when it is symmetric only to round-off)."""
    AT, bT = np.asarray(AT, dtype=float), np.asarray(bT, dtype=float)
    if AT.ndim != 3 or AT.shape[0] != AT.shape[1] or bT.shape != (AT.shape[0], AT.shape[2]):
        raise BoxQPError(f"box_qp_values: A must be (u, u, n) and b (u, n), got {AT.shape} "
                         f"and {bT.shape}")
    try:
        cT = np.broadcast_to(np.asarray(cT, dtype=float), bT.shape)
    except ValueError:
        raise BoxQPError(f"box_qp_values: bound does not broadcast to {bT.shape}") from None
    if not (np.isfinite(AT).all() and np.isfinite(bT).all()):
        raise BoxQPError("box_qp_values: A or b has NaN or infinite entries")
    if np.isnan(cT).any() or (cT < 0).any():
        raise BoxQPError("box_qp_values: bound must be ≥ 0 and not NaN")
    u = AT.shape[0]
    d = AT[np.arange(u), np.arange(u)]
    if (d < 0).any():
        raise BoxQPError("box_qp_values: A is not positive semidefinite (a negative "
                         "diagonal entry)")
    if u > 1:
        i, j = np.triu_indices(u, 1)
        upper, lower = AT[i, j], AT[j, i]
        if not np.array_equal(upper, lower):
            if (np.abs(upper - lower).max(axis=0) > 1e-8 * d.max(axis=0)).any():
                raise BoxQPError("box_qp_values: A is not symmetric (A − Aᵀ beyond 1e-8 of "
                                 "its largest diagonal entry)")
            AT = AT.copy()
            AT[i, j] = AT[j, i] = 0.5 * (upper + lower)
    return AT, bT, cT
