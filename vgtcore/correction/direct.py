"""Correction of static deformations by active links: the direct formulas (eqs 19-30).

These functions assemble the correction problem as the paper writes it — the influence
matrix ``U`` column by column (eq 20), ``A = Uᵀ K U`` and ``b = −Uᵀ K δ`` (eq 26), the forces
``f`` of eq 25, the residual ``v`` of eq 22 and ``β = v / V`` (eq 27) — and are the reference
the fast influence form (:mod:`vgtcore.correction.influence`) is tested against.

Sign conventions: the unit force pair of active link j is ``v_j = h_j`` (it pushes the two
ends apart), so a positive force extends the link. A free length change ``e_j`` of a link of
stiffness ``k_j = E_j A_j / L_j`` is the same as the pair ``f_j = k_j e_j``: results report both
the force (N) and the stroke ``e_j = f_j / k_j`` (m).

Dependent links (a singular ``A``) get the minimum-norm least-squares forces, which reach the
same minimum; so do fewer precision-point DOFs than links (eqs 28-30). A load that leaves
nothing to correct (``V`` zero or round-off: no force on a free DOF, precision points that do
not move) is refused with :class:`~vgtcore.errors.NothingToCorrect`
(:mod:`vgtcore.correction.initial_residual`), never reported as β = 0; a component that does not deform
has no β of its own (None).

Real actuators (:mod:`vgtcore.correction.limits`): with force or stroke limits the forces are bounded,
``|f_j| ≤ b_j``, and each objective's residual is minimized over that box — the same ``A`` and
``b`` of eq 26 (energy; ``Wᵀ ξ W`` and ``Wᵀ ξ δ_c`` of the normal equations of eqs 28-30 for the
points; per component for the component objective), solved by :func:`vgtcore.correction.bounded.box_qp`
instead of eq 25: the minimum-norm optimum, with the unbounded β beside it.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
import scipy.linalg as la

from .bounded import box_qp
from .components import build_components, local_rod_vectors
from ..errors import ModelError
from .initial_residual import check_initial_residual, check_reaches_free_dofs
from .limits import Limits

OBJECTIVES = ("energy", "points", "component")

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


@dataclass(frozen=True)
class CorrectionResult:
    """Outcome of one correction: forces, strokes, energies, β and displacements.

    ``energy_before``/``energy_after`` are V and v of eq 22 (energy objective), V_m and v_m of
    eqs 29-30 (points objective) or Σ_e V^e and Σ_e v^e (component objective).
    ``displacements`` is δ (length N), ``corrected`` δ* = δ + U f (eq 21,
    :func:`corrected_displacements`). With limits (:mod:`vgtcore.correction.limits`): ``bounds`` the
    bound b_j (N) of each link, ``active_bounds`` per link ``"force"`` or ``"stroke"`` (the
    limit it sits at) or None, and ``beta_unbounded`` the β without limits; all three are
    None when no link has a limit.
    """

    objective: str
    links: tuple[str, ...]
    forces: np.ndarray
    strokes: np.ndarray
    energy_before: float
    energy_after: float
    beta: float
    displacements: np.ndarray
    corrected: np.ndarray
    components: dict[str, ComponentCorrection] = field(default_factory=dict)
    bounds: np.ndarray | None = None
    active_bounds: tuple[str | None, ...] | None = None
    beta_unbounded: float | None = None


def correct(statics, case: str, links, objective: str = "energy", max_force=None,
            max_stroke=None, limits: Limits | None = None) -> CorrectionResult:
    """Correct load case ``case`` with active links ``links`` (rod ids) by ``objective``.

    ``statics`` is a :class:`vgtcore.statics.Statics` of the model at configuration m.
    Limits: ``limits`` (a :class:`~vgtcore.correction.limits.Limits`), else the model's own with
    ``max_force`` (N) / ``max_stroke`` (m) for every link when given
    (:meth:`Limits.of <vgtcore.correction.limits.Limits.of>`); a link with a limit makes the
    correction bounded (module docstring).
    """
    model = statics.model
    if objective not in OBJECTIVES:
        raise ModelError(f"unknown objective {objective!r} (use {', '.join(OBJECTIVES)})")
    links = tuple(links)
    if not links:
        raise ModelError(f"{model.source}: give at least one active link")
    if len(set(links)) != len(links):
        raise ModelError(f"{model.source}: an active link is named twice in {', '.join(links)}")
    S = model.rod_indices(links)
    F = model.case_vector(case)          # a case name, a combination text or {case: factor}
    check_reaches_free_dofs(model, case, F)
    delta = statics.solve(F)
    dofs, weights = model.precision_dofs()
    if objective == "points" and dofs.size == 0:
        raise ModelError(f"{model.source}: the points objective needs precision points")
    if objective == "component" and not model.components:
        raise ModelError(f"{model.source}: the component objective needs rods with a component")
    before = _initial_residual(statics, objective, delta, dofs, weights)
    check_initial_residual(model, objective, [case], F[:, None], delta[:, None],
                           np.array([2.0 * before]), dofs)
    limits = Limits.of(model, max_force, max_stroke) if limits is None else limits

    def run(bound):
        if objective == "energy":
            return _energy(statics, delta, S, links, bound)
        if objective == "points":
            return _points(statics, delta, S, links, dofs, weights, bound)
        return _components(statics, delta, S, links, bound)

    unbounded = run(None)
    if not limits.limited(S):
        return unbounded
    bound = limits.bounds(model, S)
    result = run(bound)
    kinds = limits.kinds(model, S)
    return replace(result, bounds=bound, beta_unbounded=unbounded.beta,
                   active_bounds=tuple(k if a else None
                                       for k, a in zip(kinds, result.active_bounds)))


def _initial_residual(statics, objective: str, delta, dofs, weights) -> float:
    """V before any correction: ½ δᵀKδ (eq 22), ½ δ_cᵀ ξ δ_c (eqs 28-30) or Σ_e V^e
    (eq 17)."""
    if objective == "energy":
        return statics.energy(delta)
    if objective == "points":
        return 0.5 * float(np.sum(weights * delta[dofs] ** 2))
    components = build_components(statics.model).values()
    return float(sum(c.energy(c.split(c.to_local(delta))[1]) for c in components))


def influence_matrix(statics, S: np.ndarray) -> np.ndarray:
    """``U`` (N, u): column j is the displacement under the unit pair of link S[j] (eqs 19-20)."""
    return statics.solve(statics.H[:, S].toarray())


def corrected_displacements(statics, delta: np.ndarray, rods, forces: np.ndarray,
                            influence: np.ndarray | None = None) -> np.ndarray:
    """The corrected shape ``δ* = δ + K⁻¹ H_S f`` (eq 21), length N.

    ``delta``: δ (length N) at the configuration of ``statics``; ``rods``: the model rod
    indices S of the active links; ``forces``: their link forces f (N, extension positive).
    Solves ``K x = H_S f`` once; a caller that holds ``U = K⁻¹ H_S``
    (:func:`influence_matrix`) passes it as ``influence`` and gets ``δ + U f`` instead, the
    same shape up to round-off, without the solve.
    """
    if influence is not None:
        return delta + influence @ forces
    return delta + statics.solve(statics.H[:, rods] @ forces)


def least_squares_forces(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Minimum-norm solution of ``A f = b`` for a symmetric PSD ``A`` (eq 25), never NaN."""
    f, *_ = la.lstsq(A, b, cond=1e-12, lapack_driver="gelsd")
    return f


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


def _ratio(after: float, before: float) -> float:
    return after / before if before > 0 else 0.0


def _finish(objective, statics, S, links, f, before, after, delta, corrected, active=None,
            **extra):
    """The result; ``active`` (u,) int8 of a bounded solve is kept in ``active_bounds`` until
    :func:`correct` names the limits."""
    k = statics.k[S]
    return CorrectionResult(objective=objective, links=links, forces=f, strokes=f / k,
                            energy_before=before, energy_after=after,
                            beta=_ratio(after, before), displacements=delta,
                            corrected=corrected,
                            active_bounds=None if active is None else tuple(active.tolist()),
                            **extra)


def _solve(A, b, bound):
    """(f, active): eq 25 (minimum norm), or the bounded forces when ``bound`` is given."""
    if bound is None:
        return least_squares_forces(A, b), None
    return bounded_forces(A, b, bound)


def _energy(statics, delta, S, links, bound=None):
    """Whole-structure energy objective: eqs 22-27 with K as the weighting matrix."""
    U = influence_matrix(statics, S)
    K = statics.K
    A = U.T @ (K @ U)
    b = -U.T @ (K @ delta)
    f, active = _solve(A, b, bound)
    corrected = corrected_displacements(statics, delta, S, f, influence=U)
    return _finish("energy", statics, S, links, f, statics.energy(delta),
                   statics.energy(corrected), delta, corrected, active)


def _points(statics, delta, S, links, dofs, weights, bound=None):
    """Precision-point objective (eqs 28-30): ``v_m = ½ δ*_cᵀ ξ δ*_c``.

    Eq 30 drops the ½; it cancels in β_m = v_m / V_m. With fewer DOFs than links the forces
    are the minimum-norm ones. With a ``bound`` the normal equations ``Wᵀ ξ W f = −Wᵀ ξ δ_c``
    give the box QP.
    """
    U = influence_matrix(statics, S)
    root = np.sqrt(weights)
    W = silence_columns(U[dofs], statics.k[S])
    active = None
    if bound is None:
        f, *_ = la.lstsq(root[:, None] * W, -root * delta[dofs], cond=1e-12,
                         lapack_driver="gelsd")
    else:
        f, active = bounded_forces(W.T @ (weights[:, None] * W), -W.T @ (weights * delta[dofs]),
                                   bound)
    corrected = corrected_displacements(statics, delta, S, f, influence=U)
    before = 0.5 * float(np.sum(weights * delta[dofs] ** 2))
    after = 0.5 * float(np.sum(weights * corrected[dofs] ** 2))
    return _finish("points", statics, S, links, f, before, after, delta, corrected, active)


def _components(statics, delta, S, links, bound=None):
    """Component-wise correction (eqs 2-27): each component by the links that lie in it.

    For component e, ``δ^e`` in local axes is split into rigid and deformable parts (eq 17);
    ``U^e = k^e⁺ v^e`` (eq 20) is solved in the deformable subspace; ``A^e``, ``b^e`` (eq 26),
    ``f^e`` (eq 25, or bounded by ``bound``) and ``v^e`` (eq 22) follow, and
    β = Σ v^e / Σ V^e. Links in no component (actuators used as links) correct nothing here
    and get zero force.
    """
    model = statics.model
    f = np.zeros(len(S))
    active = np.zeros(len(S), dtype=np.int8)
    before = after = 0.0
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
        parts[name] = ComponentCorrection(tuple(links[j] for j in mine), f_e, V_e, v_after,
                                          v_after / V_e if V_e > 0 else None)
        before += V_e
        after += v_after
    U = influence_matrix(statics, S)  # δ* = what the assembled structure does under f
    corrected = corrected_displacements(statics, delta, S, f, influence=U)
    return _finish("component", statics, S, links, f, before, after, delta, corrected,
                   None if bound is None else active, components=parts)
