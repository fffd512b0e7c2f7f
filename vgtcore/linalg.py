"""Factorizations for the position and kinematics solvers: dense (LAPACK) or sparse (SuperLU).

:func:`factorize` returns an object with ``solve(rhs)``, or ``None`` when the matrix is
singular — or, with ``spd=True``, not positive definite — so that a solver can say *why* it
stops (a singular position, an indefinite Hessian) instead of raising from deep inside.
The statics keep their own factorization (:mod:`vgtcore.statics`): K is always SPD there and
its pivots are tested per DOF.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.linalg import lapack

#: a pivot below this fraction of the largest pivot marks a singular matrix
SINGULAR_PIVOT = 1e-12


class DenseFactor:
    """A LAPACK factor of a dense matrix: Cholesky (``potrf``) or LU (``getrf``)."""

    def __init__(self, factor, piv=None):
        self.factor, self.piv = factor, piv

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        if self.piv is None:
            return lapack.dpotrs(self.factor, rhs)[0]
        return lapack.dgetrs(self.factor, self.piv, rhs)[0]


def factorize(A, spd: bool = False):
    """Factor of a square matrix with a ``solve(rhs)`` method, or ``None`` when singular.

    A dense ``ndarray`` is factorized by LAPACK, a sparse matrix by SuperLU. ``spd=True``
    (G, K, the Hessians of eqs 59/77 over the free DOFs): Cholesky (dense) or symmetric-mode
    diagonal pivoting (sparse), and ``None`` also when the matrix is not positive definite (a
    pivot ≤ 0 of ``L D Lᵀ``). Otherwise (the bordered matrix B of eq 74) LU with partial
    pivoting. Singular means a pivot below :data:`SINGULAR_PIVOT` times the largest one.
    """
    if A.shape[0] == 0:
        return None
    if isinstance(A, np.ndarray):
        return _dense_factor(A, spd)
    A = sp.csc_matrix(A)
    try:
        if spd:
            lu = spla.splu(A, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                           options={"SymmetricMode": True})
        else:
            lu = spla.splu(A)
    except RuntimeError:  # SuperLU: "Factor is exactly singular"
        return None
    pivots = lu.U.diagonal()
    if spd and not (np.all(pivots > 0) and np.array_equal(lu.perm_r, lu.perm_c)):
        return None
    return lu if _regular(np.abs(pivots)) else None


def cholesky(A: np.ndarray):
    """Upper Cholesky factor of a small dense SPD matrix (LAPACK ``potrf``), or ``None`` when
    it is not positive definite or singular (as :func:`factorize`); solve with
    ``lapack.dpotrs(factor, rhs)[0]``. The lean path of the position solvers: no factor
    object, two reductions for the pivot test."""
    c, info = lapack.dpotrf(A)
    if info:
        return None
    d = c.diagonal()
    lo, hi = d.min(), d.max()
    return c if lo * lo >= SINGULAR_PIVOT * hi * hi > 0 else None


def lu_solve(A: np.ndarray, rhs: np.ndarray):
    """``A⁻¹ rhs`` for a small dense matrix by LAPACK ``gesv`` (LU with partial pivoting), or
    ``None`` when ``A`` is singular (the pivot test of :func:`factorize`)."""
    lu, _, x, info = lapack.dgesv(A, rhs)
    if info:
        return None
    d = np.abs(lu.diagonal())
    lo, hi = d.min(), d.max()
    return x if lo >= SINGULAR_PIVOT * hi > 0 else None


def _dense_factor(A: np.ndarray, spd: bool):
    if spd:
        c, info = lapack.dpotrf(A)
        return DenseFactor(c) if info == 0 and _regular(np.diag(c) ** 2) else None
    lu, piv, info = lapack.dgetrf(A)
    return DenseFactor(lu, piv) if info == 0 and _regular(np.abs(np.diag(lu))) else None


def _regular(pivots: np.ndarray) -> bool:
    """Every pivot is finite and at least SINGULAR_PIVOT times the largest (NaN fails)."""
    largest = pivots.max()
    return bool(np.isfinite(largest) and pivots.min() >= SINGULAR_PIVOT * largest > 0)
