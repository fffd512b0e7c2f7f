"""Linear statics of a truss at one configuration m: ``K_m δ_m = F_m`` (eq 1).

:class:`Statics` assembles the stiffness matrix of the free DOFs once, straight from the rods
(supported DOFs are dropped while assembling), factorizes it once and reuses the factor for
every right-hand side. Every rod kind is an elastic bar here (actuators are locked). A
structure that is a mechanism under its supports is refused with the number of free modes and
the nodes they move.

The SPD matrix ``K_ff`` is factorized by SuperLU (``scipy.sparse.linalg.splu``, symmetric mode,
minimum-degree ordering) up to :data:`SUPERLU_LIMIT` free DOFs, and above by a band Cholesky
(LAPACK ``pbtrf``) in the narrower of two band orders of the nodes: reverse Cuthill–McKee, and
a sweep along the structure's longest extent (level by level in a mast). Each node's DOFs stay
together and only the lower band is assembled, straight into LAPACK's band storage.
Many right-hand sides at once are solved block by block with level-3 BLAS.

Every pivot is checked against its own DOF's diagonal entry (:data:`SINGULAR_PIVOT`).
"""

from __future__ import annotations

from functools import cached_property

import numpy as np
import scipy.linalg as la
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numpy.lib.stride_tricks import as_strided
from scipy.linalg import lapack
from scipy.sparse.csgraph import reverse_cuthill_mckee

from .errors import SingularStructureError
from .geometry import expanded_rod_vectors, gram_triplets, rod_vectors, stiffness_matrix

#: a pivot below this fraction of its own DOF's diagonal entry of K means a mechanism
SINGULAR_PIVOT = 1e-10
#: largest number of free DOFs whose free modes are found by a dense eigen-analysis
DENSE_MODE_LIMIT = 4000
#: largest number of free DOFs factorized by SuperLU
SUPERLU_LIMIT = 200
#: right-hand sides from which the band factor is applied block by block (level-3 BLAS)
BLOCKED_RHS = 32
#: smallest column block of the band factor in those solves
PANEL_MIN = 64


class Statics:
    """The factorized stiffness matrix of ``model`` with its supports eliminated.

    Attributes: ``free`` (free DOF indices), ``k`` (EA/L per rod), ``method`` (the
    factorization used: ``"superlu"`` or ``"band"``) and, built on first use,
    ``K`` (full N×N, sparse), ``K_ff`` (free×free, sparse CSC), ``H`` (N×b expanded rod vectors).
    """

    def __init__(self, model):
        self.model = model
        self.k = model.axial_stiffness
        self.free = model.free_dofs
        if self.free.size == 0:
            raise SingularStructureError(f"{model.source}: every DOF is supported; nothing to solve")
        try:
            self._factor = self._factorize()
        except _NotPositiveDefinite:
            _raise_mechanism(self.K_ff, model, self.free)

    def _factorize(self):
        """SuperLU when K_ff is small, else a band Cholesky in the order of :func:`_band_order`."""
        model, free = self.model, self.free
        if free.size <= SUPERLU_LIMIT:
            self.method = "superlu"
            return _superlu(self.K_ff)
        self.method = "band"
        nodes, rods = _coupled_nodes(model)
        order, rank = _dof_order(model, free, nodes[_band_order(model.coords[nodes], rods)])
        return _BandCholesky(_lower_triplets(model, self.k, _free_index(model, free, order), rank),
                             order)

    @cached_property
    def K(self) -> sp.csr_matrix:
        """The full (unsupported) stiffness matrix."""
        return stiffness_matrix(self.model)

    @cached_property
    def K_ff(self) -> sp.csc_matrix:
        """The stiffness matrix of the free DOFs, assembled without the supported ones."""
        n, index = self.free.size, _free_index(self.model, self.free)
        rows, cols, vals = gram_triplets(self.model.coords, self.model.rod_nodes, self.k, index)
        return sp.csc_matrix((vals, (rows, cols)), shape=(n, n))

    @cached_property
    def H(self) -> sp.csc_matrix:
        """The expanded rod vectors ``H`` (N, b) of eq 42."""
        return expanded_rod_vectors(self.model.coords, self.model.rod_nodes)

    def solve(self, F) -> np.ndarray:
        """Displacements for nodal forces ``F`` (length N, or N×k for k right-hand sides).

        Forces at supported DOFs are taken by the supports; the result is zero there.
        """
        F = np.asarray(F, dtype=float)
        out = np.zeros(F.shape)
        out[self.free] = self._factor.solve(F[self.free])
        return out

    def solve_free(self, F_free) -> np.ndarray:
        """``K_ff⁻¹ F_free`` on the free DOFs only (any number of columns)."""
        return self._factor.solve(np.asarray(F_free, dtype=float))

    def displacements(self, case: str) -> np.ndarray:
        """Displacements ``δ`` (length N) under the named load case."""
        return self.solve(self.model.load_vector(case))

    def elongations(self, delta) -> np.ndarray:
        """Rod elongations ``h_iᵀ δ`` (small-displacement, positive when a rod lengthens)."""
        return self.H.T @ np.asarray(delta, dtype=float)

    def axial_forces(self, delta) -> np.ndarray:
        """Axial forces ``k_i h_iᵀ δ`` in N, tension positive."""
        return self.k * self.elongations(delta)

    def energy(self, delta) -> float:
        """Elastic energy ``½ δᵀ K δ``."""
        delta = np.asarray(delta, dtype=float)
        return 0.5 * float(delta @ (self.K @ delta))

    def reactions(self, delta, F) -> np.ndarray:
        """Support reactions ``K δ - F`` (zero at free DOFs up to round-off)."""
        r = self.K @ np.asarray(delta, dtype=float) - np.asarray(F, dtype=float)
        r[self.free] = 0.0
        return r


class _NotPositiveDefinite(Exception):
    """A pivot failed the test of :data:`SINGULAR_PIVOT`: K_ff is singular (a mechanism)."""


def _check_pivots(pivots: np.ndarray, diag: np.ndarray):
    """Each pivot (the Schur complement of its DOF, 0 < pivot <= K_kk for an SPD matrix) is
    compared with that DOF's own diagonal entry, so the test does not change when rods of very
    different stiffness meet (it is invariant under diagonal scaling, like :func:`free_modes`).
    """
    if not (np.all(diag > 0) and np.all(pivots >= SINGULAR_PIVOT * diag)):
        raise _NotPositiveDefinite


def _superlu(K_ff: sp.csc_matrix):
    """Sparse LU of the SPD matrix K_ff without pivoting, refusing a singular one."""
    diag = K_ff.diagonal()
    _check_pivots(diag, diag)
    try:
        lu = spla.splu(K_ff, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                       options={"SymmetricMode": True})
    except RuntimeError:
        raise _NotPositiveDefinite from None
    _check_pivots(np.abs(lu.U.diagonal())[lu.perm_c], diag)   # pivots in K_ff's order
    return lu


class _BandCholesky:
    """``K_ff = L Lᵀ`` in LAPACK's lower band storage (``pbtrf``), the unknowns in their own
    order ``order`` (the free position of each)."""

    def __init__(self, triplets, order: np.ndarray):
        rows, cols, vals = triplets
        offset = rows - cols
        n, width = order.size, int(offset.max(initial=0))
        band = np.bincount(cols * (width + 1) + offset, weights=vals,
                           minlength=n * (width + 1)).reshape(n, width + 1).T   # band[r-c, c]
        diag = band[0].copy()
        self.L, info = lapack.dpbtrf(band, lower=1, overwrite_ab=1)          # in place
        if info != 0:
            raise _NotPositiveDefinite
        _check_pivots(self.L[0] ** 2, diag)
        self.order = order

    def solve(self, B: np.ndarray) -> np.ndarray:
        """``K_ff⁻¹ B`` for B (n,) or (n, k), in the caller's order."""
        X = self._solve(B[self.order].reshape(B.shape[0], -1))
        out = np.empty_like(X)
        out[self.order] = X
        return out.reshape(B.shape)

    def _solve(self, X: np.ndarray) -> np.ndarray:
        """``pbtrs`` (one column at a time) for a few right-hand sides, else block by block
        with level-3 BLAS."""
        if X.shape[1] < BLOCKED_RHS:
            return lapack.dpbtrs(self.L, X, lower=1)[0]
        for s, e, L11, L21 in self._panels:
            X[s:e] = lapack.dtrtrs(L11, X[s:e], lower=1)[0]
            X[e:e + L21.shape[0]] -= L21 @ X[s:e]
        for s, e, L11, L21 in reversed(self._panels):
            X[s:e] -= L21.T @ X[e:e + L21.shape[0]]
            X[s:e] = lapack.dtrtrs(L11, X[s:e], lower=1, trans=1)[0]
        return X

    @cached_property
    def _panels(self) -> list:
        """The factor cut into column blocks ``s:e`` of at least the bandwidth: (s, e, L11, L21)
        with L11 the lower-triangular diagonal block and L21 the band rows ``e:e+width`` below."""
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


def _dof_order(model, free: np.ndarray, node_order: np.ndarray):
    """The free positions with the nodes in ``node_order`` (each node's free DOFs together, in
    direction order) and each node's rank in that order (-1 for nodes not in it)."""
    dofs = (node_order[:, None] * model.dim + np.arange(model.dim)).ravel()
    order = _free_index(model, free)[dofs]
    rank = np.full(model.n_nodes, -1, dtype=np.intp)
    rank[node_order] = np.arange(node_order.size)
    return order[order >= 0], rank


def _free_index(model, free: np.ndarray, order=None) -> np.ndarray:
    """Row of each global DOF in the assembled K_ff (-1 at supported DOFs); ``order``
    (optional) lists the free positions in the order of the rows."""
    index = np.full(model.n_dofs, -1, dtype=np.intp)
    index[free if order is None else free[order]] = np.arange(free.size)
    return index


def _lower_triplets(model, k: np.ndarray, index: np.ndarray, rank: np.ndarray):
    """COO triplets of the lower triangle of ``K_ff = Σ k_i h_i h_iᵀ`` (eq 1) with the DOFs
    renumbered by ``index``, in an order that keeps each node's DOFs together, nodes ranked
    by ``rank``: per rod, the lower triangles of its two diagonal node blocks ``k c cᵀ`` and the
    off-diagonal block ``-k c cᵀ`` in the rows of its later node. Supported DOFs are dropped."""
    dim = model.dim
    _, _, c = rod_vectors(model.coords, model.rod_nodes)
    kcc = (k[:, None, None] * c[:, :, None]) * c[:, None, :]          # (b, dim, dim)
    a, b = model.rod_nodes.T
    later = rank[a] > rank[b]
    hi = index[np.where(later, a, b)[:, None] * dim + np.arange(dim)]
    lo = index[np.where(later, b, a)[:, None] * dim + np.arange(dim)]
    i, j = np.tril_indices(dim)
    rows = np.hstack([hi[:, i], lo[:, i], np.repeat(hi, dim, axis=1)]).ravel()
    cols = np.hstack([hi[:, j], lo[:, j], np.tile(lo, dim)]).ravel()
    vals = np.hstack([kcc[:, i, j], kcc[:, i, j], -kcc.reshape(-1, dim * dim)]).ravel()
    keep = (rows >= 0) & (cols >= 0)
    return rows[keep], cols[keep], vals[keep]


def _coupled_nodes(model):
    """The nodes with a free DOF and the rods between two of them, in their numbering (rods
    to fully supported nodes do not couple unknowns)."""
    nodes = np.flatnonzero(~model.fixed.all(axis=1))
    renumber = np.full(model.n_nodes, -1, dtype=np.intp)
    renumber[nodes] = np.arange(nodes.size)
    rods = renumber[model.rod_nodes]
    return nodes, rods[(rods >= 0).all(axis=1)]


def _band_order(coords: np.ndarray, rods: np.ndarray) -> np.ndarray:
    """A band order of the nodes: the narrower of reverse Cuthill–McKee on the rod graph and a
    sweep along the longest extent (nodes sorted by that coordinate, then by the others), which
    suits long structures."""
    n = len(coords)
    graph = sp.csr_matrix((np.ones(2 * len(rods)), (rods.ravel(), rods[:, ::-1].ravel())),
                          shape=(n, n))
    axis = int(np.argmax(np.ptp(coords, axis=0)))
    keys = coords[:, [d for d in range(coords.shape[1]) if d != axis] + [axis]].T
    orders = [reverse_cuthill_mckee(graph, symmetric_mode=True), np.lexsort(keys)]
    return min(orders, key=lambda order: _node_bandwidth(order, rods))


def _node_bandwidth(order: np.ndarray, rods: np.ndarray) -> int:
    """Largest rank difference of the two ends of a rod, nodes ranked by ``order``."""
    rank = np.empty(order.size, dtype=np.intp)
    rank[order] = np.arange(order.size)
    return int(np.abs(rank[rods[:, 0]] - rank[rods[:, 1]]).max(initial=0))


def free_modes(K_ff: sp.spmatrix, tol: float = SINGULAR_PIVOT) -> np.ndarray:
    """Orthonormal basis (n_free, g) of the numerical null space of a PSD matrix.

    The matrix is first scaled by its diagonal so that ``tol`` is relative.
    """
    A = K_ff.toarray() if sp.issparse(K_ff) else np.asarray(K_ff, dtype=float)
    d = np.diag(A).copy()
    d[d <= 0] = 1.0
    s = 1.0 / np.sqrt(d)
    w, V = la.eigh(A * s[:, None] * s[None, :])
    null = V[:, w < tol * max(float(w.max()), 1e-300)]
    # back to unscaled coordinates: K (S v) = 0 where S = diag(s)
    modes = null * s[:, None]
    if modes.size:
        modes, _ = np.linalg.qr(modes)
    return modes


def _raise_mechanism(K_ff, model, free):
    n = K_ff.shape[0]
    if n > DENSE_MODE_LIMIT:
        raise SingularStructureError(
            f"{model.source}: the structure is a mechanism under its supports "
            f"(K is singular; {n} free DOFs are too many to list its free modes)")
    modes = free_modes(K_ff)
    g = max(modes.shape[1], 1)
    moving = np.zeros(model.n_dofs)
    if modes.size:
        moving[free] = np.max(np.abs(modes), axis=1)
    per_node = moving.reshape(model.n_nodes, model.dim).max(axis=1)
    nodes = [model.node_ids[i] for i in np.flatnonzero(per_node > 1e-6 * max(per_node.max(), 1e-300))]
    shown = ", ".join(nodes[:12]) + (f" and {len(nodes) - 12} more" if len(nodes) > 12 else "")
    raise SingularStructureError(
        f"{model.source}: the structure is a mechanism under its supports: {g} free "
        f"mode{'s' if g != 1 else ''} moving node{'s' if len(nodes) != 1 else ''} {shown or '(none found)'}")
