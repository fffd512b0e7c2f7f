"""Linear statics of a truss at one configuration m: ``K_m δ_m = F_m`` (eq 1).

:class:`Statics` assembles the lower triangle of the stiffness matrix of the unknowns once,
straight from the rods into LAPACK's storage, factorizes it by Cholesky once and reuses the
factor for every right-hand side. Every rod kind is an elastic bar here (actuators are locked).
A structure that is a mechanism under its supports is refused with the number of free modes and
the nodes they move.

The unknowns are the DOFs of the nodes that have a free DOF, node by node (nodes supported in
every direction drop out). A supported direction of such a node stays an unknown, with a unit
diagonal and no coupling, so that it solves to zero and every node holds ``dim`` consecutive
unknowns: each rod's entries then lie at fixed offsets from its two nodes' positions. Up to
:data:`ORDER_LIMIT` unknowns the nodes keep their own order (no ordering to compute) and
the matrix is dense (LAPACK ``potrf``, far cheaper than a sparse factorization's set-up at that
size), or a band (``pbtrf``) when that order already makes one narrower than half the matrix
(a generated mast numbered level by level); above, it is a band in the narrower of two band
orders of the nodes: reverse Cuthill–McKee, and a sweep along the structure's longest extent.
Many right-hand sides at once are solved block by block with level-3 BLAS
(:class:`~vgtcore.linalg.LowerCholesky`, from :data:`~vgtcore.linalg.BLOCKED_RHS` of them).

Every pivot is checked against its own DOF's diagonal entry (:data:`MECHANISM_PIVOT`).
"""

from __future__ import annotations

from functools import cached_property

import numpy as np
import scipy.linalg as la
import scipy.sparse as sp
from scipy.sparse.csgraph import reverse_cuthill_mckee

from .errors import ModelError, SingularStructureError
from .geometry import expanded_rod_vectors, gram_triplets, rod_lengths, stiffness_matrix
from .initial_strain import axial_forces
from .linalg import LowerCholesky

#: a pivot below this fraction of its own DOF's diagonal entry of K means a mechanism. The
#: fraction is what the DOF keeps of its own stiffness once the DOFs before it are
#: eliminated: below 10⁻¹⁰ it would move 10¹⁰ times as far as its own rods allow, and the
#: threshold (about 10⁶ ε) leaves room above the round-off a true mechanism's pivot keeps.
#: Relative to the DOF's own entry, it does not change when rods of very different stiffness
#: meet (unlike the ratio test of :mod:`vgtcore.linalg`)
MECHANISM_PIVOT = 1e-10
#: largest number of free DOFs whose free modes are found by a dense eigen-analysis
DENSE_MODE_LIMIT = 4000
#: largest number of unknowns kept in their nodes' own order (dense or band); above, a band order
ORDER_LIMIT = 200


class Statics:
    """The factorized stiffness matrix of ``model`` with its supports eliminated.

    Attributes: ``free`` (free DOF indices), ``k`` (EA/L per rod), ``method`` (the
    factorization used: ``"dense"`` or ``"band"``) and, built on first use,
    ``K`` (full N×N, sparse), ``K_ff`` (free×free, sparse CSC), ``H`` (N×b expanded rod vectors).
    """

    def __init__(self, model):
        self.model = model
        self.free = model.free_dofs
        if self.free.size == 0:
            raise SingularStructureError(f"{model.source}: every DOF is supported; nothing to solve")
        r, length = rod_lengths(model.coords, model.rod_nodes)
        self.k = model.E * model.A / length
        try:
            self._factor = self._factorize((r * (np.sqrt(self.k) / length)[:, None]).T)
        except _NotPositiveDefinite:
            _raise_mechanism(self.K_ff, model, self.free)

    def _factorize(self, g: np.ndarray):
        """Cholesky of the unknowns, the nodes in their own order up to :data:`ORDER_LIMIT`
        unknowns, else in the order of :func:`_band_order`. ``g`` (dim, b) holds ``√k_i c_i``,
        so that ``g gᵀ = k c cᵀ``."""
        model = self.model
        nodes = (~model.fixed.all(axis=1)).nonzero()[0]
        natural = model.dim * nodes.size <= ORDER_LIMIT
        factor = _Cholesky(model, g, nodes if natural else _band_order(model, nodes), natural)
        self.method = "band" if factor.band else "dense"
        return factor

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
        out[self.free] = self.solve_free(F[self.free])
        return out

    def solve_free(self, F_free) -> np.ndarray:
        """``K_ff⁻¹ F_free`` on the free DOFs only (any number of columns); displacements that
        overflow double precision (stiffnesses far too small for the forces) are refused."""
        out = self._factor.solve(np.asarray(F_free, dtype=float))
        if not np.isfinite(out).all():
            raise ModelError(f"{self.model.source}: the displacements overflow double "
                             f"precision: the axial stiffnesses E·A/L (down to "
                             f"{self.k.min():.3g} N/m) are too small for the forces: check "
                             f"the model's units")
        return out

    def displacements(self, case) -> np.ndarray:
        """Displacements ``δ`` (length N) under a load case: its name, a combination such as
        ``"1.2*dead+1.5*wind"`` or ``{case: factor}`` (:meth:`Model.case_vector`)."""
        return self.solve(self.model.case_vector(case))

    def elongations(self, delta) -> np.ndarray:
        """Rod elongations ``h_iᵀ δ`` (small-displacement, positive when a rod lengthens)."""
        return self.H.T @ np.asarray(delta, dtype=float)

    def axial_forces(self, delta, e0=None) -> np.ndarray:
        """Axial forces ``N_i = k_i (h_iᵀ δ − e⁰_i)`` in N, tension positive; ``e0``: the rods'
        free elongations (thermal and fabrication, :mod:`vgtcore.initial_strain`), none when
        not given. ``delta`` (N,) or (N, r) with ``e0`` (b,) or (b, r)."""
        return axial_forces(self.k, self.elongations(delta), e0)

    def case_axial_forces(self, case: str, delta=None) -> np.ndarray:
        """Axial forces (b,) of a fixed load case (its initial strains taken off); ``delta``:
        its displacements when already solved."""
        delta = self.displacements(case) if delta is None else delta
        return self.axial_forces(delta, self.model.free_elongations(case))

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
    """A pivot failed the test of :data:`MECHANISM_PIVOT`: K_ff is singular (a mechanism)."""


def _check_pivots(pivots: np.ndarray, diag: np.ndarray):
    """Each pivot (the Schur complement of its DOF, 0 < pivot <= K_kk for an SPD matrix) is
    compared with that DOF's own diagonal entry, so the test does not change when rods of very
    different stiffness meet (it is invariant under diagonal scaling, like :func:`free_modes`).
    The factorization has succeeded, so the pivots, and with them the diagonal, are positive.
    """
    if not (pivots >= MECHANISM_PIVOT * diag).all():
        raise _NotPositiveDefinite


class _Cholesky:
    """``K = L Lᵀ`` over the unknowns of ``nodes`` (DOF d of the p-th node is unknown
    ``dim·p + d``), a :class:`~vgtcore.linalg.Factor` over the free DOFs: assembled into
    LAPACK's lower band storage (``stride`` = the bandwidth) — always when ``nodes`` are not
    in their ``natural`` order, else when the band is narrower than half the matrix — or dense
    (``stride`` = the number of unknowns), and factorized there
    (:class:`~vgtcore.linalg.LowerCholesky`). Both store entry (row, col) of the lower
    triangle at ``col·stride + row`` of a column-major array, so one assembly serves both.
    """

    def __init__(self, model, g: np.ndarray, nodes: np.ndarray, natural: bool):
        dim, count = model.dim, nodes.size
        self.size = dim * count
        rank = np.full(model.n_nodes, count, dtype=np.intp)       # unranked: past the last
        rank[nodes] = np.arange(count)
        ra, rb = np.take(rank, model.rod_nodes.T)
        q, p = np.minimum(ra, rb), np.maximum(ra, rb)             # each rod's earlier, later
        node_width = int(((p - q) * (p < count)).max(initial=0))  # rods to unranked left out
        width = dim * (node_width + 1) - 1                        # the bandwidth in unknowns
        self.band = band = not natural or 2 * (width + 1) < self.size
        stride = width if band else self.size
        held = model.fixed[nodes].ravel().nonzero()[0]            # supported unknowns
        column = stride + 1 if band else stride
        end = self.size * column
        flat, vals = _lower_entries(model, g, q, p, (ra > rb) if held.size else None, count,
                                    stride)
        A = np.bincount(flat, vals, minlength=(self.size + dim - 1) * (stride + 1) + 1)
        A[held * (stride + 1)] = 1.0
        diag = A[:end:stride + 1].copy()
        A = A[:end].reshape(self.size, column).T                   # column-major, no copy
        self.factor = LowerCholesky.of(A, band)
        if self.factor is None:
            raise _NotPositiveDefinite
        _check_pivots(self.factor.pivots(), diag)
        self.position = None            # nothing held, own order: the free DOFs are the unknowns
        if held.size or not natural:
            free = model.free_dofs
            self.position = dim * rank[free // dim] + free % dim   # unknown of each free DOF

    def solve(self, B: np.ndarray) -> np.ndarray:
        """``K_ff⁻¹ B`` for B (n_free,) or (n_free, k) on the free DOFs."""
        if self.position is None:
            return self.factor.solve(B)
        Y = np.zeros((self.size,) + B.shape[1:])
        Y[self.position] = B
        return self.factor.solve(Y)[self.position]


def _entry_pattern(dim: int):
    """The lower-triangle entries of K that one rod adds, per node block (the lower triangles
    of the two diagonal blocks, then the later node's rows × the earlier's columns): the rows
    (I, J) of ``[g_e; g_l; -g_e]`` whose products are the values (``g = √k c`` at the rod's
    earlier and later node), the entries' row and column offsets in their block, and the number
    of entries per block."""
    i, j = np.tril_indices(dim)
    ia, ja = np.divmod(np.arange(dim * dim), dim)
    I = np.concatenate([i, dim + i, dim + ia])
    J = np.concatenate([j, dim + j, 2 * dim + ja])
    return I, J, np.concatenate([i, i, ia]), np.concatenate([j, j, ja]), [i.size, i.size, dim * dim]


_PATTERNS = {dim: _entry_pattern(dim) for dim in (2, 3)}


def _lower_entries(model, g: np.ndarray, q: np.ndarray, p: np.ndarray, swapped, count: int,
                   stride: int):
    """Storage positions ``col·stride + row`` and values of the lower triangle of
    ``K = Σ k_i h_i h_iᵀ`` (eq 1) over the unknowns of the ``count`` ranked nodes: per rod, the
    lower triangles of its two diagonal node blocks ``k c cᵀ`` and the block ``-k c cᵀ`` in the
    rows of its later node. ``g`` (dim, b) holds ``√k_i c_i``, ``q`` ≤ ``p`` the ranks of each
    rod's earlier and later node. An unranked node (rank ``count``, supported in every
    direction) is always a rod's later node: its block lies past the last unknown and the
    coupling block is zero. ``swapped`` (the rods whose later node is their first), given when
    some ranked node is supported in some direction: the entries of those directions are zero.
    Arrays are laid out entry by rod, so that every gather copies whole rows."""
    dim = model.dim
    I, J, row, col, counts = _PATTERNS[dim]
    base = np.empty((3, q.size), dtype=np.intp)                   # each block's first entry
    np.multiply(q, dim * (stride + 1), out=base[0])
    np.multiply(p, dim * (stride + 1), out=base[1])
    np.multiply(q, dim * stride, out=base[2])
    base[2] += dim * p
    if swapped is not None:
        ends = np.where(swapped, model.rod_nodes[:, ::-1].T, model.rod_nodes.T)
        free = ~model.fixed.T
        ge, gl = g * free[:, ends[0]], g * free[:, ends[1]]
    else:
        ge, gl = g, g * (p < count)
    cols = np.concatenate([ge, gl, -ge])
    flat = np.repeat(base, counts, axis=0)
    flat += (col * stride + row)[:, None]
    vals = cols[I]
    vals *= cols[J]
    return flat.ravel(), vals.ravel()


def _free_index(model, free: np.ndarray) -> np.ndarray:
    """Row of each global DOF in the assembled K_ff (-1 at supported DOFs)."""
    index = np.full(model.n_dofs, -1, dtype=np.intp)
    index[free] = np.arange(free.size)
    return index


def _band_order(model, nodes: np.ndarray) -> np.ndarray:
    """A band order of ``nodes``: the narrower of reverse Cuthill–McKee on the graph of the
    rods between them and a sweep along the longest extent (nodes sorted by that coordinate,
    then by the others), which suits long structures."""
    n = nodes.size
    renumber = np.full(model.n_nodes, -1, dtype=np.intp)
    renumber[nodes] = np.arange(n)
    a, b = np.take(renumber, model.rod_nodes.T)
    coupling = (a >= 0) & (b >= 0)                 # rods to fully held nodes couple nothing
    a, b = a[coupling], b[coupling]
    coords = model.coords[nodes]
    axis = int(np.argmax(coords.max(axis=0) - coords.min(axis=0)))
    keys = [coords[:, d] for d in range(coords.shape[1]) if d != axis] + [coords[:, axis]]
    orders = [reverse_cuthill_mckee(_adjacency(a, b, n), symmetric_mode=True), np.lexsort(keys)]
    return nodes[min(orders, key=lambda order: _node_bandwidth(order, a, b))]


def _adjacency(a: np.ndarray, b: np.ndarray, n: int) -> sp.csr_matrix:
    """The (n, n) adjacency pattern of the graph of rods ``a``–``b`` in CSR form, each row's
    neighbours in rod order."""
    tail, head = np.concatenate([a, b]), np.concatenate([b, a])
    indptr = np.zeros(n + 1, dtype=np.int32)
    np.cumsum(np.bincount(tail, minlength=n), out=indptr[1:])
    indices = head[np.argsort(tail, kind="stable")].astype(np.int32)
    return sp.csr_matrix((np.ones(tail.size), indices, indptr), shape=(n, n))


def _node_bandwidth(order: np.ndarray, a: np.ndarray, b: np.ndarray) -> int:
    """Largest rank difference of the two ends of a rod ``a``–``b``, nodes ranked by ``order``."""
    rank = np.empty(order.size, dtype=np.intp)
    rank[order] = np.arange(order.size)
    return int(np.abs(rank[a] - rank[b]).max(initial=0))


def free_modes(K_ff: sp.spmatrix, tol: float = MECHANISM_PIVOT) -> np.ndarray:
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
        f"mode{'s' if g != 1 else ''} moving node{'s' if len(nodes) != 1 else ''} "
        f"{shown or '(none found)'}")
