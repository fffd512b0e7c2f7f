"""Factorizations behind every linear solve of vgtcore, all with one interface.

A factor (:class:`Factor`) is an object with ``solve(rhs)``: ``A⁻¹ rhs`` for one right-hand
side (a vector) or many (the columns of a matrix). They are made by

* :func:`factorize` — a square matrix, dense (LAPACK) or sparse (SuperLU), Cholesky for an
  SPD one or LU: the position problems (G and the Hessians of eqs 32, 59, 77; B of eq 74) and
  the kinematics (G, eqs 35-36);
* :meth:`Cholesky.of` and :meth:`LU.of` (:meth:`LU.with_solution`: with its first solve, in one
  LAPACK call) — the same dense factors without the dispatch, for the lean path of the
  position problems (small matrices, many iterations: call overhead is their cost);
* :meth:`LowerCholesky.of` — ``K = L Lᵀ`` (eq 1) from a matrix the statics assembled straight
  into LAPACK's lower dense or band storage; many right-hand sides are solved block by block
  with level-3 BLAS.

They return ``None`` when the matrix is singular — or, for Cholesky, not positive definite —
so that a solver can say *why* it stops (a singular position, an indefinite Hessian, a
mechanism) instead of raising from deep inside. Singular means a pivot below
:data:`SINGULAR_PIVOT_RATIO` times the largest one; the statics apply their own test per DOF
to :meth:`LowerCholesky.pivots` (:mod:`vgtcore.statics`). SuperLU's factor object
(:func:`scipy.sparse.linalg.splu`) is a :class:`Factor` as it is.
"""

from __future__ import annotations

import math
from functools import cached_property
from typing import Protocol

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numpy.lib.stride_tricks import as_strided
from scipy.linalg import lapack

#: a pivot below this fraction of the largest pivot marks a singular matrix: the ratio is
#: roughly the reciprocal condition number, and below 10⁻¹² (about 10⁴ ε) a solve keeps
#: fewer than about four correct digits, so a position solver would iterate on round-off
#: (the statics test each pivot against its own DOF instead: :mod:`vgtcore.statics`)
SINGULAR_PIVOT_RATIO = 1e-12
#: right-hand sides from which a band factor is applied block by block (level-3 BLAS)
BLOCKED_RHS = 32
#: smallest column block of the band factor in those solves
PANEL_MIN = 64


class Factor(Protocol):
    """A factorized square matrix ``A``."""

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        """``A⁻¹ rhs`` for ``rhs`` of shape (n,) or (n, k)."""


class Cholesky:
    """``A = Uᵀ U`` of a dense SPD matrix (LAPACK ``potrf``, upper factor)."""

    __slots__ = ("factor",)

    def __init__(self, factor: np.ndarray):
        self.factor = factor

    @classmethod
    def of(cls, A: np.ndarray) -> Cholesky | None:
        """The factor of ``A``, or None when it is not positive definite or is singular."""
        c, info = lapack.dpotrf(A)
        if info:
            return None
        d = c.diagonal()                   # the pivots of L D Lᵀ are d²
        lo, hi = d.min(), d.max()
        return cls(c) if _regular(lo * lo, hi * hi) else None

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        return lapack.dpotrs(self.factor, rhs)[0]


class LU:
    """``P A = L U`` of a dense square matrix (LAPACK ``getrf``, partial pivoting)."""

    __slots__ = ("lu", "piv")

    def __init__(self, lu: np.ndarray, piv: np.ndarray):
        self.lu, self.piv = lu, piv

    @classmethod
    def of(cls, A: np.ndarray) -> LU | None:
        """The factor of ``A``, or None when it is singular."""
        lu, piv, info = lapack.dgetrf(A)
        if info:
            return None
        d = np.abs(lu.diagonal())
        return cls(lu, piv) if _regular(d.min(), d.max()) else None

    @classmethod
    def with_solution(cls, A: np.ndarray, rhs: np.ndarray):
        """``(factor, A⁻¹ rhs)`` of one LAPACK call (``gesv``: the factor of :meth:`of` and
        its first solve), or ``(None, None)`` when ``A`` is singular."""
        lu, piv, x, info = lapack.dgesv(A, rhs)
        if info:
            return None, None
        d = np.abs(lu.diagonal())
        return (cls(lu, piv), x) if _regular(d.min(), d.max()) else (None, None)

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        return lapack.dgetrs(self.lu, self.piv, rhs)[0]


def factorize(A, spd: bool = False) -> Factor | None:
    """The factor of a square matrix, or ``None`` when it is singular.

    A dense ``ndarray`` is factorized by LAPACK (:class:`Cholesky`, :class:`LU`), a sparse
    matrix by SuperLU. ``spd=True`` (G, K, the Hessians of eqs 59/77 over the free DOFs):
    Cholesky (dense) or symmetric-mode diagonal pivoting (sparse), and ``None`` also when the
    matrix is not positive definite (a pivot ≤ 0 of ``L D Lᵀ``). Otherwise (the bordered
    matrix B of eq 74) LU with partial pivoting.
    """
    if A.shape[0] == 0:
        return None
    if isinstance(A, np.ndarray):
        return Cholesky.of(A) if spd else LU.of(A)
    A = sp.csc_matrix(A)
    try:
        if spd:
            lu = spla.splu(A, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                           options={"SymmetricMode": True})
        else:
            lu = spla.splu(A)
    except RuntimeError:  # SuperLU: "Factor is exactly singular"
        return None
    d = lu.U.diagonal()
    if spd and not (np.all(d > 0) and np.array_equal(lu.perm_r, lu.perm_c)):
        return None
    pivots = np.abs(d)
    return lu if _regular(pivots.min(), pivots.max()) else None


class LowerCholesky:
    """``A = L Lᵀ`` in LAPACK's lower storage, column-major: dense (``potrf``) or band
    (``pbtrf``: row ``d`` of the array holds diagonal ``d``) — the statics' K (eq 1)."""

    def __init__(self, L: np.ndarray, band: bool):
        self.L, self.band = L, band

    @classmethod
    def of(cls, A: np.ndarray, band: bool) -> LowerCholesky | None:
        """The factor of ``A`` (overwritten), or None when it is not positive definite."""
        if band:
            L, info = lapack.dpbtrf(A, lower=1, overwrite_ab=1)
        else:
            L, info = lapack.dpotrf(A, lower=1, overwrite_a=1, clean=0)
        return cls(L, band) if info == 0 else None

    def pivots(self) -> np.ndarray:
        """The pivots of ``L D Lᵀ``: the squared diagonal of L."""
        return (self.L[0] if self.band else np.diagonal(self.L)) ** 2

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        """``potrs``/``pbtrs`` for a few right-hand sides, else (band) block by block with
        level-3 BLAS."""
        X = rhs.reshape(rhs.shape[0], -1)
        if not self.band:
            return lapack.dpotrs(self.L, X, lower=1)[0].reshape(rhs.shape)
        if X.shape[1] < BLOCKED_RHS:
            return lapack.dpbtrs(self.L, X, lower=1)[0].reshape(rhs.shape)
        X = X.copy()
        for s, e, L11, L21 in self._panels:
            X[s:e] = lapack.dtrtrs(L11, X[s:e], lower=1)[0]
            X[e:e + L21.shape[0]] -= L21 @ X[s:e]
        for s, e, L11, L21 in reversed(self._panels):
            X[s:e] -= L21.T @ X[e:e + L21.shape[0]]
            X[s:e] = lapack.dtrtrs(L11, X[s:e], lower=1, trans=1)[0]
        return X.reshape(rhs.shape)

    @cached_property
    def _panels(self) -> list:
        """The band factor cut into column blocks ``s:e`` of at least the bandwidth:
        (s, e, L11, L21) with L11 the lower-triangular diagonal block and L21 the band rows
        ``e:e+width`` below."""
        width, n = self.L.shape[0] - 1, self.L.shape[1]
        size = max(width, PANEL_MIN)
        panels = []
        for s in range(0, n, size):
            e = min(s + size, n)
            below = min(e + width, n) - e
            P = np.zeros((e - s + below + width, e - s), order="F")   # room for the band's tail
            diagonals = as_strided(P, shape=(e - s, width + 1), strides=((P.shape[0] + 1) * 8, 8))
            diagonals[:] = self.L[:, s:e].T                          # column j: rows j..j+width
            panels.append((s, e, P[:e - s].copy(order="F"), P[e - s:e - s + below].copy(order="F")))
        return panels


def _regular(lo, hi) -> bool:
    """The smallest pivot ``lo`` is at least SINGULAR_PIVOT_RATIO times the largest ``hi``,
    which is finite and positive (NaN fails)."""
    return lo >= SINGULAR_PIVOT_RATIO * hi > 0 and hi < math.inf
