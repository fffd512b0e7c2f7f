"""Rod geometry and the sparse matrices built from it, vectorized over all rods.

Rod i runs from node a to node b: ``r = x_b - x_a``, ``l = |r|``, ``c = r / l``. Its expanded
rod vector ``h_i`` (length N) holds ``-c`` at a's DOFs and ``+c`` at b's (eq 42), so that
``h_iᵀ x = l_i`` (eq 44), ``ḡ_i = h_i h_iᵀ`` (eq 44) and ``G = Σ ḡ_i = H Hᵀ`` (eq 32) with
``H = [h_1 … h_b]``. The stiffness matrix is ``K = H diag(k) Hᵀ`` with ``k = EA/L`` (eq 31),
and the complementary matrix ``t̄_i`` of eq 58 is ``(e_a - e_b)(e_a - e_b)ᵀ ⊗ I_dim``.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp


def rod_vectors(coords: np.ndarray, rod_nodes: np.ndarray):
    """Return ``r`` (b, dim), lengths ``l`` (b,) and unit vectors ``c`` (b, dim)."""
    r, l = rod_lengths(coords, rod_nodes)
    return r, l, r / l[:, None]


def rod_lengths(coords: np.ndarray, rod_nodes: np.ndarray):
    """Return ``r`` (b, dim) and lengths ``l`` (b,)."""
    ends = np.take(coords, rod_nodes.T, axis=0)                  # (2, b, dim)
    r = ends[1] - ends[0]
    return r, np.sqrt(np.einsum("ij,ij->i", r, r))


def rod_dofs(rod_nodes: np.ndarray, dim: int) -> np.ndarray:
    """(b, 2*dim) global DOF indices of each rod: a's DOFs then b's."""
    d = np.arange(dim)
    return np.hstack([rod_nodes[:, :1] * dim + d, rod_nodes[:, 1:] * dim + d])


def expanded_rod_vectors(coords: np.ndarray, rod_nodes: np.ndarray, scale=None) -> sp.csc_matrix:
    """The matrix ``H`` (N, b) whose column i is ``h_i`` (eq 42), optionally times ``scale_i``."""
    n, dim = coords.shape
    _, _, c = rod_vectors(coords, rod_nodes)
    vals = np.hstack([-c, c])
    if scale is not None:
        vals = vals * np.asarray(scale, dtype=float)[:, None]
    b = len(rod_nodes)
    rows = rod_dofs(rod_nodes, dim).ravel()
    cols = np.repeat(np.arange(b), 2 * dim)
    return sp.csc_matrix((vals.ravel(), (rows, cols)), shape=(n * dim, b))


def weighted_gram(coords: np.ndarray, rod_nodes: np.ndarray, weights) -> sp.csr_matrix:
    """``Σ w_i h_i h_iᵀ`` as a sparse (N, N) matrix: K for w = EA/L, G (eq 32) for w = 1."""
    n, dim = coords.shape
    rows, cols, vals = gram_triplets(coords, rod_nodes, weights)
    return sp.csr_matrix((vals, (rows, cols)), shape=(n * dim, n * dim))


def gram_triplets(coords: np.ndarray, rod_nodes: np.ndarray, weights, index=None):
    """COO triplets ``(rows, cols, values)`` of ``Σ w_i h_i h_iᵀ`` (duplicates not yet summed).

    ``index`` (N,) renumbers the DOFs; the rows and columns of DOFs with ``index < 0`` are
    dropped, so that supported DOFs are eliminated while assembling (``K_ff`` of eq 1).
    """
    dim = coords.shape[1]
    _, _, c = rod_vectors(coords, rod_nodes)
    w = np.broadcast_to(np.asarray(weights, dtype=float), (len(rod_nodes),))
    h = np.hstack([-c, c])                                   # (b, 2dim) local h_i
    local = w[:, None, None] * h[:, :, None] * h[:, None, :]  # (b, 2dim, 2dim)
    dofs = rod_dofs(rod_nodes, dim)
    if index is not None:
        dofs = np.asarray(index)[dofs]
    m = dofs.shape[1]
    rows = np.repeat(dofs, m, axis=1).ravel()
    cols = np.tile(dofs, (1, m)).ravel()
    vals = local.ravel()
    if index is not None:
        keep = (rows >= 0) & (cols >= 0)
        rows, cols, vals = rows[keep], cols[keep], vals[keep]
    return rows, cols, vals


def weighted_t(rod_nodes: np.ndarray, n_nodes: int, dim: int, weights) -> sp.csr_matrix:
    """``Σ w_i t̄_i`` (eq 58) as a sparse (N, N) matrix."""
    w = np.broadcast_to(np.asarray(weights, dtype=float), (len(rod_nodes),))
    t = np.kron(np.array([[1.0, -1.0], [-1.0, 1.0]]), np.eye(dim))
    local = w[:, None, None] * t[None, :, :]
    return _assemble(local, rod_dofs(rod_nodes, dim), n_nodes * dim)


def geometric_matrix(coords: np.ndarray, rod_nodes: np.ndarray) -> sp.csr_matrix:
    """The geometric matrix ``G = Σ ḡ_i`` (eq 32)."""
    return weighted_gram(coords, rod_nodes, 1.0)


def stiffness_matrix(model) -> sp.csr_matrix:
    """The full (unsupported) stiffness matrix ``K = Σ (EA/L)_i h_i h_iᵀ`` of a model (eq 1)."""
    return weighted_gram(model.coords, model.rod_nodes, model.axial_stiffness)


def _assemble(local: np.ndarray, dofs: np.ndarray, n: int) -> sp.csr_matrix:
    """Sum per-rod (m, m) blocks ``local`` into an (n, n) sparse matrix at ``dofs`` (b, m)."""
    m = dofs.shape[1]
    rows = np.repeat(dofs, m, axis=1).ravel()
    cols = np.tile(dofs, (1, m)).ravel()
    return sp.csr_matrix((local.ravel(), (rows, cols)), shape=(n, n))
