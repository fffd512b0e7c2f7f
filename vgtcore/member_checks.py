"""Sign-off checks of a truss under one load case, before and after a correction by active
links: the support reactions and their balance with the load, the axial force of every rod
before and after the correction, its stress and utilization, and the total axial load each
link's actuator carries (:func:`member_checks`).

**The corrected state.** The links' strokes ``e_j = f_j / k_j`` (eqs 25-27,
:class:`~vgtcore.correction.direct.CorrectionResult`) are free elongations of the link rods,
like the length errors of :mod:`vgtcore.initial_strain`: eq 1 is solved again with the
case's free elongations ``e⁰`` plus the strokes, ``K δ* = F + H_S f`` (``f = k_S e``), so that
``δ* = δ + U f`` (eq 21), and every rod carries ``N*_i = k_i (h_iᵀ δ* − e⁰_i − e_i)``
(``e_i = 0`` off the links), tension positive. For a link rod j this is::

    N*_j = N_j + k_j h_jᵀ U f − f_j

— its passive force ``N_j`` (eq 1 without the links) plus the correction force
``k_j h_jᵀ U f − f_j``: the stroke is the pair ``f_j`` pushing the link's ends apart (the unit
pair ``v_j = h_j`` of eq 19), which the link itself pushes with, so it takes ``−f_j``, and
the structure, moved by ``U f`` (eq 20), stretches it back by ``k_j h_jᵀ U f``. The actuator
carries ``N*_j``, not ``f_j``: in a statically determinate truss a stroke strains nothing
(``k_j h_jᵀ U f = f_j``) and ``N*_j = N_j`` whatever ``f_j`` is. The other rods carry
``N*_i = N_i + k_i h_iᵀ U f``. At the optimum of the energy objective (eq 25,
``Uᵀ K δ* = H_Sᵀ δ* = 0``) the links end at their original lengths, so there
``N*_j = −f_j − k_j e⁰_j``. ``tests/mechanics/test_member_checks.py`` checks these forms, and the
corrected state against OpenSees with the strokes as initial strains.

**Reactions.** ``R = K δ − F`` at the supported DOFs (the residual of eq 1 there,
:meth:`~vgtcore.statics.Statics.reactions`), after the correction ``R* = K δ* − F − H_S f``.
The whole truss is in equilibrium, ``Σ R + Σ F = 0`` per direction
(:attr:`MemberChecks.imbalance` is what round-off leaves of it). The links' pairs are
self-equilibrated, so ``Σ R* = Σ R``, but on redundant supports a correction moves load
from one support to another.

**Utilization** of rod i: ``max(|σ_i| / fy_i, max(−N_i, 0) / N_cr,i)``, the stress
``σ = N / A`` against the yield stress and, in compression only, the axial force against the
Euler load ``N_cr = π² E I / (K L)²`` (``K`` = ``buckling_k``, L the rod's length at this
configuration): 1 is at yield or at the Euler load. A part whose data the model lacks
(``fy``; ``I`` or ``radius``) is left out for that rod (:mod:`vgtcore.model.members`), and
:attr:`MemberChecks.missing` says which. The checked state is the corrected one when a
correction is given, else the passive one.

Fixed load cases and combinations of them only: a random case (alone or in a combination)
is refused in one line — its rod errors have zero mean, so a mean state would show no load
of theirs at all, and ``vgt static`` gives their standard deviations instead.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import ModelError
from .model.combinations import parse_combination


@dataclass(frozen=True)
class MemberChecks:
    """The sign-off of one load case (module docstring). Per node ``(n_nodes, dim)``:
    ``reactions`` before the correction and ``reactions_after`` (zero where a direction is
    not supported); per rod ``(b,)``: ``axial_forces`` before and ``axial_forces_after``
    (both tension positive), ``stresses`` σ = N / A, ``yield_utilization`` ``|σ| / fy`` (NaN
    without fy) and ``buckling_utilization`` max(−N, 0) / N_cr (NaN without I) of the checked
    state; ``applied`` the sum of the load per direction (dim,). Per active link (none
    without a correction): ``links`` (rod ids), ``link_rods`` (their indices),
    ``link_loads`` ``N*_j`` and ``strokes`` ``e_j``. Without a correction the ``*_after``
    arrays are the ``before`` ones and ``corrected`` is False.
    """

    case: str | dict
    corrected: bool
    applied: np.ndarray
    reactions: np.ndarray
    reactions_after: np.ndarray
    axial_forces: np.ndarray
    axial_forces_after: np.ndarray
    stresses: np.ndarray
    yield_utilization: np.ndarray
    buckling_utilization: np.ndarray
    links: tuple[str, ...]
    link_rods: np.ndarray
    link_loads: np.ndarray
    strokes: np.ndarray

    @property
    def utilization(self) -> np.ndarray:
        """``max(|σ| / fy, max(−N, 0) / N_cr)`` (b,) over the parts the rod has data for, NaN
        where it has none."""
        return np.fmax(self.yield_utilization, self.buckling_utilization)

    @property
    def governing(self) -> tuple[str | None, ...]:
        """Per rod, the part that gives its utilization: ``"yield"``, ``"buckling"`` or None
        (no data)."""
        y, b = self.yield_utilization, self.buckling_utilization
        mode = np.where(np.isnan(y) | (b > y), "buckling", "yield").astype(object)
        mode[np.isnan(self.utilization)] = None
        return tuple(mode.tolist())

    @property
    def order(self) -> np.ndarray:
        """Rod indices, the most utilized first; rods without a utilization last, in rod
        order."""
        u = self.utilization
        return np.argsort(np.where(np.isnan(u), np.inf, -u), kind="stable")

    @property
    def missing(self) -> dict[str, np.ndarray]:
        """The rods (indices) without the data of each part: ``{"fy": …, "I or radius": …}``."""
        return {"fy": np.flatnonzero(np.isnan(self.yield_utilization)),
                "I or radius": np.flatnonzero(np.isnan(self.buckling_utilization))}

    @property
    def imbalance(self) -> np.ndarray:
        """``Σ R + Σ F`` per direction (dim,) of the checked state: zero up to round-off."""
        return self.reactions_after.sum(axis=0) + self.applied


def member_checks(statics, case, correction=None) -> MemberChecks:
    """The sign-off checks of load case ``case`` (a name, a combination text or ``{case:
    factor}``, fixed cases only) on ``statics`` (:class:`~vgtcore.statics.Statics` of the
    model at its configuration), after ``correction`` when given: a
    :class:`~vgtcore.correction.direct.CorrectionResult` of that case, or anything with its
    ``links`` (rod ids) and ``strokes`` (their free elongations e, length). See the module
    docstring for the corrected state, the reactions and the utilization."""
    model = statics.model
    for name in parse_combination(model, case):
        if model.load_case(name).random:
            raise ModelError(f"{model.source}: load case {case!r}: {name!r} is random: the "
                             f"sign-off checks take fixed cases only (its rod errors have "
                             f"zero mean; vgt static gives their standard deviations)")
    F = model.case_vector(case)
    e0 = model.free_elongations(case)
    delta = statics.solve(F)
    N = statics.axial_forces(delta, e0)
    R = statics.reactions(delta, F)
    links = () if correction is None else tuple(correction.links)
    S = model.rod_indices(links)
    if np.unique(S).size != S.size:
        raise ModelError(f"{model.source}: an active link is named twice in {', '.join(links)}")
    strokes = np.zeros(0) if correction is None else np.asarray(correction.strokes, float)
    if strokes.shape != S.shape or not np.isfinite(strokes).all():
        raise ModelError(f"{model.source}: give one finite stroke per active link "
                         f"({S.size} links, strokes {strokes.shape})")
    N_after, R_after = N, R
    if correction is not None:
        e = np.zeros(model.n_rods)
        e[S] = strokes
        F_after = F + statics.H @ (statics.k * e)                 # F + H_S f, f = k_S e
        delta_after = statics.solve(F_after)
        N_after = statics.axial_forces(delta_after, e0 + e)
        R_after = statics.reactions(delta_after, F_after)
    stresses, y, b = _utilization(model, N_after)
    shape = (model.n_nodes, model.dim)
    return MemberChecks(
        case=case, corrected=correction is not None,
        applied=F.reshape(shape).sum(axis=0), reactions=R.reshape(shape),
        reactions_after=R_after.reshape(shape), axial_forces=N, axial_forces_after=N_after,
        stresses=stresses, yield_utilization=y, buckling_utilization=b, links=links,
        link_rods=S, link_loads=N_after[S], strokes=strokes)


def _utilization(model, N: np.ndarray):
    """``(σ, |σ| / fy, max(−N, 0) / N_cr)`` (b,) of axial forces ``N``, NaN where the model has
    no fy / I; a value that is not a finite number (double precision overflows) is refused,
    naming its rod."""
    nan = np.full(model.n_rods, np.nan)
    fy = nan if model.fy is None else model.fy
    I = nan if model.I is None else model.I
    K = 1.0 if model.buckling_k is None else model.buckling_k
    with np.errstate(over="ignore", under="ignore", divide="ignore", invalid="ignore"):
        stresses = N / model.A
        y = np.abs(stresses) / fy
        N_cr = np.pi ** 2 * model.E * I / (K * model.lengths) ** 2
        buckling = np.maximum(-N, 0.0) / N_cr
    bad = np.flatnonzero(~np.isfinite(stresses) | (~np.isnan(fy) & ~np.isfinite(y))
                         | (~np.isnan(I) & ~np.isfinite(buckling)))
    if bad.size:
        k = int(bad[0])
        raise ModelError(f"{model.source}: rod {model.rod_ids[k]!r}: its stress or "
                         f"utilization is not a finite number (N {N[k]:.3g}, A "
                         f"{model.A[k]:.3g}, N_cr {N_cr[k]:.3g}): check the model's units")
    return stresses, y, buckling
