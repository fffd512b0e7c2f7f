"""Force and stroke limits of real actuators: the bound on each link force.

An active link j delivers the correcting force ``f_j`` of eq 25 (N, extension positive) by
changing its free length by the stroke ``e_j = f_j / k_j``, ``k_j = E_j A_j / l_j`` at the
configuration at hand (eq 31). A catalogue actuator has a rated force and a stroke, so ::

    |f_j| ≤ max_force_j   and   |e_j| ≤ max_stroke_j   ⇔   |f_j| ≤ b_j = min(max_force_j, k_j ·
    max_stroke_j),

one bound on the force per link and configuration (the stroke limit is worth more force on
a stiffer, shorter link). A limit that is not given is +inf; with no limit at all the
correction is the unbounded one of eqs 19-30. With limits it is the box-constrained problem
solved by :mod:`vgtcore.correction.bounded`.

Where the limits come from (:meth:`Limits.of`): a model file gives ``max_force`` and
``max_stroke`` per rod or in its ``[defaults]`` (:attr:`Model.max_force`, NaN: none); a
caller (a study file, the command line) may override them for every rod at once and then
rod by rod.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import ModelError
from ..validation import brief, positive_float

#: the two limits, by the name a model or study key gives them
LIMIT_KEYS = ("max_force", "max_stroke")


@dataclass(frozen=True, eq=False)
class Limits:
    """Per model rod: ``max_force`` (N) and ``max_stroke`` (m), +inf where there is none."""

    max_force: np.ndarray
    max_stroke: np.ndarray

    @classmethod
    def of(cls, model, max_force=None, max_stroke=None, rods=None) -> Limits:
        """The limits of ``model``'s rods: the model's own (its rods, its ``[defaults]``),
        then ``max_force`` / ``max_stroke`` for every rod (a positive number replaces the
        model's value of that limit), then ``rods`` = ``{rod id: {"max_force": F,
        "max_stroke": E}}`` rod by rod. A value that is not a positive number, or an unknown
        rod, raises :class:`~vgtcore.errors.ModelError`."""
        b = model.n_rods
        values = {}
        for key, given in zip(LIMIT_KEYS, (max_force, max_stroke)):
            own = getattr(model, key)
            column = np.full(b, np.inf) if own is None else np.where(np.isnan(own), np.inf, own)
            if given is not None:
                column = np.full(b, _positive(model, key, given, "every rod"))
            values[key] = column.astype(float)
        for rid, table in (rods or {}).items():
            i = model.rod_index(rid)
            for key, value in table.items():
                if key not in LIMIT_KEYS:
                    raise ModelError(f"{model.source}: rod {rid!r}: unknown limit {key!r} "
                                     f"(use {', '.join(LIMIT_KEYS)})")
                values[key][i] = _positive(model, key, value, f"rod {rid!r}")
        return cls(values["max_force"], values["max_stroke"])

    def limited(self, rods) -> bool:
        """Whether one of the rods (model indices) has a limit."""
        rods = np.asarray(rods, dtype=np.intp)
        return bool(np.isfinite(self.max_force[rods]).any()
                    or np.isfinite(self.max_stroke[rods]).any())

    def bounds(self, model, rods) -> np.ndarray:
        """``b_j = min(max_force_j, k_j · max_stroke_j)`` (N) of the rods (model indices) at
        ``model``'s configuration (k_j = E_j A_j / l_j there, eq 31); inf: no limit."""
        rods = np.asarray(rods, dtype=np.intp)
        k = model.axial_stiffness[rods]
        return np.minimum(self.max_force[rods], k * self.max_stroke[rods])

    def kinds(self, model, rods) -> tuple[str | None, ...]:
        """Which limit sets each rod's bound at ``model``'s configuration: ``"force"``,
        ``"stroke"`` or None (no limit); the force limit where both give the same bound."""
        rods = np.asarray(rods, dtype=np.intp)
        force = self.max_force[rods]
        stroke = model.axial_stiffness[rods] * self.max_stroke[rods]
        return tuple(None if math.isinf(min(f, s)) else "force" if f <= s else "stroke"
                     for f, s in zip(force.tolist(), stroke.tolist()))


def _positive(model, key: str, value, where: str) -> float:
    """``value`` as a positive finite float (:func:`~vgtcore.validation.positive_float`), or
    a ModelError naming ``where``."""
    x = positive_float(value)
    if x is None:
        raise ModelError(f"{model.source}: {where}: {key} must be a positive finite number, "
                         f"got {brief(value)}")
    return x
