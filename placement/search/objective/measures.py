"""What the placement objective aggregates: the ratio β, or the absolute residual.

β of eq 27 is a ratio, ``v / V``: the share of the deformation that the links leave. A
designer's requirement is absolute ("the tip stays within 0.1 mm in every configuration and
load set"), and the worst ratio may sit in a configuration whose displacement is tiny. So
the objective can aggregate either measure of each scenario s:

* ``"ratio"`` — ``β_s`` (dimensionless, eq 27; eqs 28-30 for the points);
* ``"residual"`` — the residual after the correction, from the same quadratic form
  (``v_s = V_s β_s``, ``V_s = 2V_s / 2``): for the energy and component objectives the
  residual elastic energy ``v_s`` (J in model units, eq 22 / eqs 2-27); for the points
  objective ``√(Σ_i ξ_i d_i²) = √(2 v_s)`` over the precision-point DOFs after the
  correction (the model's length unit, m; eqs 28-30).

Both are increasing functions of β_s in each scenario, so monotonicity (adding a link never
raises any β_s) holds for either, and so does every bound built on it.
"""

from __future__ import annotations

import numpy as np

from vgtcore.model.units import SI, Units

from placement.errors import PlacementError

#: what a placement objective can aggregate: the ``measure`` of a Problem
MEASURES = ("ratio", "residual")


def check_measure(measure: str) -> str:
    """``measure`` when it is one of :data:`MEASURES`, else a :class:`PlacementError`."""
    if measure not in MEASURES:
        raise PlacementError(f"unknown measure {measure!r} (use {', '.join(MEASURES)})")
    return measure


def unit(objective: str, measure: str, units: Units = SI) -> str:
    """The unit of a measure's values in the model's ``units``: ``""`` (a ratio), the
    length unit for the points objective, the energy unit (``J`` in SI) for the others."""
    if measure == "ratio":
        return ""
    return units.length if objective == "points" else units.energy


def measured(beta: np.ndarray, twoV: np.ndarray, objective: str, measure: str) -> np.ndarray:
    """The measure of scenarios whose ratios are ``beta`` (…, M, L) and 2V ``twoV`` (M, L).

    ``"ratio"``: ``beta`` itself (the same array). ``"residual"``: ``½ 2V β`` (J) or, for the
    points objective, ``√(2V β)`` (m); a β below 0 by round-off counts as 0.
    """
    if measure == "ratio":
        return beta
    left = np.maximum(beta, 0.0) * twoV
    return np.sqrt(left) if objective == "points" else 0.5 * left
