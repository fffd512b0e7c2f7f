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
has no β of its own (None). What differs between the objective kinds — the residual, the
forces of eq 25 — is carried by the kind (:mod:`vgtcore.correction.kinds`); this module
assembles the correction around it.

Real actuators (:mod:`vgtcore.correction.limits`): with force or stroke limits the forces are bounded,
``|f_j| ≤ b_j``, and each objective kind's residual is minimized over that box — the same ``A`` and
``b`` of eq 26 (energy; ``Wᵀ ξ W`` and ``Wᵀ ξ δ_c`` of the normal equations of eqs 28-30 for the
points; per component for the component objective), solved by :func:`vgtcore.correction.bounded.box_qp`
instead of eq 25: the minimum-norm optimum, with the unbounded β beside it.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from ..errors import ModelError
from .initial_residual import check_initial_residual, check_reaches_free_dofs
from .kinds import ComponentCorrection, ObjectiveKind, objective_kind
from .limits import Limits


@dataclass(frozen=True)
class CorrectionResult:
    """Outcome of one correction: forces, strokes, energies, β and displacements.

    ``objective`` is the objective kind's name. ``energy_before``/``energy_after`` are V and
    v of eq 22 (energy kind), V_m and v_m of eqs 29-30 (points kind) or Σ_e V^e and Σ_e v^e
    (component kind).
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


def correct(statics, case: str, links, objective: str | ObjectiveKind = "energy",
            max_force=None, max_stroke=None, limits: Limits | None = None) -> CorrectionResult:
    """Correct load case ``case`` with active links ``links`` (rod ids) by ``objective``.

    ``statics`` is a :class:`vgtcore.statics.Statics` of the model at configuration m;
    ``objective``: an objective kind or its name (:mod:`vgtcore.correction.kinds`).
    Limits: ``limits`` (a :class:`~vgtcore.correction.limits.Limits`), else the model's own with
    ``max_force`` (N) / ``max_stroke`` (m) for every link when given
    (:meth:`Limits.of <vgtcore.correction.limits.Limits.of>`); a link with a limit makes the
    correction bounded (module docstring).
    """
    model = statics.model
    kind = objective_kind(objective)
    links = tuple(links)
    if not links:
        raise ModelError(f"{model.source}: give at least one active link")
    if len(set(links)) != len(links):
        raise ModelError(f"{model.source}: an active link is named twice in {', '.join(links)}")
    S = model.rod_indices(links)
    F = model.case_vector(case)          # a case name, a combination text or {case: factor}
    check_reaches_free_dofs(model, case, F)
    delta = statics.solve(F)
    kind.check_model(model)
    check_initial_residual(model, kind, [case], F[:, None], delta[:, None],
                           np.array([2.0 * kind.residual(statics, delta)]))
    limits = Limits.of(model, max_force, max_stroke) if limits is None else limits

    def run(bound):
        U = influence_matrix(statics, S)
        f, active, parts = kind.forces(statics, delta, S, U, bound)
        corrected = corrected_displacements(statics, delta, S, f, influence=U)
        before, after = kind.residuals(statics, delta, corrected, parts)
        return _finish(kind.name, statics, S, links, f, before, after, delta, corrected,
                       active, components=parts)

    unbounded = run(None)
    if not limits.limited(S):
        return unbounded
    bound = limits.bounds(model, S)
    result = run(bound)
    limited_by = limits.kinds(model, S)
    return replace(result, bounds=bound, beta_unbounded=unbounded.beta,
                   active_bounds=tuple(k if a else None
                                       for k, a in zip(limited_by, result.active_bounds)))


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


def _ratio(after: float, before: float) -> float:
    return after / before if before > 0 else 0.0


def _finish(objective: str, statics, S, links, f, before, after, delta, corrected,
            active=None, **extra):
    """The result of objective kind ``objective`` (its name); ``active`` (u,) int8 of a
    bounded solve is kept in ``active_bounds`` until :func:`correct` names the limits."""
    k = statics.k[S]
    return CorrectionResult(objective=objective, links=links, forces=f, strokes=f / k,
                            energy_before=before, energy_after=after,
                            beta=_ratio(after, before), displacements=delta,
                            corrected=corrected,
                            active_bounds=None if active is None else tuple(active.tolist()),
                            **extra)
