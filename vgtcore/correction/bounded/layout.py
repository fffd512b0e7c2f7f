"""Inputs of the box QP: checks and the batch-last layout.

:func:`inputs` checks and flattens the batch (``A (n, u, u)``, ``b (n, u)``, ``c (n, u)``);
:func:`batch_last_chunk` turns a chunk of it into the batch-last arrays that the vectorized
passes work on (``(u, u, m)``: each column operation is one contiguous slab of the batch),
symmetrizing A and refusing a non-symmetric one or a negative diagonal entry.
"""

from __future__ import annotations

import numpy as np

from .errors import BoxQPError


def inputs(A, b, bound):
    """Batch-first ``(A (n, u, u), b (n, u), c (n, u), batch shape)`` (views where they can
    be), checked for shapes, NaN and negative bounds; or :class:`BoxQPError`."""
    A = np.asarray(A, dtype=float)
    b = np.asarray(b, dtype=float)
    c = np.asarray(bound, dtype=float)
    if A.ndim < 2 or A.shape[-1] != A.shape[-2]:
        raise BoxQPError(f"box_qp: A must be (..., u, u), got shape {A.shape}")
    u = A.shape[-1]
    if b.ndim < 1 or b.shape[-1] != u:
        raise BoxQPError(f"box_qp: b must be (..., {u}) to match A {A.shape}, got {b.shape}")
    try:
        batch = np.broadcast_shapes(A.shape[:-2], b.shape[:-1], c.shape[:-1] if c.ndim else ())
        c = np.broadcast_to(c, batch + (u,))
    except ValueError:
        raise BoxQPError(f"box_qp: shapes A {A.shape}, b {b.shape} and bound {c.shape} do "
                         f"not broadcast") from None
    if not (np.isfinite(A.sum()) or np.isfinite(A).all()):
        raise BoxQPError("box_qp: A has NaN or infinite entries")
    if not np.isfinite(b).all():
        raise BoxQPError("box_qp: b has NaN or infinite entries")
    if np.isnan(c).any():
        raise BoxQPError("box_qp: bound has NaN entries")
    if (c < 0).any():
        raise BoxQPError(f"box_qp: bound must be ≥ 0 (a limit on |f|), got {c[c < 0].flat[0]:g}")
    n = int(np.prod(batch, dtype=np.int64))
    A = np.broadcast_to(A, batch + (u, u)).reshape(n, u, u)
    b = np.broadcast_to(b, batch + (u,)).reshape(n, u)
    return A, b, c.reshape(n, u), batch


def batch_last_chunk(A, b, c, offset: int):
    """Batch-last ``(A (u, u, m) symmetrized, b (u, m), c (u, m))`` of a chunk of items
    (batch-first input); a non-symmetric A or a negative A_jj raises :class:`BoxQPError`."""
    m, u = b.shape
    AT = batch_last(A.reshape(m, u * u)).reshape(u, u, m)
    diag = np.arange(u)
    d = AT[diag, diag]
    if (d < 0).any():
        item = offset + int(np.argmax((d < 0).any(axis=0)))
        raise BoxQPError(f"box_qp: A is not positive semidefinite (batch item {item} has a "
                         f"negative diagonal entry)")
    if u > 1:
        i, j = np.triu_indices(u, 1)
        upper, lower = AT[i, j], AT[j, i]
        if not np.array_equal(upper, lower):       # symmetric to the last bit: nothing to do
            bad = np.abs(upper - lower).max(axis=0) > 1e-8 * d.max(axis=0)
            if bad.any():
                raise BoxQPError(f"box_qp: A is not symmetric (batch item "
                                 f"{offset + int(np.argmax(bad))}: A − Aᵀ beyond 1e-8 of its "
                                 f"largest diagonal entry)")
            mean = 0.5 * (upper + lower)
            AT[i, j] = mean
            AT[j, i] = mean
    return AT, batch_last(b), batch_last(c)



def batch_last(X: np.ndarray) -> np.ndarray:
    """``X (n, k)`` as a contiguous ``(k, n)`` array, copied in cache-sized blocks."""
    n, k = X.shape
    out = np.empty((k, n))
    step = max(1, 2**16 // max(k, 1))
    for start in range(0, n, step):
        out[:, start:start + step] = X[start:start + step].T
    return out

