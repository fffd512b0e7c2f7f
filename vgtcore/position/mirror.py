"""Mirror images of components: which assembly branch a position solution is on.

Rods fix lengths only, so Newton may land on the reflected assembly of a rigid component:
:func:`mirrored_components` detects it, and :class:`Mirror` is the same test against fixed
reference coordinates, set up once for many solutions.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

#: entries up to which the orientation map of Mirror is a dense array (sparse above)
MIRROR_DENSE = 10 ** 6


class Mirror:
    """The orientation test of :func:`mirrored_components` against fixed reference
    coordinates ``X0``, reduced to one product per call.

    With ``p`` the nodes of a component at ``X0`` about their centroid, the cross-covariance
    ``Σ p (q − q̄)ᵀ = Σ p qᵀ`` is linear in the coordinates ``q``: the map ``W`` from the
    coordinates to every component's matrix is set up here, once. Only the components whose
    nodes span the plane (2D) or space (3D) at ``X0`` are kept.
    """

    def __init__(self, model, X0: np.ndarray):
        dim = model.dim
        comps = model.components
        names = list(comps)
        pairs = np.array([(node, k) for k, name in enumerate(names)
                          for node in np.unique(model.rod_nodes[comps[name]])],
                         dtype=np.intp).reshape(-1, 2)
        node, group = pairs.T
        centroid = np.zeros((len(names), dim))
        np.add.at(centroid, group, X0[node])
        counts = np.maximum(np.bincount(group, minlength=len(names)), 1)
        P = X0[node] - (centroid / counts[:, None])[group]
        spread = np.zeros((len(names), dim, dim))
        np.add.at(spread, group, P[:, :, None] * P[:, None, :])
        size = np.einsum("kii->k", spread) ** dim
        keep = np.flatnonzero(np.linalg.det(spread) > 1e-9 * size) if names else []
        self.names = [names[k] for k in keep]
        self.dim = dim
        rows = np.full(len(names), -1, dtype=np.intp)
        rows[keep] = np.arange(len(keep))
        sel = rows[group] >= 0
        d, e = np.meshgrid(np.arange(dim), np.arange(dim), indexing="ij")
        entries = (np.repeat(P[sel], dim, axis=1).ravel(),
                   (((rows[group[sel], None, None] * dim + d) * dim + e).ravel(),
                    (node[sel, None, None] * dim + e).ravel()))
        shape = (len(keep) * dim * dim, model.n_dofs)
        if shape[0] * shape[1] <= MIRROR_DENSE:
            self.W = np.zeros(shape)
            self.W[entries[1]] = entries[0]
        else:
            self.W = sp.csr_matrix(entries, shape=shape)

    def flipped(self, X: np.ndarray) -> list[str]:
        """Components whose nodes at ``X`` mirror those at ``X0`` (see mirrored_components)."""
        if not self.names:
            return []
        M = (self.W @ X.reshape(-1)).reshape(-1, self.dim, self.dim)
        det = (M[:, 0, 0] * M[:, 1, 1] - M[:, 0, 1] * M[:, 1, 0] if self.dim == 2
               else np.linalg.det(M))
        return [self.names[i] for i in np.flatnonzero(det < 0)] if det.min() < 0 else []


def mirrored_components(model, X0: np.ndarray, X: np.ndarray) -> list[str]:
    """Components whose nodes at ``X`` are a mirror image of those at ``X0``.

    Rods fix lengths only, so Newton may land on the reflected assembly of a rigid component:
    the same lengths, the other branch. For a rigid motion the cross-covariance
    ``Σ (p − p̄)(q − q̄)ᵀ`` of a component's nodes has a positive determinant; a reflection
    makes it negative. Components whose nodes span less than the plane (2D) or space (3D)
    cannot be mirrored and are skipped.
    """
    return Mirror(model, np.asarray(X0, dtype=float)).flipped(np.asarray(X, dtype=float))

