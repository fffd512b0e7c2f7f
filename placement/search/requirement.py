"""A designer's requirement, and "how many links do I need".

A requirement is an absolute bound on the residual of every scenario — "the tip stays within
0.1 mm in every configuration and load set" — in the unit of the residual measure
(:mod:`placement.search.objective.measures`: J for the energy and component objectives, m for the
precision points). A placement meets it when its residual is at most the requirement in
*every* scenario (whatever the aggregate the search minimized) — under ``one-failure``,
after the loss of any one of its links. Over a range of u the answer
is the smallest u whose best placement meets it; when none does, one line says by how much
the closest one misses.
"""

from __future__ import annotations

from dataclasses import dataclass

from placement.errors import PlacementError
from placement.search.result import AFTER_ANY_FAILURE, SearchResult


@dataclass(frozen=True)
class Required:
    """The answer: ``result`` the placement at the smallest u that meets the requirement
    (None when none does), ``message`` one line saying so (or by how much it was missed)."""

    value: float
    unit: str
    result: SearchResult | None
    message: str

    def record(self) -> dict | None:
        """``{"u", "links", "value"}`` of the placement that meets it (``value``: its worst
        residual), or None."""
        if self.result is None:
            return None
        r = self.result
        return {"u": r.u, "links": list(r.links), "value": worst_value(r)}


def worst_value(result: SearchResult) -> float:
    """The largest residual of ``result`` over its scenarios; under ``one-failure``, over
    its scenarios and the loss of each one of its links (:data:`AFTER_ANY_FAILURE`): a
    placement robust to one failure meets a requirement when it does after any failure."""
    if result.measure != "residual":
        raise PlacementError(f"a requirement needs the residual measure, and the {result.method} "
                             f"result at u = {result.u} is a {result.measure}")
    column = (AFTER_ANY_FAILURE if AFTER_ANY_FAILURE in result.per_scenario.columns
              else "residual")
    return float(result.per_scenario[column].max())


def meets(result: SearchResult, value: float) -> bool:
    """Whether ``result`` keeps the residual within ``value`` in every scenario."""
    return worst_value(result) <= value


def smallest_u(best: list[SearchResult], value: float, unit: str) -> Required:
    """The requirement's answer over the best placement of each u (``best``, any order)."""
    best = sorted(best, key=lambda r: r.u)
    if not best:
        raise PlacementError("a requirement needs at least one placement to check")
    for r in best:
        worst = worst_value(r)
        if worst <= value:
            return Required(value, unit, r, f"u = {r.u} meets the requirement: its worst "
                            f"residual is {worst:.4g} {unit} <= {value:g} {unit} "
                            f"({' '.join(r.links)}, {r.method})")
    closest = min(best, key=worst_value)
    worst = worst_value(closest)
    return Required(value, unit, None,
                    f"not met up to u = {best[-1].u}: the closest placement (u = {closest.u}, "
                    f"{closest.method}) leaves {worst:.4g} {unit} in its worst scenario, "
                    f"{worst - value:.3g} {unit} ({worst / value:.3g} times) above the "
                    f"requirement of {value:g} {unit}")
