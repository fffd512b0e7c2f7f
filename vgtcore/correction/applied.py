"""Given strokes applied: the residual and β of a truss whose links hold strokes that are not
(necessarily) the optimal ones of eqs 25-27.

A controller drives its links by strokes it looked up or interpolated, not by the exact
correction of the configuration it is in. Strokes ``e`` of the links S are free elongations
of their rods, like the length errors of :mod:`vgtcore.initial_strain`: eq 1 becomes ``K δ* =
F + H_S f`` with the pairs ``f = k_S ∘ e`` (``k = EA/L`` at this configuration), so that
``δ* = δ + U f`` (eq 21, ``U = K⁻¹ H_S`` of eq 20). That state's residual is the objective
kind's own (:mod:`vgtcore.correction.kinds`): ``½ δ*ᵀ K δ*`` for the energy (eq 22),
``½ δ*_cᵀ ξ δ*_c`` for the precision points (eqs 28-30), ``Σ_e v^e`` with each component's
links at their given forces for the component kind (eqs 2-17); and ``β = v / V`` (eq 27),
V the residual before any correction. For the strokes of :func:`vgtcore.correction.direct.correct`
this is that correction's β (up to round-off); any other strokes give a β at least that high
when the correction is the unbounded minimum (eq 25 minimizes v over f).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ModelError
from .direct import corrected_displacements, influence_matrix
from .initial_residual import check_initial_residual, check_reaches_free_dofs
from .kinds import ObjectiveKind, objective_kind


@dataclass(frozen=True)
class AppliedStrokes:
    """The state of given strokes: ``strokes`` e (length) and the pairs ``forces`` f = k e
    (force) of ``links``, the residuals ``energy_before`` V and ``energy_after`` v of the
    objective kind named ``objective`` (as :class:`~vgtcore.correction.direct.CorrectionResult`
    has them), ``beta`` = v / V, ``displacements`` δ and ``corrected`` δ* = δ + U f (N,)."""

    objective: str
    links: tuple[str, ...]
    strokes: np.ndarray
    forces: np.ndarray
    energy_before: float
    energy_after: float
    beta: float
    displacements: np.ndarray
    corrected: np.ndarray


def apply_strokes(statics, case, links, strokes, objective: str | ObjectiveKind = "energy",
                  ) -> AppliedStrokes:
    """The residual and β of load case ``case`` (a name, a combination text or ``{case:
    factor}``) when the links ``links`` (rod ids) hold ``strokes`` (u,) (length units), on
    ``statics`` (a :class:`vgtcore.statics.Statics` at the configuration), in the terms of
    ``objective`` (module docstring). A load with nothing to correct is refused as
    :func:`~vgtcore.correction.direct.correct` refuses it."""
    model = statics.model
    kind = objective_kind(objective)
    links = tuple(links)
    if not links:
        raise ModelError(f"{model.source}: give at least one active link")
    if len(set(links)) != len(links):
        raise ModelError(f"{model.source}: an active link is named twice in {', '.join(links)}")
    S = model.rod_indices(links)
    e = np.asarray(strokes, dtype=float)
    if e.shape != S.shape or not np.isfinite(e).all():
        raise ModelError(f"{model.source}: give one finite stroke per active link "
                         f"({S.size} links, strokes {e.shape})")
    F = model.case_vector(case)
    check_reaches_free_dofs(model, case, F)
    delta = statics.solve(F)
    kind.check_model(model)
    check_initial_residual(model, kind, [case], F[:, None], delta[:, None],
                           np.array([2.0 * kind.residual(statics, delta)]))
    f = statics.k[S] * e
    corrected = corrected_displacements(statics, delta, S, f,
                                        influence=influence_matrix(statics, S))
    before, after = kind.residuals(statics, delta, corrected,
                                   kind.applied_parts(statics, delta, S, f))
    return AppliedStrokes(objective=kind.name, links=links, strokes=e, forces=f,
                          energy_before=before, energy_after=after,
                          beta=after / before if before > 0 else 0.0, displacements=delta,
                          corrected=corrected)
