"""Components of a VGT isolated in local coordinates, with rigid/deformable separation (eqs 2-17).

A component e is the set of rods whose ``component`` is e, and the nodes they touch. Its
stiffness ``k^e`` (eq 2) is assembled from its own rods only, in a local frame ``Q_e`` attached
to the component (its first rod gives the local x axis; in 3D the first rod not parallel to it
gives the x-y plane), so that ``k^e`` does not depend on the configuration m. ``k^e`` is
positive semidefinite; its numerical null space ``Ψ_r`` holds the rigid-body modes (eqs 6-8,
at most 3 in 2D, 6 in 3D), and the deformable part of a displacement is
``δ_d = (I − Ψ_r Ψ_rᵀ) δ^e`` (eq 17).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as la

from ..geometry import rod_dofs, weighted_gram

#: eigenvalues of k^e below this fraction of the largest are rigid-body modes (eq 6)
RIGID_TOL = 1e-10


@dataclass(frozen=True, eq=False)
class Component:
    """One component at one configuration.

    ``rods``: rod indices; ``nodes``: node indices (ascending); ``dofs``: their global DOFs
    (node-major); ``Q``: (dim, dim) local frame, columns are the local axes in global
    coordinates; ``k``: (n_e, n_e) local stiffness; ``eta``/``Psi``: eigenvalues ascending and
    eigenvectors of ``k`` (eqs 6-9); ``n_rigid``: g_e, the number of zero eigenvalues.
    """

    name: str
    rods: np.ndarray
    nodes: np.ndarray
    dofs: np.ndarray
    Q: np.ndarray
    k: np.ndarray
    eta: np.ndarray
    Psi: np.ndarray
    n_rigid: int

    @property
    def Psi_r(self) -> np.ndarray:
        """Rigid-body modes (n_e, g_e): the null space of k^e (eq 8)."""
        return self.Psi[:, : self.n_rigid]

    @property
    def Psi_d(self) -> np.ndarray:
        """Deformable modes (n_e, n_e − g_e) (eq 8)."""
        return self.Psi[:, self.n_rigid:]

    def to_local(self, delta_global: np.ndarray) -> np.ndarray:
        """``δ^e = R^e Γ^e δ`` (eq 2): the component's DOFs of a global vector, in local axes.

        ``delta_global`` may have trailing columns (N, k).
        """
        x = np.asarray(delta_global, dtype=float)[self.dofs]
        dim = self.Q.shape[0]
        blocks = x.reshape(len(self.nodes), dim, -1)
        return np.einsum("ji,njk->nik", self.Q, blocks).reshape(x.shape)

    def split(self, delta_local: np.ndarray):
        """(δ_r, δ_d) of eq 16-17 for a local displacement vector (or columns of them)."""
        Pr = self.Psi_r
        rigid = Pr @ (Pr.T @ delta_local)
        return rigid, delta_local - rigid

    def pinv_apply(self, v: np.ndarray) -> np.ndarray:
        """``k^e⁺ v``: the solution of eq 20 in the deformable subspace (v self-equilibrated)."""
        Pd = self.Psi_d
        eta_d = self.eta[self.n_rigid:].reshape((-1,) + (1,) * (np.ndim(v) - 1))
        return Pd @ ((Pd.T @ v) / eta_d)

    def energy(self, delta_local: np.ndarray) -> float:
        """``½ δᵀ k^e δ`` (eq 5, eq 22)."""
        return 0.5 * float(delta_local @ (self.k @ delta_local))


def build_components(model) -> dict[str, Component]:
    """Every component of ``model`` at its current configuration, keyed by name."""
    return {name: _component(model, name, rods) for name, rods in model.components.items()}


def local_frame(coords: np.ndarray, rod_nodes: np.ndarray) -> np.ndarray:
    """An orthonormal frame attached to a set of rods (columns: local axes)."""
    r = coords[rod_nodes[:, 1]] - coords[rod_nodes[:, 0]]
    x = r[0] / np.linalg.norm(r[0])
    dim = coords.shape[1]
    if dim == 2:
        return np.array([[x[0], -x[1]], [x[1], x[0]]])
    rest = r - np.outer(r @ x, x)
    norms = np.linalg.norm(rest, axis=1)
    j = int(np.argmax(norms > 1e-9 * np.linalg.norm(r, axis=1).max()))
    if norms[j] <= 1e-9 * np.linalg.norm(r, axis=1).max():
        y = np.cross(x, np.eye(3)[np.argmin(np.abs(x))])  # collinear rods: any normal
    else:
        y = rest[j]
    y = y / np.linalg.norm(y)
    return np.column_stack([x, y, np.cross(x, y)])


def _component(model, name: str, rods: np.ndarray) -> Component:
    dim = model.dim
    ends = model.rod_nodes[rods]
    nodes = np.unique(ends)
    dofs = (nodes[:, None] * dim + np.arange(dim)).ravel()
    Q = local_frame(model.coords, ends)
    local_nodes = np.searchsorted(nodes, ends)
    local_coords = (model.coords[nodes] - model.coords[nodes[0]]) @ Q
    k = weighted_gram(local_coords, local_nodes, model.axial_stiffness[rods]).toarray()
    eta, Psi = la.eigh(k)
    n_rigid = int(np.sum(eta < RIGID_TOL * max(float(eta[-1]), 1e-300)))
    eta = eta.copy()
    eta[:n_rigid] = 0.0
    return Component(name=name, rods=rods, nodes=nodes, dofs=dofs, Q=Q, k=k, eta=eta,
                     Psi=Psi, n_rigid=n_rigid)


def local_rod_vectors(component: Component, model, rods: np.ndarray) -> np.ndarray:
    """(n_e, len(rods)) the unit pairs ``v^e_j`` of rods j of the component, in local axes.

    A rod's pair of forces is self-equilibrated, so ``Ψ_rᵀ v^e_j = 0`` (eq 20 is consistent).
    """
    dim = model.dim
    r = model.coords[model.rod_nodes[rods, 1]] - model.coords[model.rod_nodes[rods, 0]]
    c = (r / np.linalg.norm(r, axis=1)[:, None]) @ component.Q
    out = np.zeros((len(component.dofs), len(rods)))
    local_nodes = np.searchsorted(component.nodes, model.rod_nodes[rods])
    rows = rod_dofs(local_nodes, dim)
    cols = np.repeat(np.arange(len(rods)), 2 * dim).reshape(len(rods), 2 * dim)
    out[rows, cols] = np.hstack([-c, c])
    return out
