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

Each measure is a :class:`Measure` — :data:`RATIO`, :data:`RESIDUAL` — that carries its unit
and how it is computed from β and 2V; what the residual is for each objective kind is the
kind's own (:meth:`~vgtcore.correction.kinds.ObjectiveKind.residual_measure`). Files, the
command line and JSON name a measure by its ``name``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from placement.errors import PlacementError
from vgtcore.correction.kinds import ObjectiveKind, objective_kind
from vgtcore.model.units import SI, Units


class Measure(ABC):
    """What the objective aggregates of each scenario (module docstring)."""

    #: the measure's key in files, on the command line and in JSON
    name: str

    def __repr__(self) -> str:
        return f"<measure {self.name!r}>"

    @abstractmethod
    def unit(self, kind: ObjectiveKind, units: Units) -> str:
        """The unit of the measure's values under objective kind ``kind``, in ``units``."""

    @abstractmethod
    def of(self, beta: np.ndarray, twoV: np.ndarray, kind: ObjectiveKind) -> np.ndarray:
        """The measure of scenarios whose ratios are ``beta`` (…, M, L) and 2V ``twoV``
        (M, L), under objective kind ``kind``."""


class RatioMeasure(Measure):
    """β itself (dimensionless, eq 27)."""

    name = "ratio"

    def unit(self, kind, units):
        return ""

    def of(self, beta, twoV, kind):
        """``beta`` itself (the same array)."""
        return beta


class ResidualMeasure(Measure):
    """The residual after the correction, ``v = ½ 2V β`` as the kind measures it."""

    name = "residual"

    def unit(self, kind, units):
        return kind.residual_unit(units)

    def of(self, beta, twoV, kind):
        """``½ 2V β`` (J) or, for the points kind, ``√(2V β)`` (m); a β below 0 by round-off
        counts as 0."""
        return kind.residual_measure(np.maximum(beta, 0.0) * twoV)


#: β itself, the default measure
RATIO = RatioMeasure()
#: the residual after the correction, in the kind's units
RESIDUAL = ResidualMeasure()
#: the measures by name
MEASURES = {measure.name: measure for measure in (RATIO, RESIDUAL)}


def measure_of(measure) -> Measure:
    """The measure named ``measure`` (a measure is returned as it is); an unknown name is a
    :class:`PlacementError`."""
    if isinstance(measure, Measure):
        return measure
    try:
        return MEASURES[measure]
    except (KeyError, TypeError):
        raise PlacementError(f"unknown measure {measure!r} (use {', '.join(MEASURES)})") from None


def check_measure(measure: str) -> str:
    """The name of ``measure`` when it is one of :data:`MEASURES`, else a
    :class:`PlacementError`."""
    return measure_of(measure).name


def unit(objective: str | ObjectiveKind, measure: str | Measure, units: Units = SI) -> str:
    """The unit of a measure's values in the model's ``units``: ``""`` (a ratio), the
    length unit for the points objective, the energy unit (``J`` in SI) for the others."""
    return measure_of(measure).unit(objective_kind(objective), units)


def measured(beta: np.ndarray, twoV: np.ndarray, objective: str | ObjectiveKind,
             measure: str | Measure) -> np.ndarray:
    """The measure of scenarios whose ratios are ``beta`` (…, M, L) and 2V ``twoV`` (M, L)
    under objective kind ``objective``: :meth:`Measure.of`."""
    return measure_of(measure).of(beta, twoV, objective_kind(objective))
