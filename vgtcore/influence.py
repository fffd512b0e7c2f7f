"""The fast influence form of the correction (DESIGN.md): one factorization, then u×u solves.

With ``U_S = K⁻¹ H_S`` the energy objective of eqs 22-27 becomes

    A = U_Sᵀ K U_S = Φ_SS,   b = −U_Sᵀ K δ = −g_S,   f = −Φ_SS⁺ g_S,
    v = V − ½ g_Sᵀ Φ_SS⁺ g_S,   β = v / V = 1 − g_Sᵀ Φ_SS⁺ g_S / (2V),

where ``Φ = Hᵀ K⁻¹ H`` is the member flexibility over the candidate rods (Φ_ij: elongation of
rod i under the unit pair of rod j) and ``g = Hᵀ δ`` the rod elongations under the load.
The precision-point objective (eqs 28-30) has the same form with ``W = R K⁻¹ H`` (n_c adjoint
solves ``K Z = Rᵀ``, ``W = Zᵀ H``): ``Φ^c = Wᵀ ξ W``, ``g^c = Wᵀ ξ δ_c``, ``2V_m = δ_cᵀ ξ δ_c``.
The component-wise objective (eqs 2-27) too, with the block-diagonal
``Φ^e_ij = v_iᵀ k^e⁺ v_j`` for rods i, j of the same component e (zero across components and
for rods in none), ``g`` the same elongations and ``2V = Σ_e δ_dᵀ k^e δ_d``.

So every objective is a :class:`QuadraticForm` ``(Φ, g, 2V)``, and the placement search
works on that alone.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
import scipy.linalg as la

from .components import build_components, local_rod_vectors
from .correction import OBJECTIVES, silence_columns
from .errors import ModelError

#: relative eigenvalue cut-off of the rank-revealing solves with Φ_SS
RANK_TOL = 1e-12


@dataclass(frozen=True, eq=False)
class QuadraticForm:
    """``β_l(S) = 1 − g_{l,S}ᵀ Φ_SS⁺ g_{l,S} / twoV_l`` for load sets l (one configuration).

    ``Phi`` (c, c) symmetric PSD over the candidates, ``g`` (L, c), ``twoV`` (L,) = 2V_l.
    """

    Phi: np.ndarray
    g: np.ndarray
    twoV: np.ndarray

    def reduction(self, S) -> np.ndarray:
        """``q_l = g_Sᵀ Φ_SS⁺ g_S`` (L,) for a set S of candidate positions (0-based)."""
        S = np.asarray(S, dtype=np.intp)
        gS = self.g[:, S]
        return np.einsum("lj,lj->l", gS, self.forces(S)) * -1.0

    def forces(self, S) -> np.ndarray:
        """``f = −Φ_SS⁺ g_S`` (L, u): the link forces of eq 25, minimum-norm when singular."""
        S = np.asarray(S, dtype=np.intp)
        w, V = la.eigh(self.Phi[np.ix_(S, S)])
        keep = w > RANK_TOL * max(float(w.max(initial=0.0)), 1e-300)
        inv = np.where(keep, 1.0 / np.where(keep, w, 1.0), 0.0)
        return -((self.g[:, S] @ V) * inv) @ V.T

    def beta(self, S) -> np.ndarray:
        """β_l(S) (L,), with β = 0 where a load leaves nothing to correct (2V = 0)."""
        q = self.reduction(S)
        safe = np.where(self.twoV > 0, self.twoV, 1.0)
        return np.where(self.twoV > 0, 1.0 - q / safe, 0.0)


class Influence:
    """Influence data of one configuration for candidate rods and load vectors.

    ``statics``: a :class:`~vgtcore.statics.Statics` (K factorized once); ``candidates``: rod
    indices (default: every rod); ``loads``: ``{name: F}`` full-length force vectors (default:
    the model's load cases). The three objective forms are computed on first use.
    """

    def __init__(self, statics, candidates=None, loads=None):
        model = statics.model
        self.statics = statics
        self.model = model
        self.candidates = (np.arange(model.n_rods, dtype=np.intp) if candidates is None
                           else np.asarray(candidates, dtype=np.intp))
        if self.candidates.size == 0:
            raise ModelError(f"{model.source}: no candidate rods")
        if loads is None:
            loads = {name: model.load_vector(name) for name in model.load_names}
        if not loads:
            raise ModelError(f"{model.source}: no load sets to correct")
        self.load_names = tuple(loads)
        self.F = np.column_stack([np.asarray(F, dtype=float) for F in loads.values()])
        self.delta = statics.solve(self.F)                                 # (N, L)
        self.H_c = statics.H[:, self.candidates].tocsc()
        self.elongations = (self.H_c.T @ self.delta).T                     # g (L, c)

    def form(self, objective: str) -> QuadraticForm:
        if objective == "energy":
            return self.energy_form
        if objective == "points":
            return self.points_form
        if objective == "component":
            return self.component_form
        raise ModelError(f"unknown objective {objective!r} (use {', '.join(OBJECTIVES)})")

    @cached_property
    def energy_form(self) -> QuadraticForm:
        """(Φ, g, 2V) of the whole-structure energy objective (eqs 22-27)."""
        free = self.statics.free
        Hf = self.H_c[free].toarray()
        Phi = Hf.T @ self.statics.solve_free(Hf)
        twoV = np.einsum("nl,nl->l", self.F, self.delta)
        return QuadraticForm(_symmetric(Phi), self.elongations, twoV)

    @cached_property
    def points_form(self) -> QuadraticForm:
        """(Wᵀ ξ W, Wᵀ ξ δ_c, δ_cᵀ ξ δ_c) of the precision-point objective (eqs 28-30)."""
        W, d, xi = self.points_data
        Phi = W.T @ (xi[:, None] * W)
        g = (d * xi) @ W
        twoV = np.einsum("lc,lc->l", d * xi, d)
        return QuadraticForm(_symmetric(Phi), g, twoV)

    @cached_property
    def points_data(self):
        """``W`` (n_c, c) by n_c adjoint solves, ``δ_c`` (L, n_c), weights ξ (n_c,)."""
        dofs, xi = self.model.precision_dofs()
        if dofs.size == 0:
            raise ModelError(f"{self.model.source}: the points objective needs precision points")
        R = np.zeros((self.model.n_dofs, dofs.size))
        R[dofs, np.arange(dofs.size)] = 1.0
        Z = self.statics.solve(R)                                          # K Z = Rᵀ
        W = silence_columns(np.asarray((self.H_c.T @ Z).T), self.statics.k[self.candidates])
        return W, self.delta[dofs].T, xi

    @cached_property
    def component_form(self) -> QuadraticForm:
        """Block-diagonal (Φ^e, g, Σ 2V^e) of the component-wise objective (eqs 2-27)."""
        model = self.model
        c = self.candidates.size
        Phi = np.zeros((c, c))
        twoV = np.zeros(len(self.load_names))
        components = build_components(model)
        if not components:
            raise ModelError(f"{model.source}: the component objective needs rods with a component")
        for comp in components.values():
            _, d_def = comp.split(comp.to_local(self.delta))               # (n_e, L)
            twoV += np.einsum("nl,nl->l", d_def, comp.k @ d_def)
            pos = np.flatnonzero(np.isin(self.candidates, comp.rods))
            if pos.size:
                v = local_rod_vectors(comp, model, self.candidates[pos])
                Phi[np.ix_(pos, pos)] = v.T @ comp.pinv_apply(v)
        g = self.elongations * (Phi.diagonal() > 0)   # rods in no component correct nothing
        return QuadraticForm(_symmetric(Phi), g, twoV)


def _symmetric(M: np.ndarray) -> np.ndarray:
    return 0.5 * (M + M.T)
