"""Linear statics of a truss at one configuration m: ``K_m δ_m = F_m`` (eq 1).

:class:`Statics` assembles the sparse stiffness matrix once, eliminates the supported DOFs,
factorizes it once and reuses the factor for every right-hand side. Every rod kind is an
elastic bar here (actuators are locked). A structure that is a mechanism under its
supports is refused with the number of free modes and the nodes they move.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as la
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from .errors import SingularStructureError
from .geometry import expanded_rod_vectors, stiffness_matrix

#: a pivot below this fraction of its own DOF's diagonal entry of K means a mechanism
SINGULAR_PIVOT = 1e-10
#: largest number of free DOFs whose free modes are found by a dense eigen-analysis
DENSE_MODE_LIMIT = 4000


class Statics:
    """The factorized stiffness matrix of ``model`` with its supports eliminated.

    Attributes: ``K`` (full N×N, sparse), ``free`` (free DOF indices), ``K_ff`` (free×free,
    sparse CSC), ``H`` (N×b expanded rod vectors), ``k`` (EA/L per rod).
    """

    def __init__(self, model):
        self.model = model
        self.k = model.axial_stiffness
        self.H = expanded_rod_vectors(model.coords, model.rod_nodes)
        self.K = stiffness_matrix(model)
        self.free = model.free_dofs
        self.K_ff = self.K[self.free][:, self.free].tocsc()
        self._lu = _factorize(self.K_ff, model, self.free)

    def solve(self, F) -> np.ndarray:
        """Displacements for nodal forces ``F`` (length N, or N×k for k right-hand sides).

        Forces at supported DOFs are taken by the supports; the result is zero there.
        """
        F = np.asarray(F, dtype=float)
        out = np.zeros(F.shape)
        rhs = F[self.free]
        out[self.free] = self._lu.solve(rhs)
        return out

    def solve_free(self, F_free) -> np.ndarray:
        """``K_ff⁻¹ F_free`` on the free DOFs only (any number of columns)."""
        return self._lu.solve(np.asarray(F_free, dtype=float))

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


def _factorize(K_ff: sp.csc_matrix, model, free: np.ndarray):
    """Sparse LU of the SPD matrix K_ff, refusing a singular one (a mechanism).

    Each pivot (the Schur complement of its DOF, 0 < pivot <= K_kk for an SPD matrix) is
    compared with that DOF's own diagonal entry, so the test does not change when rods of
    very different stiffness meet (it is invariant under diagonal scaling, like
    :func:`free_modes`).
    """
    if K_ff.shape[0] == 0:
        raise SingularStructureError(f"{model.source}: every DOF is supported; nothing to solve")
    diag = K_ff.diagonal()
    if not np.all(diag > 0):
        _raise_mechanism(K_ff, model, free)
    try:
        lu = spla.splu(K_ff, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                       options={"SymmetricMode": True})
    except RuntimeError:
        _raise_mechanism(K_ff, model, free)
    pivots = np.abs(lu.U.diagonal())[lu.perm_c]   # pivot of each free DOF, in K_ff's order
    if np.any(pivots < SINGULAR_PIVOT * diag):
        _raise_mechanism(K_ff, model, free)
    return lu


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
