"""The public functions of the box QP: :func:`box_qp`, :func:`bounded_beta` and
:func:`kkt_residual` (the method is described in :mod:`vgtcore.correction.bounded`).

:func:`box_qp` cuts the batch into chunks of at most ``CHUNK_ITEMS`` items (about
``CHUNK_ENTRIES`` entries of A) and solves each (:func:`solve_chunk`): the vectorized passes
(:mod:`~vgtcore.correction.bounded.active_set`), the per-item fallback
(:mod:`~vgtcore.correction.bounded.fallback`) and the minimum-norm stage
(:mod:`~vgtcore.correction.bounded.min_norm`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .active_set import active_set
from .errors import BoxQPError
from .fallback import item_active_set
from .kernels import kkt, kkt_scale, matvec
from .layout import batch_last, batch_last_chunk, inputs
from .min_norm import min_norm_stage
from .tolerances import CHUNK_ENTRIES, CHUNK_ITEMS, KKT_TOL, NEWTON_PASSES, NOISE_TOL


@dataclass(frozen=True, eq=False)
class BoxQPResult:
    """Solution of a batch of box QPs (:func:`box_qp`); unpacks as ``f, value, active``.

    ``forces`` (..., u) the minimum-norm optimal link forces; ``value`` (...) the optimum
    q* = ½ fᵀ A f + bᵀ f; ``active`` (..., u) int8: +1 where f_j = +c_j, −1 where f_j = −c_j,
    0 where the link is inside its limits (a link with c_j = 0 reports the side it presses
    on, or 0 when it presses on neither); ``kkt`` (...) the relative KKT residual of the
    result (:func:`kkt_residual`); ``singular`` (...) whether A over the unpinned links is
    rank-deficient, or nearly (a kept pivot below ``SUSPECT_TOL``): the minimum-norm stage
    ran. Diagnostics: ``passes`` and ``min_norm_passes``
    the vectorized passes used, ``fallback`` and ``min_norm_fallback`` the number of items
    finished per item, ``inexact`` the number of items on which even the per-item loop
    cycled (only ill-conditioning can make it: they get the best feasible point met, and
    their ``kkt`` says how far from optimal it is; 0 in every test and benchmark).
    """

    forces: np.ndarray
    value: np.ndarray
    active: np.ndarray
    kkt: np.ndarray
    singular: np.ndarray
    passes: int
    fallback: int
    min_norm_passes: int
    min_norm_fallback: int
    inexact: int = 0

    def __iter__(self):
        return iter((self.forces, self.value, self.active))


def box_qp(A, b, bound, *, tol: float = KKT_TOL, max_passes: int | None = None,
           min_norm: bool = True) -> BoxQPResult:
    """Minimize ``q(f) = ½ fᵀ A f + bᵀ f`` subject to ``−bound ≤ f ≤ bound``, batched.

    ``A`` (..., u, u) symmetric PSD (Φ_SS, eqs 22-27; Φ^c_SS, eqs 28-30), ``b`` (..., u)
    (g_S), ``bound`` (..., u) or anything that broadcasts to the batch (a scalar: one limit
    for every link); ``inf`` = no limit, 0 pins the force at 0. ``tol``: relative KKT
    tolerance of the convergence test; ``max_passes``: cap of the vectorized passes, of the
    active-set stage and of the minimum-norm stage each (default ``4u + 10``; items beyond it
    are finished per item, see :mod:`vgtcore.correction.bounded`); ``min_norm``: run the minimum-norm
    stage on singular items (default True). Returns a :class:`BoxQPResult`.

    Example, one placement S of a :class:`~vgtcore.correction.influence.QuadraticForm` (all its load
    sets at once, one capacity c for every link)::

        f, value, active = box_qp(form.Phi[np.ix_(S, S)], form.g[:, S], c)
    """
    if not (np.isfinite(tol) and 0 < tol < 1):
        raise BoxQPError(f"box_qp: tol must lie in (0, 1), got {tol!r}")
    A, b, c, batch = inputs(A, b, bound)
    n, u = b.shape
    f = np.zeros((n, u))
    value, kkt = np.zeros(n), np.zeros(n)
    active = np.zeros((n, u), dtype=np.int8)
    singular = np.zeros(n, dtype=bool)
    stats = np.zeros(5, dtype=np.int64)       # passes, fallback, min-norm ×2, inexact
    if n and u:
        cap = 4 * u + 10 if max_passes is None else max(1, int(max_passes))
        newton = min(cap, NEWTON_PASSES + u // 2)
        step = int(np.clip(CHUNK_ENTRIES // (u * u), 256, CHUNK_ITEMS))
        for start in range(0, n, step):
            sl = slice(start, start + step)
            AT, bT, cT = batch_last_chunk(A[sl], b[sl], c[sl], start)
            out = solve_chunk(AT, bT, cT, tol, cap, newton, min_norm, start)
            f[sl], value[sl], active[sl], kkt[sl], singular[sl], chunk_stats = out
            stats = merge(stats, chunk_stats)
    shape = batch + (u,)
    return BoxQPResult(forces=f.reshape(shape), value=value.reshape(batch),
                       active=active.reshape(shape), kkt=kkt.reshape(batch),
                       singular=singular.reshape(batch), passes=int(stats[0]),
                       fallback=int(stats[1]), min_norm_passes=int(stats[2]),
                       min_norm_fallback=int(stats[3]), inexact=int(stats[4]))


def bounded_beta(A, b, twoV, bound, **options) -> np.ndarray:
    """β = v / V with bounded link forces: ``(V + q*) / V``, V = twoV / 2 (eq 27).

    ``A``, ``b``, ``bound`` as :func:`box_qp` (``options`` go to it); ``twoV`` (...): 2V of
    each scenario (``QuadraticForm.twoV``), broadcast to the batch. With infinite bounds this
    is the unbounded ``β = 1 − bᵀ A⁺ b / 2V`` of eq 27 (:meth:`QuadraticForm.beta`); finite
    bounds can only raise it. β = 0 where 2V = 0 (nothing to correct), as
    :class:`~vgtcore.correction.influence.QuadraticForm`. For one placement S of a form:
    ``bounded_beta(form.Phi[np.ix_(S, S)], form.g[:, S], form.twoV, c)`` gives β per load.
    """
    twoV = np.asarray(twoV, dtype=float)
    if np.isnan(twoV).any() or np.isinf(twoV).any() or (twoV < 0).any():
        raise BoxQPError("bounded_beta: twoV (2V, twice the elastic energy) must be finite "
                         "and ≥ 0")
    result = box_qp(A, b, bound, **options)
    try:
        twoV = np.broadcast_to(twoV, result.value.shape)
    except ValueError:
        raise BoxQPError(f"bounded_beta: twoV of shape {twoV.shape} does not broadcast to "
                         f"the batch {result.value.shape}") from None
    safe = np.where(twoV > 0, twoV, 1.0)
    return np.where(twoV > 0, 1.0 + 2.0 * result.value / safe, 0.0)


def kkt_residual(A, b, bound, f) -> np.ndarray:
    """Relative KKT residual (...) of forces f (..., u) for the box QP of :func:`box_qp`.

    With ``γ = A f + b`` and ``σ = max_j (|b_j| + Σ_k |A_jk f_k|)`` (the size of the terms
    of γ, so round-off is ~1e-16 of it): the largest of ``|γ_j| / σ`` for a link strictly
    inside its limits, ``max(γ_j, 0) / σ`` at +c_j, ``max(−γ_j, 0) / σ`` at −c_j (0 for a
    pinned link, c_j = 0), and the infeasibility ``max(|f_j| − c_j, 0) / max_k |f_k|``.
    """
    A, b, c, batch = inputs(A, b, bound)
    n, u = b.shape
    f = np.asarray(f, dtype=float)
    try:
        f = np.broadcast_to(f, batch + (u,)).reshape(n, u)
    except ValueError:
        raise BoxQPError(f"kkt_residual: f of shape {f.shape} does not match the batch "
                         f"{batch + (u,)}") from None
    if n == 0 or u == 0:
        return np.zeros(batch)
    AT, bT, cT = batch_last_chunk(A, b, c, 0)
    fT = batch_last(f)
    grad = matvec(AT, fT) + bT
    return kkt(grad, fT, cT, kkt_scale(AT, bT, fT)).reshape(batch)



def merge(stats, chunk):
    """Diagnostics over chunks: the most passes, the sum of the fallbacks."""
    return np.array([max(stats[0], chunk[0]), stats[1] + chunk[1],
                     max(stats[2], chunk[2]), stats[3] + chunk[3], stats[4] + chunk[4]])


def solve_chunk(AT, bT, cT, tol, cap, newton, min_norm, offset):
    """One chunk, batch-last: the vectorized passes, the per-item fallback, the minimum-norm
    stage and the result's value, active set and KKT residual (batch-first)."""
    u = bT.shape[0]
    floor = NOISE_TOL * AT[np.arange(u), np.arange(u)].max(axis=0)             # (m,)
    f, singular, passes, rest = active_set(AT, bT, cT, floor, tol, cap, newton, offset)
    inexact = 0
    for i in rest:
        try:
            f[:, i], exact = item_active_set(AT[:, :, i], bT[:, i], cT[:, i], tol)
        except BoxQPError as error:
            raise BoxQPError(f"{error} (batch item {offset + i})") from None
        inexact += not exact
    mn_passes = mn_fallback = 0
    if min_norm and singular.any():
        idx = np.flatnonzero(singular)
        f[:, idx], mn_passes, mn_fallback = min_norm_stage(np.take(AT, idx, axis=2),
                                                            bT[:, idx], cT[:, idx], f[:, idx],
                                                            tol, cap)
    fin = np.isfinite(cT)
    cz = np.where(fin, cT, 0.0)
    f = np.where(fin, np.clip(f, -cz, cz), f)
    Af = matvec(AT, f)
    grad = Af + bT
    value = np.einsum("im,im->m", f, 0.5 * Af + bT)
    sigma = kkt_scale(AT, bT, f)
    active = np.where(f >= cT, 1, np.where(f <= -cT, -1, 0)).astype(np.int8)
    pinned = cT == 0
    if pinned.any():
        presses = np.where(np.abs(grad) > tol * sigma, -np.sign(grad), 0).astype(np.int8)
        active = np.where(pinned, presses, active)
    residual = kkt(grad, f, cT, sigma)
    return (f.T, value, active.T, residual, singular,
            np.array([passes, len(rest), mn_passes, mn_fallback, inexact]))

