"""The vectorized passes of the box QP (:mod:`vgtcore.correction.bounded`): projected Newton, then the
primal active-set method, on a whole chunk of items at once.

Every pass solves the face of each open item (:func:`~vgtcore.correction.bounded.kernels.sd_solve`),
tests its multipliers and feasibility (:func:`~vgtcore.correction.bounded.kernels.kkt_tests`) and
updates its working set: for the first ``newton`` passes by a projected-Newton step (release
every wrong-signed bound, add every violated one at once), after that by the monotone primal
active-set method from a feasible point (step to the box, or release the worst violator).
Items that converge leave the batch; the open ones are compressed, so a pass costs what the
items still open cost. Batch-last throughout: A (u, u, m), vectors (u, m).
"""

from __future__ import annotations

import numpy as np

from .errors import BoxQPError
from .kernels import kkt_tests, matvec, sd_solve, step_to_box
from .tolerances import INDEFINITE_TOL, PIVOT_TOL, SUSPECT_TOL


class OpenItems:
    """The items of a chunk still open, with their data and working sets (batch-last).

    ``idx`` (m,) their positions in the chunk; ``A``, ``b``, ``c`` their data, ``cz`` the
    bounds with 0 for inf, ``pin`` the pinned links (c = 0), ``fl`` the round-off floors of
    the pivots; ``s`` (u, m) the working bounds (−1, 0 free, +1; a pinned link sits at +0
    for good), ``fw`` the feasible points of the primal method and ``primal`` (m,) whether an
    item has turned to it.
    """

    def __init__(self, AT, bT, cT, floor, start=None):
        u, n = bT.shape
        self.idx = np.arange(n)
        self.A, self.b, self.c, self.fl = AT, bT, cT, floor
        if start is None:
            self.s = (cT == 0).astype(np.int8)
        else:                                     # a given working set, on finite bounds
            self.s = np.where(cT == 0, 1, np.where(np.isfinite(cT), start, 0)).astype(np.int8)
        self.fw = np.zeros((u, n))
        self.primal = np.zeros(n, dtype=bool)
        self.pin = cT == 0
        self.cz = np.where(np.isfinite(cT), cT, 0.0)

    def keep(self, k: np.ndarray) -> None:
        """Keep the open items at positions ``k`` (the others have left the batch)."""
        self.idx, self.A, self.b, self.c = (self.idx[k], np.take(self.A, k, axis=2),
                                            self.b[:, k], self.c[:, k])
        self.cz, self.pin, self.fl = self.cz[:, k], self.pin[:, k], self.fl[k]
        self.s, self.fw, self.primal = self.s[:, k], self.fw[:, k], self.primal[k]


def active_set(AT, bT, cT, floor, tol, cap, newton, offset=0, start=None,
               dropped_tol: float | None = None):
    """The vectorized passes (:mod:`vgtcore.correction.bounded`): projected-Newton passes (release every
    wrong-signed bound, add every violated one) while ``pass ≤ newton``, then the monotone
    primal active-set method for the items still open. Batch-last. Returns
    (f (u, n), singular (n,), passes, the items left for the per-item fallback).

    ``start`` (u, n) int8: the working set of the first pass (default: none, so that the
    first pass is the unbounded solve of eq 25 and ``singular`` tells a singular A; from a
    given working set it tells a singular first face, which implies a singular A).
    ``dropped_tol``: the stationarity of a free link whose pivot was dropped (dependent on
    the others, or round-off) is tested at this relative tolerance instead of ``tol`` — a
    nearly dependent link whose gradient is below it does not send its item to the per-item
    fallback (which would move it along the nearly null direction as far as its bound
    allows, for a gain of about that gradient times the bound).
    The convergence test uses the σ of :func:`~vgtcore.correction.bounded.kkt_residual` (see
    :func:`~vgtcore.correction.bounded.kernels.kkt_tests`).
    """
    u, n = bT.shape
    f = np.zeros((u, n))
    singular = np.zeros(n, dtype=bool)
    rest = []
    items = OpenItems(AT, bT, cT, floor, start)
    passes = 0
    while items.idx.size and passes < cap:
        passes += 1
        free = items.s == 0
        p, pivots, dropped, Md = face_solve(items, free)
        if passes == 1:
            singular[items.idx] = first_pass_checks(items, free, pivots, dropped, Md, offset)
        out = free & (np.abs(p) > items.c)
        any_out = out.any(axis=0)
        vals, viol, stuck = multiplier_tests(items, p, free, dropped, tol, dropped_tol)
        if viol is None:                          # no working bound anywhere, no dropped pivot
            changed = any_out
            done = ~changed
        else:
            changed = any_out | viol.any(axis=0)
            done = ~changed & ~stuck
        if done.all():
            f[:, items.idx] = p
            items.idx = items.idx[:0]
            break
        update_working_sets(items, p, out, any_out, vals, viol, stuck, changed,
                            passes >= newton)
        if done.any():
            f[:, items.idx[done]] = p[:, done]
        going = ~done
        if stuck is not None and stuck.any():
            rest.extend(items.idx[stuck].tolist())
            going &= ~stuck
        if not going.all():
            items.keep(np.flatnonzero(going))
    rest.extend(items.idx.tolist())
    return f, singular, passes, sorted(rest)


def face_solve(items: OpenItems, free: np.ndarray):
    """The face solution p (u, m) of every open item — ``A_FF p_F = −(b_F + A_FB f_B)``,
    ``p_B = f_B`` — with the pivots, the dropped (dependent) free links and diag(M)."""
    A, b = items.A, items.b
    if free.all():
        x, pivots, dropped, Md = sd_solve(A, -b, None, PIVOT_TOL, items.fl)
        return x, pivots, dropped & free, Md
    fB = items.s * items.cz
    r = np.where(free, -(b + matvec(A, fB)), 0.0)
    x, pivots, dropped, Md = sd_solve(A, r, free, PIVOT_TOL, items.fl)
    return np.where(free, x, fB), pivots, dropped & free, Md


def first_pass_checks(items: OpenItems, free, pivots, dropped, Md, offset: int) -> np.ndarray:
    """After the first (whole) factorization: which items are singular, or nearly (m,); an
    indefinite A raises :class:`BoxQPError` naming its batch item."""
    fl = items.fl
    low = free & (pivots < SUSPECT_TOL * Md)                      # dropped or nearly so
    if (free & (pivots < -INDEFINITE_TOL * Md - fl)).any():
        kept = free & ~dropped
        rho = np.where(kept, pivots / np.where(Md > 0, Md, 1.0), 1.0).min(axis=0)
        slack = np.maximum(INDEFINITE_TOL, 1e3 * np.finfo(float).eps / rho)
        bad = (free & (pivots < -slack * Md - fl)).any(axis=0)
        if bad.any():
            raise BoxQPError(f"box_qp: A is not positive semidefinite (batch item "
                             f"{offset + int(items.idx[np.argmax(bad)])})")
    return low.any(axis=0)


def multiplier_tests(items: OpenItems, p, free, dropped, tol, dropped_tol=None):
    """The KKT tests of the face solutions (:func:`~vgtcore.correction.bounded.kernels.kkt_tests`) on
    the items that need them — a working bound or a dropped pivot; (None, None, None) when
    none does (then p is the unbounded solution of every item). ``dropped_tol``: the
    tolerance of the dropped links' stationarity (default ``tol``)."""
    u, m = p.shape
    need = ~free.all(axis=0) | dropped.any(axis=0)
    relaxed = None if dropped_tol is None else dropped
    if need.sum() > m // 2:
        vals, viol, stuck = kkt_tests(items.A, items.b, p, items.s, free, items.pin, tol,
                                      relaxed, dropped_tol)
        return vals, viol, stuck & need
    if not need.any():
        return None, None, None
    viol = np.zeros((u, m), dtype=bool)
    vals = np.full((u, m), -np.inf)
    stuck = np.zeros(m, dtype=bool)
    k = np.flatnonzero(need)
    vals[:, k], viol[:, k], stuck[k] = kkt_tests(
        np.take(items.A, k, axis=2), items.b[:, k], p[:, k], items.s[:, k], free[:, k],
        items.pin[:, k], tol, None if relaxed is None else relaxed[:, k], dropped_tol)
    return vals, viol, stuck


def update_working_sets(items: OpenItems, p, out, any_out, vals, viol, stuck, changed,
                        late: bool) -> None:
    """The next working sets: a projected-Newton step (release every violator, add every
    violated bound) on the items not yet primal; past the Newton passes (``late``) they
    turn primal from the feasible point clip(p); the primal items step to the box, or
    release their worst violator."""
    s, c = items.s, items.c
    nw = ~items.primal & changed if stuck is None else ~items.primal & changed & ~stuck
    switch = nw & late
    sign = np.sign(p).astype(np.int8)
    s_new = np.where(out, sign, s) if viol is None else np.where(viol, 0, np.where(out, sign, s))
    s = np.where(nw & ~switch, s_new, s)
    if switch.any():                             # to the primal method, from a feasible point
        items.fw = np.where(switch, np.clip(p, -c, c), items.fw)
        s = np.where(switch & out, sign, s)
        items.primal = items.primal | switch
    items.s = s
    if not items.primal.any():
        return
    fw = items.fw
    pr = (items.primal & changed & ~nw if stuck is None
          else items.primal & changed & ~stuck & ~nw)
    step = np.flatnonzero(pr & any_out)
    if step.size:
        fw[:, step], s[:, step] = step_to_box(fw[:, step], p[:, step], out[:, step],
                                              c[:, step], s[:, step])
    rel = np.flatnonzero(pr & ~any_out)
    if rel.size:
        fw[:, rel] = p[:, rel]
        s[vals[:, rel].argmax(axis=0), rel] = 0
