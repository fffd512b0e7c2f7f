"""``sizing.csv``: what the actuator of each active link must carry and travel — per u, the
best placement's links with their worst total axial load and worst stroke over the scenarios,
and the scenarios where they occur (what a buyer reads off a catalogue).

**The load.** An actuator carries the total axial load of its link rod in the corrected
state, not the correction force ``f_j`` (:mod:`vgtcore.member_checks`). With the strokes
``e_j = f_j / k_j`` as free elongations of the links (eqs 25-27) the corrected displacements
are ``δ* = δ + U f`` (eq 21, ``U = K⁻¹ H_S`` of eq 20) and link j carries::

    N*_j = N_j + k_j h_jᵀ U f − f_j = N_j + k_j (Φ_SS f)_j − f_j,   N_j = k_j (h_jᵀ δ − e⁰_j)

— its passive force (eq 1 under the load set, with the set's free elongations ``e⁰``) plus
the correction force, tension positive; ``Φ_SS = H_Sᵀ K⁻¹ H_S`` is the member flexibility of
the links (:mod:`vgtcore.correction.influence`). The forces f are the campaign's own, those of
``links.csv`` (:meth:`~placement.search.ScenarioSet.forces`: eq 25, or with force or stroke
limits the bounded optimum the objective used), whatever the objective. Per configuration K
is factorized once (:class:`~vgtcore.statics.Statics`) and U solved for the links of every
best placement at once.

**The rows.** One per u and link of that u's best placement (the search result with the
smallest objective, the first in study order on ties, never the reference: the placement of
``summary.json``'s ``best``), the links in the order of ``links.csv``. Over the scenarios
(configuration × load set): ``worst_load_<F>`` the ``N*_j`` of the largest ``|N*_j|``
(signed) and its scenario, ``worst_tension_<F>`` the largest tension and
``worst_compression_<F>`` the largest compression (both as magnitudes, 0 when the link is
never in tension, or never in compression); ``worst_stroke_<L>`` the ``e_j`` of the largest
``|e_j|`` (signed, positive extends the link) and its scenario, ``worst_extension_<L>`` and
``worst_retraction_<L>`` likewise; ``scenarios`` how many scenarios the worst is taken over.
Ties go to the first scenario, configuration-major.

**Random load sets** are left out, and ``note`` names them: their total load is random, and
its standard deviation needs the passive forces of every independent error
(:func:`vgtcore.correction.random_errors.random_statics`), which the scenario set does not keep
(it holds the objective's compressed error columns only). A study whose load sets are all
random has empty numbers and ``scenarios`` 0. ``links.csv`` gives their forces' mean and
standard deviation.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from placement.campaign.phases.configurations import SolvedConfigurations
from placement.campaign.study.types import Study
from placement.campaign.tables.columns import with_unit
from placement.search import ScenarioSet, SearchResult
from vgtcore.statics import Statics


def sizing_table(study: Study, configs: SolvedConfigurations, scenarios: ScenarioSet,
                 best: list[SearchResult]) -> pd.DataFrame:
    """sizing.csv (module docstring); ``best``: the best result of each u, by u."""
    model = study.model
    fixed = [l for l, s in enumerate(study.loads)
             if not any(model.load_case(c).random for c in s.cases)]
    left_out = [s.name for l, s in enumerate(study.loads) if l not in fixed]
    loads, strokes = link_states(study, configs, scenarios, best, fixed)
    names = [(m, scenarios.loads[l]) for m in scenarios.configurations for l in fixed]
    note = ("" if not left_out else
            f"random load set{'s' if len(left_out) > 1 else ''} {', '.join(left_out)} left "
            f"out: the total load is random (links.csv gives the mean and standard deviation "
            f"of the force f)")
    force, length = model.units.force, model.units.length
    rows = []
    for r in best:
        N = loads[id(r)].reshape(-1, r.u)                       # (scenarios, u)
        e = strokes[id(r)].reshape(-1, r.u)
        for j, p in enumerate(r.positions):
            load, stroke = _worst(N[:, j], names), _worst(e[:, j], names)
            rows.append({
                "method": r.method, "u": r.u, "link": scenarios.candidates[p],
                with_unit("worst_load", force): load[0],
                "load_worst_configuration": load[1], "load_worst_load_set": load[2],
                with_unit("worst_tension", force): load[3],
                with_unit("worst_compression", force): load[4],
                with_unit("worst_stroke", length): stroke[0],
                "stroke_worst_configuration": stroke[1], "stroke_worst_load_set": stroke[2],
                with_unit("worst_extension", length): stroke[3],
                with_unit("worst_retraction", length): stroke[4],
                "scenarios": len(names), "note": note})
    return pd.DataFrame(rows)


def link_states(study: Study, configs: SolvedConfigurations, scenarios: ScenarioSet,
                best: list[SearchResult], fixed: list[int]) -> tuple[dict, dict]:
    """({id(result): N* (M, len(fixed), u)}, {id(result): e (M, len(fixed), u)}): the total
    axial load ``N*_j = N_j + k_j (Φ_SS f)_j − f_j`` and the stroke ``e_j = f_j / k_j`` of
    every link of each result in every configuration under the load sets ``fixed`` (indices
    of fixed ones), f the campaign's forces (module docstring)."""
    model = study.model
    M = scenarios.n_configurations
    rods = {id(r): scenarios.rod_indices[r.positions] for r in best}
    loads = {id(r): np.zeros((M, len(fixed), r.u)) for r in best}
    strokes = {id(r): np.zeros((M, len(fixed), r.u)) for r in best}
    if not fixed or not best:
        return loads, strokes
    union = np.unique(np.concatenate(list(rods.values())))
    for m in range(M):
        conf = model.with_coords(configs.coords[m])
        statics = Statics(conf)
        cases = [study.loads[l].cases for l in fixed]
        F = np.column_stack([conf.case_vector(c) for c in cases])           # (N, Lf)
        e0 = np.column_stack([conf.free_elongations(c) for c in cases])     # (b, Lf)
        N = statics.axial_forces(statics.solve(F), e0)                      # eq 1, (b, Lf)
        H = statics.H[:, union]
        Phi = np.asarray(H.T @ statics.solve(H.toarray()))                  # H_Sᵀ U, eq 20
        for r in best:
            S = rods[id(r)]
            at = np.searchsorted(union, S)
            f = scenarios.forces(m, r.positions)[fixed]                     # (Lf, u)
            k = statics.k[S]
            loads[id(r)][m] = N[S].T + k * (f @ Phi[np.ix_(at, at)].T) - f
            strokes[id(r)][m] = f / k
    return loads, strokes


def _worst(x: np.ndarray, names: list) -> tuple:
    """(the value of the largest ``|x|``, its configuration, its load set, the largest
    positive value, the largest negative value's magnitude) over the scenarios; NaN and
    empty names without any."""
    if x.size == 0:
        return np.nan, "", "", np.nan, np.nan
    k = int(np.argmax(np.abs(x)))
    return (float(x[k]), names[k][0], names[k][1], float(max(x.max(), 0.0)),
            float(max(-x.min(), 0.0)))
