"""Assembly of the Newton terms over the free DOFs (eqs 53, 59, 63, 74, 77).

Gradients and Newton matrices are summed from per-rod local terms (``h_i``, ``ḡ_i``, ``t̄_i``
over the rod's 2·dim DOFs) straight onto the free DOFs through index maps fixed once per
model, set of eliminated DOFs and set of constraints (:class:`Assembly`): into a dense array,
factorized by LAPACK, up to :data:`DENSE_LIMIT` free DOFs, and into a sparse matrix with a
fixed pattern, factorized by SuperLU, above.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ..geometry import rod_dofs, rod_vectors

#: free DOFs up to which the Newton matrices are dense (LAPACK); sparse (SuperLU) above
DENSE_LIMIT = 100


class Assembly:
    """Index maps that sum per-rod local terms onto the free DOFs (eqs 53, 59, 63, 74, 77).

    Rod i's local DOFs (:func:`~vgtcore.geometry.rod_dofs`: a's, then b's) map to their
    positions among ``free`` (eliminated DOFs are dropped). Matrices have ``n_free + m`` rows:
    the free DOFs, then one border row and column per rod of ``border`` (the constraint
    Jacobian ``C`` of eq 71 and ``Cᵀ``, eq 74). The pattern is fixed here, so that every
    assembly is one ``bincount``: into a dense array up to :data:`DENSE_LIMIT` free DOFs,
    into the data of a CSC matrix above.
    """

    def __init__(self, model, free: np.ndarray, border: np.ndarray = None):
        dim = model.dim
        pos = np.full(model.n_dofs, -1, dtype=np.intp)
        pos[free] = np.arange(free.size)
        loc = pos[rod_dofs(model.rod_nodes, dim)]                      # (b, 2·dim)
        m = loc.shape[1]
        border = np.zeros(0, dtype=np.intp) if border is None else border
        self.n_free, self.border = free.size, border
        self.size = size = free.size + border.size
        self.dense = free.size <= DENSE_LIMIT
        self.t = np.kron([[1.0, -1.0], [-1.0, 1.0]], np.eye(dim))      # t̄ of eq 58
        self._vec_take = np.flatnonzero(loc.ravel() >= 0)
        self._vec_rows = loc.ravel()[self._vec_take]
        rows, cols = np.repeat(loc, m, axis=1).ravel(), np.tile(loc, (1, m)).ravel()
        self._mat_take = np.flatnonzero((rows >= 0) & (cols >= 0))
        rows, cols = rows[self._mat_take], cols[self._mat_take]
        bloc = loc[border].ravel()
        self._border_take = np.flatnonzero(bloc >= 0)
        brows = bloc[self._border_take]
        bcols = np.repeat(free.size + np.arange(border.size), m)[self._border_take]
        key = np.concatenate([rows, brows, bcols]) * size + np.concatenate([cols, bcols, brows])
        if self.dense:
            self._key = key
        else:
            flat, self._key = np.unique(key, return_inverse=True)
            self._indices = flat % size
            self._indptr = np.searchsorted(flat // size, np.arange(size + 1))

    def vector(self, local: np.ndarray) -> np.ndarray:
        """``Σ`` of per-rod local vectors (b, 2·dim) over the free DOFs."""
        return np.bincount(self._vec_rows, local.ravel()[self._vec_take], minlength=self.n_free)

    def matrix(self, blocks: np.ndarray, h: np.ndarray = None):
        """``[[Σ blocks_i, Cᵀ], [C, 0]]``: blocks (b, 2·dim, 2·dim); ``C`` from the local
        ``h`` (b, 2·dim) of the border rods (omit ``h`` without a border)."""
        values = blocks.ravel()[self._mat_take]
        if self.border.size:
            hb = h[self.border].ravel()[self._border_take]
            values = np.concatenate([values, hb, hb])
        if self.dense:
            return np.bincount(self._key, values, minlength=self.size ** 2).reshape(
                self.size, self.size)
        data = np.bincount(self._key, values, minlength=self._indices.size)
        # the matrix is symmetric: its CSR arrays are also its CSC arrays
        return sp.csc_matrix((data, self._indices, self._indptr), shape=(self.size, self.size))


def local_terms(X: np.ndarray, rod_nodes: np.ndarray):
    """Per rod: length ``l_i``, local ``h_i = (−c_i, c_i)`` (b, 2·dim; eq 42) and local
    ``ḡ_i = h_i h_iᵀ`` (b, 2·dim, 2·dim; eq 44)."""
    _, l, c = rod_vectors(X, rod_nodes)
    h = np.concatenate([-c, c], axis=1)
    return l, h, h[:, :, None] * h[:, None, :]


def rod_weights(l, springs, s, D, cons=np.zeros(0, dtype=np.intp),  # noqa: B008 (read only)
                lam=np.zeros(0)):  # noqa: B008
    """Per rod (force, w_g, w_t) of ``Λ = ½ Σ s (d − D)² + Σ λ (l − L)`` (d = l at springs):
    gradient ``Σ force_i h_i`` (eqs 53, 63), Hessian ``Σ w_g ḡ_i + w_t t̄_i`` (eqs 59, 77).

    ``springs`` and ``cons`` are rod sets without repeats; they share the actuators held at a
    bound (a spring and a constraint at once). The direct problem's φ (eq 40) is Λ with
    every rod a unit spring of rest length ``L``: force δL, w_g = L/l, w_t = δL/l (eq 59).
    """
    force, wg, wt = np.zeros(l.size), np.zeros(l.size), np.zeros(l.size)
    d = l[springs]
    dD = d - D
    force[springs], wg[springs], wt[springs] = s * dD, s * D / d, s * dD / d
    if len(cons):
        lc = l[cons]
        force[cons] += lam
        wg[cons] -= lam / lc
        wt[cons] += lam / lc
    return force, wg, wt


def newton_terms(asm: Assembly, local, weights):
    """Gradient over the free DOFs and the Newton matrix (Hessian, bordered by the
    constraint rows of ``asm``) from ``local_terms`` and ``rod_weights`` (eqs 53-77)."""
    _, h, gbar = local
    force, wg, wt = weights
    blocks = wg[:, None, None] * gbar + wt[:, None, None] * asm.t
    return asm.vector(force[:, None] * h), asm.matrix(blocks, h)

