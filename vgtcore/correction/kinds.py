"""The objective kinds: what differs between the energy, points and component objectives.

The correction minimizes a residual of the corrected shape: the energy of the whole structure
``½ δᵀ K δ`` (eqs 22-27), the weighted squares of the precision points' displacements
``½ δ_cᵀ ξ δ_c`` (eqs 28-30), or the energies of the components' deformable parts
``Σ_e V^e``, each component corrected by the links that lie in it (eqs 2-17, 27). Each is an
:class:`ObjectiveKind` — :data:`ENERGY`, :data:`POINTS`, :data:`COMPONENT` — that carries all
that differs between them:

* ``name``, the key of study files, of ``--objective`` and of the JSON outputs, and ``ratio``,
  what its β measures;
* ``needs``, what a model must hold for it, refused in one message when it does not
  (:meth:`~ObjectiveKind.check_model`);
* the direct formulas of eqs 19-30 (the reference of the fast form): the residual V of a
  shape, the forces of eq 25 and the residuals before and after
  (:func:`vgtcore.correction.direct.correct`), and the same for many fields at once
  (:func:`vgtcore.correction.random_errors.correct_fields`);
* the fast form ``(Φ, g, 2V)``: the candidate columns of Φ, the load terms and the Gram
  matrix of load columns (:class:`~vgtcore.correction.influence.CandidateColumns`,
  :class:`~vgtcore.correction.influence.Influence`);
* when its initial residual is round-off
  (:func:`vgtcore.correction.initial_residual.check_initial_residual`);
* the rank of its measure, the absolute residual and the units (the ``residual`` measure of
  the placement search, :mod:`placement.search.objective.measures`).

:func:`objective_kind` gives the kind of a name, and is the one place an unknown name is
refused; every function that takes an ``objective`` takes the name or the kind.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np
import scipy.linalg as la

from ..errors import ModelError, NothingToCorrect
from .bounded import box_qp
from .components import build_components, local_rod_vectors
from .initial_residual import ROUNDOFF

#: a link whose unit stroke moves the precision points by less than this (m per m) does not
#: move them at all: its column of R U is round-off and is set to zero (else the least-squares
#: forces of eqs 28-30 would blow that noise up into huge forces)
SILENT_LINK = 1e-10


@dataclass(frozen=True)
class ComponentCorrection:
    """The correction of one component by the links that lie in it (eqs 21-27)."""

    links: tuple[str, ...]
    forces: np.ndarray
    energy_before: float
    energy_after: float
    beta: float | None          # None: the component does not deform (nothing to correct)


class ObjectiveKind(ABC):
    """One kind of objective (module docstring). ``statics`` below is a
    :class:`~vgtcore.statics.Statics` at one configuration, ``S`` the model rod indices of the
    links (or candidates), ``U`` (N, u) the influence matrix ``K⁻¹ H_S`` of eq 20."""

    #: the kind's key in files, on the command line and in JSON
    name: str
    #: what its β measures (eq 27), for axis labels
    ratio: str
    #: what a model must hold for it (None: nothing more than a model)
    needs: str | None = None

    def __repr__(self) -> str:
        return f"<objective kind {self.name!r}>"

    def __reduce__(self):
        return objective_kind, (self.name,)          # unpickled: the same object

    def lacks(self, model) -> bool:
        """Whether ``model`` lacks what the kind :attr:`needs`."""
        return False

    def check_model(self, model) -> None:
        """A :class:`ModelError` naming ``model`` when it lacks what the kind needs."""
        if self.lacks(model):
            raise ModelError(f"{model.source}: the {self.name} objective needs {self.needs}")

    # -- the direct formulas (eqs 19-30) ---------------------------------------------------

    @abstractmethod
    def residual(self, statics, delta: np.ndarray) -> float:
        """The residual V of a shape ``delta`` (N,)."""

    @abstractmethod
    def forces(self, statics, delta: np.ndarray, S: np.ndarray, U: np.ndarray, bound):
        """(f (u,), active, parts) of the correction of ``delta`` by the links S: the forces
        of eq 25 (minimum-norm; within ``|f| ≤ bound`` when ``bound`` (u,) is given, with
        ``active`` (u,) int8, ±1 at a bound, else None) and the per-component corrections
        ``{name: ComponentCorrection}`` (empty but for the component kind)."""

    def residuals(self, statics, delta: np.ndarray, corrected: np.ndarray, parts) -> tuple:
        """(V, v): the residuals of ``delta`` and of the ``corrected`` shape δ* (eq 21)."""
        return self.residual(statics, delta), self.residual(statics, corrected)

    def applied_parts(self, statics, delta: np.ndarray, S: np.ndarray, f: np.ndarray) -> dict:
        """The per-component corrections ``{name: ComponentCorrection}`` of given forces f (u,)
        of the links S, which :meth:`residuals` sums (empty but for the component kind: the
        other kinds' residual is that of the assembled δ* = δ + U f;
        :func:`vgtcore.correction.applied.apply_strokes`)."""
        return {}

    @abstractmethod
    def correct_fields(self, statics, D: np.ndarray, S: np.ndarray, U: np.ndarray,
                       bound=None):
        """(V (n,), v (n,), f (u, n)): n displacement fields D (N, n) corrected by the links
        S, every field at once (minimum-norm least squares; with a ``bound`` (u,) on the
        link forces, the minimum-norm optimum within it of each field, a batch of box QPs
        on the same A as :meth:`forces`)."""

    # -- the fast form (Φ, g, 2V) ----------------------------------------------------------

    @abstractmethod
    def prepare_columns(self, columns) -> None:
        """Make, once, what the columns of Φ of a
        :class:`~vgtcore.correction.influence.CandidateColumns` are computed from."""

    @abstractmethod
    def columns(self, columns, J: np.ndarray) -> np.ndarray:
        """``Φ[:, J]`` (c, ``|J|``) for candidate positions J (0-based)."""

    @abstractmethod
    def load_terms(self, influence, columns, diagonal: np.ndarray):
        """``(g (L, c), 2V (L,))`` of the loads of an
        :class:`~vgtcore.correction.influence.Influence`; ``diagonal``: Φ_jj (c,)."""

    @abstractmethod
    def load_gram(self, influence, columns, J: np.ndarray) -> np.ndarray:
        """The Gram matrix ``2V_ij`` (``|J|``, ``|J|``) of the load columns J of an ``influence``,
        the 2V of :meth:`load_terms` on its diagonal."""

    # -- is there something to correct? ---------------------------------------------------

    @abstractmethod
    def check_residual(self, model, where: str, F: np.ndarray, delta: np.ndarray,
                       twoV: float, energy: float) -> None:
        """A :class:`NothingToCorrect` starting with ``where`` when the initial residual
        ``twoV`` (finite) of the load ``F`` (N,) with displacements ``delta`` (N,) and
        energy ``energy`` = Fᵀδ is round-off (:data:`ROUNDOFF`)."""

    # -- what the placement search measures ------------------------------------------------

    def measure_rank(self, model) -> int:
        """The rank of the kind's measure: at most this many independent load columns are
        told apart (V is a function of δ on the free DOFs)."""
        return model.free_dofs.size

    def residual_measure(self, two_v: np.ndarray) -> np.ndarray:
        """The absolute residual of the ``residual`` measure from ``2v``: v (energy units)."""
        return 0.5 * two_v

    def residual_unit(self, units) -> str:
        """The unit of :meth:`residual_measure` in a model's ``units``."""
        return units.energy

    def form_unit(self, units) -> str:
        """The unit of V and v in a model's ``units``."""
        return units.energy


class EnergyKind(ObjectiveKind):
    """The whole-structure energy, K as the weighting matrix (eqs 22-27):
    ``Φ = Hᵀ K⁻¹ H``, ``g = Hᵀ δ``, ``2V = Fᵀ δ``."""

    name = "energy"
    ratio = "energy ratio"

    def residual(self, statics, delta):
        """``½ δᵀ K δ`` (eq 22)."""
        return statics.energy(delta)

    def forces(self, statics, delta, S, U, bound):
        """``A = Uᵀ K U``, ``b = −Uᵀ K δ`` (eq 26), f of eq 25."""
        K = statics.K
        A = U.T @ (K @ U)
        b = -U.T @ (K @ delta)
        f, active = _solve(A, b, bound)
        return f, active, {}

    def correct_fields(self, statics, D, S, U, bound=None):
        K = statics.K
        f = _field_forces(U.T @ (K @ U), -U.T @ (K @ D), bound)          # eqs 25-26
        Dc = D + U @ f                                                    # eq 21
        return _half_norms(K, D), _half_norms(K, Dc), f

    def prepare_columns(self, columns):
        """``H_f``: the candidates' unit pairs on the free DOFs."""
        columns.H_free = columns.H_c[columns.statics.free].tocsc()

    def columns(self, columns, J):
        """``Φ[:, J] = H_fᵀ K_ff⁻¹ H_{f,J}``: ``|J|`` solves with the factor."""
        Z = columns.statics.solve_free(columns.H_free[:, J].toarray())
        return np.asarray(columns.H_free.T @ Z)

    def load_terms(self, influence, columns, diagonal):
        """The elongations ``Hᵀ δ`` and ``Fᵀ δ``."""
        return influence.elongations, np.einsum("nl,nl->l", influence.F, influence.delta)

    def load_gram(self, influence, columns, J):
        """``F_iᵀ δ_j``."""
        return influence.F[:, J].T @ influence.delta[:, J]

    def check_residual(self, model, where, F, delta, twoV, energy):
        """``2V = Fᵀδ`` against ``|F| |δ|``: for an SPD K their ratio is at least
        ``2/√κ(K)``, far above :data:`ROUNDOFF`."""
        if not twoV / la.norm(F) > ROUNDOFF * la.norm(delta):            # no overflow
            raise NothingToCorrect(f"{where}: its energy 2V = {twoV:.3g} J is round-off: "
                                   f"nothing to correct")


class PointsKind(ObjectiveKind):
    """The precision points (eqs 28-30): ``v_m = ½ δ*_cᵀ ξ δ*_c``. With ``W = R K⁻¹ H`` (n_c
    adjoint solves ``K Z = Rᵀ``, ``W = Zᵀ H``): ``Φ^c = Wᵀ ξ W``, ``g^c = Wᵀ ξ δ_c``,
    ``2V_m = δ_cᵀ ξ δ_c``. Eq 30 drops the ½; it cancels in β_m = v_m / V_m. With fewer DOFs
    than links the forces are the minimum-norm ones."""

    name = "points"
    ratio = "ratio of squared displacements"
    needs = "precision points"

    def lacks(self, model):
        return not model.precision_points

    def residual(self, statics, delta):
        """``½ δ_cᵀ ξ δ_c`` (eqs 28-30)."""
        dofs, weights = statics.model.precision_dofs()
        return 0.5 * float(np.sum(weights * delta[dofs] ** 2))

    def forces(self, statics, delta, S, U, bound):
        """Least squares on ``ξ^½ (δ_c + W f)``; with a ``bound`` the normal equations
        ``Wᵀ ξ W f = −Wᵀ ξ δ_c`` give the box QP."""
        dofs, weights = statics.model.precision_dofs()
        root = np.sqrt(weights)
        W = silence_columns(U[dofs], statics.k[S])
        if bound is None:
            f, *_ = la.lstsq(root[:, None] * W, -root * delta[dofs], cond=1e-12,
                             lapack_driver="gelsd")
            return f, None, {}
        f, active = bounded_forces(W.T @ (weights[:, None] * W),
                                   -W.T @ (weights * delta[dofs]), bound)
        return f, active, {}

    def correct_fields(self, statics, D, S, U, bound=None):
        dofs, xi = statics.model.precision_dofs()
        root = np.sqrt(xi)[:, None]
        W = silence_columns(U[dofs], statics.k[S])
        if bound is None:
            f = least_squares_forces(root * W, -root * D[dofs])          # eqs 28-30
        else:                                                             # the normal equations
            f = _field_forces(W.T @ (xi[:, None] * W), -W.T @ (xi[:, None] * D[dofs]), bound)
        Dc = D + U @ f
        return (0.5 * np.sum(xi[:, None] * D[dofs] ** 2, axis=0),
                0.5 * np.sum(xi[:, None] * Dc[dofs] ** 2, axis=0), f)

    def prepare_columns(self, columns):
        """The precision DOFs ``dofs``, their weights ``xi`` and ``W`` (n_c, c) from n_c
        adjoint solves ``K Z = Rᵀ``."""
        statics, model = columns.statics, columns.model
        columns.dofs, columns.xi = model.precision_dofs()
        R = np.zeros((model.n_dofs, columns.dofs.size))
        R[columns.dofs, np.arange(columns.dofs.size)] = 1.0
        Z = statics.solve(R)                                              # K Z = Rᵀ
        columns.W = silence_columns(np.asarray((columns.H_c.T @ Z).T),
                                    statics.k[columns.candidates])

    def columns(self, columns, J):
        """``Φ[:, J] = Wᵀ ξ W_J``."""
        return columns.W.T @ (columns.xi[:, None] * columns.W[:, J])

    def load_terms(self, influence, columns, diagonal):
        """``Wᵀ ξ δ_c`` and ``δ_cᵀ ξ δ_c``."""
        d = influence.delta[columns.dofs].T                               # δ_c (L, n_c)
        return (d * columns.xi) @ columns.W, np.einsum("lc,lc->l", d * columns.xi, d)

    def load_gram(self, influence, columns, J):
        """``δ_c,iᵀ ξ δ_c,j``."""
        d = influence.delta[:, J][columns.dofs]                           # (n_c, |J|)
        return d.T @ (columns.xi[:, None] * d)

    def check_residual(self, model, where, F, delta, twoV, energy):
        """The precision points' displacements against the largest displacement of the
        structure, and a 2V that underflows although they move (stiffnesses so large that
        δ_c² is below the smallest double)."""
        moved = np.abs(delta[model.precision_dofs()[0]]).max(initial=0.0)
        largest = np.abs(delta).max(initial=0.0)
        if not moved > ROUNDOFF * largest:
            raise NothingToCorrect(f"{where}: the precision points do not move (largest "
                                   f"displacement {moved:.3g} m, {largest:.3g} m elsewhere): "
                                   f"nothing to correct")
        if not twoV > 0:
            raise NothingToCorrect(f"{where}: the precision points' displacements (up to "
                                   f"{moved:.3g} m) are too small to square in double "
                                   f"precision: rescale the model (E, A or the forces)")

    def measure_rank(self, model):
        """The corrected DOFs."""
        return model.precision_dofs()[0].size

    def residual_measure(self, two_v):
        """``√(Σ_i ξ_i d_i²) = √(2v)`` over the precision-point DOFs (length units)."""
        return np.sqrt(two_v)

    def residual_unit(self, units):
        return units.length

    def form_unit(self, units):
        """A squared length."""
        return units.length + "²"


class ComponentKind(ObjectiveKind):
    """Component-wise (eqs 2-17, 27): each component e by the links that lie in it. ``δ^e``
    in local axes is split into rigid and deformable parts (eq 17), ``U^e = k^e⁺ v^e``
    (eq 20) solved in the deformable subspace; Φ is block diagonal, ``Φ^e_ij = v_iᵀ k^e⁺ v_j``
    for rods i, j of the same component (zero across components and for rods in none), ``g``
    the elongations and ``2V = Σ_e δ_dᵀ k^e δ_d``; β = Σ v^e / Σ V^e. Links in no component
    (actuators used as links) correct nothing and get zero force."""

    name = "component"
    ratio = "energy ratio, components corrected apart"
    needs = "rods with a component"

    def lacks(self, model):
        return not model.components

    def residual(self, statics, delta):
        """``Σ_e V^e`` of the deformable parts (eq 17)."""
        components = build_components(statics.model).values()
        return float(sum(c.energy(c.split(c.to_local(delta))[1]) for c in components))

    def forces(self, statics, delta, S, U, bound):
        """Per component ``A^e``, ``b^e`` (eq 26), ``f^e`` (eq 25, or bounded by
        ``bound``) and ``v^e`` (eq 22), in local axes; U is not needed."""
        model = statics.model
        f = np.zeros(len(S))
        active = np.zeros(len(S), dtype=np.int8)
        ids = model.rod_ids
        parts = {}
        for name, comp in build_components(model).items():
            d_local = comp.to_local(delta)
            _, d_def = comp.split(d_local)
            V_e = comp.energy(d_def)
            mine = np.flatnonzero(np.isin(S, comp.rods))
            if mine.size:
                v_e = local_rod_vectors(comp, model, S[mine])
                U_e = comp.pinv_apply(v_e)
                A_e = U_e.T @ comp.k @ U_e
                b_e = -U_e.T @ (comp.k @ d_def)
                f_e, a_e = _solve(A_e, b_e, None if bound is None else bound[mine])
                v_after = comp.energy(d_def + U_e @ f_e)
                f[mine] = f_e
                if a_e is not None:
                    active[mine] = a_e
            else:
                f_e, v_after = np.zeros(0), V_e
            parts[name] = ComponentCorrection(tuple(ids[S[j]] for j in mine), f_e, V_e,
                                              v_after, v_after / V_e if V_e > 0 else None)
        return f, None if bound is None else active, parts

    def applied_parts(self, statics, delta, S, f):
        """Per component, the links that lie in it with their given forces ``f[mine]`` in
        local axes (eqs 17, 20-22): ``v^e = ½ (δ_d + U^e f^e)ᵀ k^e (δ_d + U^e f^e)``, as
        :meth:`forces` computes it for the optimal ones; a component without links keeps
        v^e = V^e."""
        model = statics.model
        ids = model.rod_ids
        parts = {}
        for name, comp in build_components(model).items():
            _, d_def = comp.split(comp.to_local(delta))
            V_e = comp.energy(d_def)
            mine = np.flatnonzero(np.isin(S, comp.rods))
            f_e, v_after = np.asarray(f, dtype=float)[mine], V_e
            if mine.size:
                U_e = comp.pinv_apply(local_rod_vectors(comp, model, S[mine]))
                v_after = comp.energy(d_def + U_e @ f_e)
            parts[name] = ComponentCorrection(tuple(ids[S[j]] for j in mine), f_e, V_e,
                                              v_after, v_after / V_e if V_e > 0 else None)
        return parts

    def residuals(self, statics, delta, corrected, parts):
        """The sums of the components' V^e and v^e (the components corrected apart, not the
        assembled structure's δ*)."""
        before = after = 0.0
        for part in parts.values():
            before += part.energy_before
            after += part.energy_after
        return before, after

    def correct_fields(self, statics, D, S, U, bound=None):
        """Component by component; U is not needed."""
        model = statics.model
        n = D.shape[1]
        before, after, f = np.zeros(n), np.zeros(n), np.zeros((S.size, n))
        for comp in build_components(model).values():
            _, d = comp.split(comp.to_local(D))                           # eq 17
            V_e = 0.5 * np.einsum("in,in->n", d, comp.k @ d)
            mine = np.flatnonzero(np.isin(S, comp.rods))
            v_e = V_e
            if mine.size:
                U_e = comp.pinv_apply(local_rod_vectors(comp, model, S[mine]))   # eq 20
                f_e = _field_forces(U_e.T @ comp.k @ U_e, -U_e.T @ (comp.k @ d),
                                    None if bound is None else bound[mine])      # 25-26
                dc = d + U_e @ f_e
                v_e = 0.5 * np.einsum("in,in->n", dc, comp.k @ dc)
                f[mine] = f_e
            before += V_e
            after += v_e
        return before, after, f

    def prepare_columns(self, columns):
        """The components and, per component with candidates, (positions, ``v^e``,
        ``k^e⁺ v^e``)."""
        model = columns.model
        columns.components = build_components(model)
        columns.blocks = []
        for comp in columns.components.values():
            pos = np.flatnonzero(np.isin(columns.candidates, comp.rods))
            if pos.size:
                v = local_rod_vectors(comp, model, columns.candidates[pos])
                columns.blocks.append((pos, v, comp.pinv_apply(v)))

    def columns(self, columns, J):
        """``Φ^e[:, J] = v^eᵀ k^e⁺ v^e_J`` within each component, zero elsewhere."""
        out = np.zeros((columns.n_candidates, J.size))
        for pos, v, kv in columns.blocks:
            inside = np.isin(J, pos)
            if inside.any():
                out[np.ix_(pos, np.flatnonzero(inside))] = v.T @ kv[:, np.searchsorted(pos, J[inside])]
        return out

    def load_terms(self, influence, columns, diagonal):
        """The elongations of rods in a component (Φ_jj > 0; the others correct nothing)
        and ``Σ_e δ_dᵀ k^e δ_d`` (eq 17)."""
        twoV = np.zeros(len(influence.load_names))
        for comp in columns.components.values():
            _, d_def = comp.split(comp.to_local(influence.delta))        # (n_e, L)
            twoV += np.einsum("nl,nl->l", d_def, comp.k @ d_def)
        return influence.elongations * (diagonal > 0), twoV

    def load_gram(self, influence, columns, J):
        """``Σ_e δ_d,iᵀ k^e δ_d,j``."""
        delta = influence.delta[:, J]
        gram = np.zeros((J.size, J.size))
        for comp in columns.components.values():
            _, d_def = comp.split(comp.to_local(delta))
            gram += d_def.T @ (comp.k @ d_def)
        return gram

    def check_residual(self, model, where, F, delta, twoV, energy):
        """The components' energy against the structure's."""
        if not twoV > ROUNDOFF * energy:
            raise NothingToCorrect(f"{where}: the components do not deform (their energy is "
                                   f"{twoV:.3g} J of the structure's {energy:.3g} J): "
                                   f"nothing to correct")


#: the energy objective kind (eqs 22-27)
ENERGY = EnergyKind()
#: the precision-point objective kind (eqs 28-30)
POINTS = PointsKind()
#: the component-wise objective kind (eqs 2-17, 27)
COMPONENT = ComponentKind()
#: the objective kinds by name, in the order files and help texts list them
OBJECTIVE_KINDS = {kind.name: kind for kind in (ENERGY, POINTS, COMPONENT)}


def objective_kind(objective) -> ObjectiveKind:
    """The kind named ``objective`` (a kind is returned as it is); an unknown name is a
    :class:`ModelError`."""
    if isinstance(objective, ObjectiveKind):
        return objective
    try:
        return OBJECTIVE_KINDS[objective]
    except (KeyError, TypeError):
        raise ModelError(f"unknown objective {objective!r} "
                         f"(use {', '.join(OBJECTIVE_KINDS)})") from None


def least_squares_forces(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """The minimum-norm least-squares solution of ``A X = B`` (``gelsd``, cond 1e-12), every
    column of B at once: the forces of eq 25 for a symmetric PSD ``A``, never NaN."""
    X, *_ = la.lstsq(A, B, cond=1e-12, lapack_driver="gelsd")
    return X


def bounded_forces(A: np.ndarray, b: np.ndarray, bound: np.ndarray):
    """The minimum-norm minimizer of ``½ fᵀ A f − bᵀ f`` (whose unbounded minimizer solves
    ``A f = b``, eq 25) subject to ``|f| ≤ bound``, and which links sit at a bound (int8,
    ±1 or 0): :func:`vgtcore.correction.bounded.box_qp` on ``(A, −b)``."""
    result = box_qp(A, -b, bound)
    return result.forces, result.active


def silence_columns(W: np.ndarray, k: np.ndarray) -> np.ndarray:
    """``W`` (n_c, u) with the columns of links that do not move the points set to zero.

    ``W_j k_j`` is the motion of the precision-point DOFs per unit stroke of link j
    (stroke ``e_j = f_j / k_j``); below :data:`SILENT_LINK` it is round-off.
    """
    silent = np.linalg.norm(W, axis=0) * k < SILENT_LINK
    return np.where(silent[None, :], 0.0, W)


def _solve(A, b, bound):
    """(f, active): eq 25 (minimum norm), or the bounded forces when ``bound`` is given."""
    if bound is None:
        return least_squares_forces(A, b), None
    return bounded_forces(A, b, bound)


def _field_forces(A: np.ndarray, B: np.ndarray, bound) -> np.ndarray:
    """f (u, n) solving ``A f = B`` column by column (eq 25, minimum norm), or with a
    ``bound`` (u,) the minimum-norm minimizer of ``½ fᵀ A f − Bᵀ f`` within it, every column
    a box QP of one batch."""
    if bound is None:
        return least_squares_forces(A, B)
    return box_qp(A, -B.T, bound).forces.T


def _half_norms(K, D: np.ndarray) -> np.ndarray:
    """``½ dᵀ K d`` (n,) of every column of D."""
    return 0.5 * np.einsum("in,in->n", D, np.asarray(K @ D))
