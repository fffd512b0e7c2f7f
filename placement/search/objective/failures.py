"""One failed link: what a placement is worth when any one of its links is lost.

A failed link holds its nominal length: it becomes a passive rod, and the placement S works
as S \\ {k}. Under ``robust = "one-failure"`` the value of a placement is the worst over
the loss of any one of its links,

    value(S) = max_k  aggregate_s β_s(S \\ {k})           (β_s of eq 27 per scenario)

with the usual aggregate (max or mean) over the scenarios — of the objective's measure: with
the residual measure the aggregate is of the residual left after the failure
(:func:`worst_failure`). With force or stroke limits there is no downdate: each S \\ {k} is a
bounded correction of its own (:mod:`placement.search.objective.composed`).
Adding a link never raises it (each S ∪ {j} \\ {k} contains S \\ {k}, and
S ∪ {j} \\ {j} = S), so the monotone bounds of branch-and-bound stay valid.

The u values with one link out come from the factorization of the intact placement, not
from u new ones: with Φ_SS positive definite, ``x = Φ_SS⁻¹ g_S`` (the link forces of eq 25 up
to sign) and ``C = Φ_SS⁻¹``, losing link k lowers the reduction of eq 27 by its Schur
complement, ``q(S \\ {k}) = q(S) − x_k² / C_kk`` — for every load column, batched over
placements and configurations (:func:`drop_each`). Where a pivot of Φ_SS is close to the
dependent-link threshold (:data:`DOWNDATE_TOL`), that subtraction would lose digits, and the
objective factors the u smaller blocks instead.
"""

from __future__ import annotations

import numpy as np

#: the values a problem's ``robust`` option takes
ROBUSTNESS = ("none", "one-failure")
#: the downdate is used where every pivot of Φ_SS exceeds this fraction of its diagonal entry
#: (a condition number below about 1e8: the subtraction keeps ≥ 8 digits of β)
DOWNDATE_TOL = 1e-8


def drop_each(A: np.ndarray, G: np.ndarray, q: np.ndarray, stable: np.ndarray) -> np.ndarray:
    """``q(S \\ {k})`` (u, C, ``*B``) for every link k of a batch of blocks, by Schur complements.

    ``A`` (u, u, ``*B``): the blocks Φ_SS; ``G`` (u, C, ``*B``): ``g_S`` of each load column; ``q``
    (C, ``*B``): the intact reductions; ``stable`` (``*B``): where every pivot passes
    :data:`DOWNDATE_TOL` (elsewhere the result is meaningless and the caller replaces it).
    A single link leaves nothing: q = 0.
    """
    u = A.shape[0]
    if u == 1:
        return np.zeros((1,) + q.shape)
    blocks = np.moveaxis(A, (0, 1), (-2, -1))                        # (*B, u, u)
    blocks = np.where(stable[..., None, None], blocks, np.eye(u))
    inverse = np.linalg.inv(blocks)
    x = inverse @ np.moveaxis(G, (0, 1), (-2, -1))                    # (*B, u, C)
    d = np.diagonal(inverse, axis1=-2, axis2=-1)[..., None]           # (*B, u, 1)
    out = np.moveaxis(q, 0, -1)[..., None, :] - x * x / d             # (*B, u, C)
    return np.moveaxis(out, (-2, -1), (0, 1))


def worst_failure(beta: np.ndarray, aggregate: str, measure=None):
    """(values (P,), lost (P,), β (P, M, L), worst (P,)) from β with each link lost
    (P, u, M, L): the aggregate over the scenarios per lost link, the worst of them (first on
    ties), that failure's β per scenario and its arg-worst flat scenario. ``measure``: a
    function of β (…, M, L), increasing in β, whose values are aggregated (the residual
    measure: the residual left after the failure, in every scenario); None: β itself."""
    P, u = beta.shape[:2]
    flat = (beta if measure is None else measure(beta)).reshape(P, u, -1)
    per_link = flat.max(axis=2) if aggregate == "max" else flat.mean(axis=2)
    lost = np.argmax(per_link, axis=1)
    rows = np.arange(P)
    chosen = beta[rows, lost]
    return per_link[rows, lost], lost, chosen, flat[rows, lost].argmax(axis=1)
