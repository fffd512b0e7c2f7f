"""The fast influence form of the correction: one factorization, then u×u solves
(docs/fast-form.md derives it).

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

So every objective kind is a :class:`QuadraticForm` ``(Φ, g, 2V)``, and the placement search
works on that alone. How each kind builds its Φ, g and 2V from the statics is the kind's own
(:mod:`vgtcore.correction.kinds`); this module holds what they share.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as la

from ..errors import ModelError
from .initial_residual import check_initial_residual, check_reaches_free_dofs
from .kinds import COMPONENT, ENERGY, POINTS, ObjectiveKind, objective_kind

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
        """β_l(S) (L,); 0 where 2V = 0 (a form built by :class:`Influence` has 2V > 0 for
        every load: it refuses a load that leaves nothing to correct)."""
        q = self.reduction(S)
        safe = np.where(self.twoV > 0, self.twoV, 1.0)
        return np.where(self.twoV > 0, 1.0 - q / safe, 0.0)


class CandidateColumns:
    """Columns ``Φ[:, J]`` of one configuration's candidate matrix, on demand.

    ``statics``: a :class:`~vgtcore.statics.Statics` (K factorized once); ``candidates``: rod
    indices; ``objective``: the objective kind (or its name) whose Φ it is, ``kind`` here
    (:mod:`vgtcore.correction.kinds`):

    * energy (eqs 22-27): ``Φ[:, J] = H_fᵀ K_ff⁻¹ H_{f,J}``, ``|J|`` solves with the factor;
    * points (eqs 28-30): ``Φ[:, J] = Wᵀ ξ W_J``, W (n_c, c) from n_c adjoint solves
      ``K Z = Rᵀ`` made once;
    * component (eqs 2-17): ``Φ^e[:, J] = v^eᵀ k^e⁺ v^e_J`` within each component e,
      zero elsewhere; ``v^e`` and ``k^e⁺ v^e`` are made once per component.

    What a kind makes once (``H_free``; ``dofs``, ``xi``, ``W``; ``components``, ``blocks``)
    it keeps here (:meth:`ObjectiveKind.prepare_columns
    <vgtcore.correction.kinds.ObjectiveKind.prepare_columns>`).

    :class:`Influence` takes its dense Φ from here (all columns at once); a lazy scenario set
    (:mod:`placement.search.lazy`) takes fixed blocks of columns.
    """

    def __init__(self, statics, candidates, objective: str | ObjectiveKind):
        self.kind = objective_kind(objective)
        self.statics = statics
        self.model = statics.model
        self.kind.check_model(self.model)
        self.candidates = np.asarray(candidates, dtype=np.intp)
        self.H_c = statics.H[:, self.candidates].tocsc()
        self.kind.prepare_columns(self)

    @property
    def n_candidates(self) -> int:
        return self.candidates.size

    def __call__(self, J) -> np.ndarray:
        """``Φ[:, J]`` (c, ``|J|``) for candidate positions J (0-based)."""
        return self.kind.columns(self, np.asarray(J, dtype=np.intp))


class Influence:
    """Influence data of one configuration for candidate rods and load vectors.

    ``statics``: a :class:`~vgtcore.statics.Statics` (K factorized once); ``candidates``: rod
    indices (default: every rod); ``loads``: ``{name: F}`` full-length force vectors (default:
    the model's load cases). The form of each objective kind is computed on first use.
    """

    def __init__(self, statics, candidates=None, loads=None, check=True):
        model = statics.model
        self.check = check     # False: the caller checks (columns pooled into load sets)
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
        for name, F in zip(self.load_names, self.F.T if check else ()):
            check_reaches_free_dofs(model, name, F)
        self.delta = statics.solve(self.F)                                 # (N, L)
        self.H_c = statics.H[:, self.candidates].tocsc()
        self.elongations = (self.H_c.T @ self.delta).T                     # g (L, c)
        self._columns = {}
        self._forms = {}

    def form(self, objective: str | ObjectiveKind) -> QuadraticForm:
        """The :class:`QuadraticForm` ``(Φ, g, 2V)`` of an objective kind (or its name), made
        once."""
        kind = objective_kind(objective)
        if kind not in self._forms:
            Phi = _symmetric(self.columns(kind)(np.arange(self.candidates.size)))
            self._forms[kind] = QuadraticForm(Phi, *self.load_terms(kind, Phi.diagonal()))
        return self._forms[kind]

    def columns(self, objective: str | ObjectiveKind) -> CandidateColumns:
        """The :class:`CandidateColumns` of an objective kind (or its name), made once."""
        kind = objective_kind(objective)
        if kind not in self._columns:
            self._columns[kind] = CandidateColumns(self.statics, self.candidates, kind)
        return self._columns[kind]

    def load_terms(self, objective: str | ObjectiveKind, diagonal: np.ndarray):
        """``(g (L, c), 2V (L,))`` of an objective kind (or its name); ``diagonal``: Φ_jj (c,).

        Energy (eqs 22-27): the elongations ``Hᵀδ`` and ``Fᵀδ``. Points (eqs 28-30):
        ``Wᵀ ξ δ_c`` and ``δ_cᵀ ξ δ_c``. Component (eqs 2-27): the elongations of rods in a
        component (Φ_jj > 0; the others correct nothing) and ``Σ_e δ_dᵀ k^e δ_d`` (eq 17).
        A load that leaves nothing to correct (2V zero or round-off) is refused
        (:mod:`vgtcore.correction.initial_residual`).
        """
        kind = objective_kind(objective)
        g, twoV = kind.load_terms(self, self.columns(kind), diagonal)
        if self.check:
            check_initial_residual(self.model, kind, self.load_names, self.F, self.delta, twoV)
        return g, twoV

    def load_gram(self, objective: str | ObjectiveKind, J) -> np.ndarray:
        """The measure's Gram matrix (``|J|``, ``|J|``) of the load columns J: ``2V_ij`` with the
        2V of :meth:`load_terms` on its diagonal — ``F_iᵀ δ_j`` (energy, eqs 22-27),
        ``δ_c,iᵀ ξ δ_c,j`` (points, eqs 28-30), ``Σ_e δ_d,iᵀ k^e δ_d,j`` (component, eq 17).
        Random errors need it whole (:func:`vgtcore.correction.random_errors.principal_columns`)."""
        kind = objective_kind(objective)
        return kind.load_gram(self, self.columns(kind), np.asarray(J, dtype=np.intp))

    @property
    def energy_form(self) -> QuadraticForm:
        """(Φ, g, 2V) of the whole-structure energy objective (eqs 22-27)."""
        return self.form(ENERGY)

    @property
    def points_form(self) -> QuadraticForm:
        """(Wᵀ ξ W, Wᵀ ξ δ_c, δ_cᵀ ξ δ_c) of the precision-point objective (eqs 28-30)."""
        return self.form(POINTS)

    @property
    def component_form(self) -> QuadraticForm:
        """Block-diagonal (Φ^e, g, Σ 2V^e) of the component-wise objective (eqs 2-27)."""
        return self.form(COMPONENT)


def _symmetric(M: np.ndarray) -> np.ndarray:
    return 0.5 * (M + M.T)
