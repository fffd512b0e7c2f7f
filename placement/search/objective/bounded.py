"""The batched objective with force limits: each link force bounded, ``|f_j| ≤ b_{m,j}``.

With limits (:mod:`vgtcore.correction.limits`) the correction of placement S in scenario s = (m, l) is
the box QP of :mod:`vgtcore.correction.bounded`,

    q*_s(S) = min ½ fᵀ Φ_{m,SS} f + g_{s,S}ᵀ f   over  −b_{m,S} ≤ f ≤ b_{m,S},
    β_s(S) = 1 + 2 q*_s(S) / 2V_s                                       (eq 27 with limits),

and the placement objective aggregates it as without limits. Most items need no QP: the
unbounded optimum ``f = −Φ_SS⁺ g_S`` of eq 25 comes from the same semidefinite Cholesky
factorization that gives the unbounded value (:func:`forces_from_factor` adds the back
substitution ``Lᵀ x = y``, f = −x); where it lies inside the box it is optimal for the bounded
problem too, and β is the unbounded one. Only the items with a link beyond its bound — the
(placement, configuration, load) triples where the limit binds — go to
:func:`vgtcore.correction.bounded.box_qp_values`, all of them in one batched call, batch-last as the
objective gathers them, starting from the bounds that the unbounded forces violate (the
unbounded pass is done already; the value is unique, so no minimum-norm stage). A basic
solution of a dependent set (dropped columns carry no force) that leaves the box while
another optimum lies inside it is no error: the QP finds the value.
"""

from __future__ import annotations

import numpy as np

from vgtcore.correction.bounded import box_qp_values


def forces_from_factor(columns: list, u: int) -> np.ndarray:
    """The unbounded forces ``f = −Φ_SS⁺ g_S`` (u, L, ``*B``) from the columns that
    :func:`~placement.search.objective.batched.semidefinite_reduction` kept: per pivot k, ``r_k``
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


def binding_items(beta, Phi_SS, g_S, f, bounds, twoV, corrects, screen=None):
    """The box QPs of the items whose unbounded forces leave the box, for
    :class:`BindingItems`: ``(p, m, l, A (u, u, n), b (u, n), c (u, n), start (u, n))``.

    ``Phi_SS`` (u, u, P, M) and ``g_S`` (u, L, P, M): the placements' blocks; ``f``
    (u, L, P, M) their unbounded forces; ``bounds`` (u, P, M) the link bounds b_{m,S};
    ``twoV``, ``corrects`` (M, L): 2V (1 where it is 0) and where it is positive.

    ``screen``: for a worst-case aggregate, the measure — a function ``(β, m, l)`` of ratios
    and their scenarios' indices, increasing in β. Then only items that can be a placement's
    worst are solved. Scaling the unbounded forces into the box, ``f̂ = t f`` with
    ``t = min_j b_j / |f_j|``, is feasible, and ``q(f̂) = −q_u (2t − t²)`` (with
    ``q_u = g_Sᵀ Φ_SS⁺ g_S``) bounds q* from above. From below, q is convex, so
    ``q* ≥ q(f̂) + min_box ∇q(f̂)ᵀ (f − f̂)``, and with ``∇q(f̂) = (1 − t) g_S`` that is
    ``q* ≥ −t q_u − (1 − t) Σ_j b_j |g_j|``; the unbounded q* ≥ −q_u holds too. So ::

        max(β_u, 1 − 2 (t q_u + (1 − t) Σ_j b_j |g_j|) / 2V) ≤ β ≤ 1 − (1 − β_u)(2t − t²).

    An item whose upper bound is not above the largest lower bound of its placement's
    scenarios cannot be the worst case and is not solved (it keeps β_u): the maximum over
    the scenarios, and where it is, stay exact (up to exact ties), the other entries are
    lower bounds.
    """
    over = np.abs(f) > bounds[:, None]                                        # (u, L, P, M)
    out = over.any(axis=0).transpose(1, 2, 0) & corrects[None]                # (P, M, L)
    p, m, l = np.nonzero(out)
    fo, c, oo = f[:, l, p, m], bounds[:, p, m], over[:, l, p, m]              # (u, n)
    if screen is not None and p.size:
        with np.errstate(divide="ignore"):
            t = np.minimum(np.where(oo, c / np.abs(fo), np.inf).min(axis=0), 1.0)
        reach = 1.0 - beta[p, m, l]                                           # q_u / 2V
        first = (c * np.abs(g_S[:, l, p, m])).sum(axis=0) / twoV[m, l]        # Σ b|g| / 2V
        floor = beta.copy()
        floor[p, m, l] = np.maximum(beta[p, m, l], 1.0 - 2.0 * (t * reach + (1.0 - t) * first))
        P, M, L = beta.shape
        scenario = np.arange(M * L)
        lower = screen(floor.reshape(P, -1), scenario // L, scenario % L).max(axis=1)
        upper = screen(1.0 - reach * (2.0 * t - t * t), m, l)
        keep = upper > lower[p]
        p, m, l, fo, c, oo = p[keep], m[keep], l[keep], fo[:, keep], c[:, keep], oo[:, keep]
    start = np.where(oo, np.sign(fo), 0).astype(np.int8)
    return p, m, l, Phi_SS[:, :, p, m], g_S[:, l, p, m], c, start


class BindingItems:
    """The box QPs of one evaluation, gathered over its chunks and solved in one batched call
    of :func:`vgtcore.correction.bounded.box_qp_values` (few large calls cost less than many small
    ones: a pass of the vectorized method has a fixed cost in Python per link pair).

    ``twoV`` (M, L): 2V of the scenarios (1 where it is 0). :meth:`add` takes the output of
    :func:`binding_items` with the evaluation rows of the chunk's placements; :meth:`solve`
    writes the bounded β into the evaluation's β (P, M, L) and empties the collection;
    ``full`` says when to solve before going on, so that memory stays bounded.
    """

    #: items held before :attr:`full` asks for a solve
    LIMIT = 32_768

    def __init__(self, twoV: np.ndarray):
        self.twoV = twoV
        self.parts = []
        self.size = 0

    @property
    def full(self) -> bool:
        return self.size >= self.LIMIT

    def add(self, rows, p, m, l, A, b, c, start) -> None:
        if p.size:
            self.parts.append((np.asarray(rows)[p], m, l, A, b, c, start))
            self.size += p.size

    def solve(self, beta: np.ndarray) -> int:
        """Solve the collected QPs into ``beta``; returns how many there were."""
        if not self.parts:
            return 0
        rows, m, l = (np.concatenate([part[k] for part in self.parts]) for k in range(3))
        A, b, c, start = (np.concatenate([part[k] for part in self.parts], axis=-1)
                          for k in range(3, 7))
        value = box_qp_values(A, b, c, start, check=False)   # blocks of the symmetric Φ, bounds > 0
        beta[rows, m, l] = 1.0 + 2.0 * value / self.twoV[m, l]
        n, self.parts, self.size = rows.size, [], 0
        return n
