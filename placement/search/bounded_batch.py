"""The batched objective with force limits: each link force bounded, |f_j| ≤ b_{m,j}.

With limits (:mod:`vgtcore.limits`) the correction of placement S in scenario s = (m, l) is
the box QP of :mod:`vgtcore.bounded`,

    q*_s(S) = min ½ fᵀ Φ_{m,SS} f + g_{s,S}ᵀ f   over  −b_{m,S} ≤ f ≤ b_{m,S},
    β_s(S) = 1 + 2 q*_s(S) / 2V_s                                       (eq 27 with limits),

and the placement objective aggregates it as without limits. Most items need no QP: the
unbounded optimum ``f = −Φ_SS⁺ g_S`` of eq 25 comes from the same semidefinite Cholesky
factorization that gives the unbounded value (:func:`forces_from_factor` adds the back
substitution ``Lᵀ x = y``, f = −x); where it lies inside the box it is optimal for the bounded
problem too, and β is the unbounded one. Only the items with a link beyond its bound — the
(placement, configuration, load) triples where the limit binds — go to
:func:`vgtcore.bounded.box_qp_values`, all of them in one batched call, batch-last as the
objective gathers them, starting from the bounds that the unbounded forces violate (the
unbounded pass is done already; the value is unique, so no minimum-norm stage). A basic
solution of a dependent set (dropped columns carry no force) that leaves the box while
another optimum lies inside it is no error: the QP finds the value.
"""

from __future__ import annotations

import numpy as np

from vgtcore.bounded import box_qp_values


def forces_from_factor(columns: list, u: int) -> np.ndarray:
    """The unbounded forces ``f = −Φ_SS⁺ g_S`` (u, L, *B) from the columns that
    :func:`~placement.search.objective.semidefinite_reduction` kept: per pivot k, ``r_k``
    (1/√d_k, 0 for a dropped column) and ``v_k`` (the factor's column below the pivot, then
    the forward solves ``y_k`` of the L loads). Back substitution ``Lᵀ x = y``:
    ``x_k = r_k (y_k − Σ_{j>k} L_{jk} x_j)``; a dropped column gets no force."""
    x = [None] * u
    for k in range(u - 1, -1, -1):
        r, v = columns[k]
        acc = v[u - k - 1:].copy()                       # y_k (L, *B)
        for j in range(k + 1, u):
            acc -= v[j - k - 1][None] * x[j]
        x[k] = acc * r
    return -np.stack(x)


def bound_binding_betas(beta, Phi_SS, g_S, f, bounds, twoV, corrects, screen=None) -> int:
    """Replace, in place, β (P, M, L) of the items whose unbounded forces leave the box by the
    bounded β of the box QP; returns how many items were solved.

    ``Phi_SS`` (u, u, P, M) and ``g_S`` (u, L, P, M): the placements' blocks; ``f``
    (u, L, P, M) their unbounded forces; ``bounds`` (u, P, M) the link bounds b_{m,S};
    ``twoV``, ``corrects`` (M, L): 2V (1 where it is 0) and where it is positive.

    ``screen``: for a worst-case aggregate, the measure (β (P, M, L) → measure, monotone in
    β per scenario). Then only items that can be a placement's worst are solved: scaling the
    unbounded forces into the box, ``t f`` with ``t = min_j b_j / |f_j|``, is feasible, and
    ``q(t f) = −q_u (2t − t²)`` (with ``q_u = g_Sᵀ Φ_SS⁺ g_S``) bounds the bounded β from
    above, ``β ≤ 1 − (1 − β_u)(2t − t²)``, while the unbounded ``β_u`` bounds it from below.
    An item whose upper bound is not above the placement's largest lower bound cannot raise
    the worst case and keeps ``β_u``: the maximum over the scenarios, and where it is, stay
    exact (up to exact ties), the other entries are lower bounds.
    """
    over = np.abs(f) > bounds[:, None]                                        # (u, L, P, M)
    out = over.any(axis=0).transpose(1, 2, 0) & corrects[None]                # (P, M, L)
    if screen is not None and out.any():
        with np.errstate(divide="ignore"):
            t = np.where(over, bounds[:, None] / np.abs(f), np.inf).min(axis=0)
        t = np.minimum(t, 1.0).transpose(1, 2, 0)                             # (P, M, L)
        upper = screen(1.0 - (1.0 - beta) * (2.0 * t - t * t))
        lower = screen(beta).reshape(beta.shape[0], -1).max(axis=1)
        out &= upper > lower[:, None, None]
    p, m, l = np.nonzero(out)
    if p.size == 0:
        return 0
    c = bounds[:, p, m]                                                       # (u, n)
    start = np.where(over[:, l, p, m], np.sign(f[:, l, p, m]), 0).astype(np.int8)
    value = box_qp_values(Phi_SS[:, :, p, m], g_S[:, l, p, m], c, start,
                          check=False)                  # blocks of the symmetric Φ, bounds > 0
    beta[p, m, l] = 1.0 + 2.0 * value / twoV[m, l]
    return int(p.size)
