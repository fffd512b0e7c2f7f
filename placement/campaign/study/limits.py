"""The study keys of real actuators: ``[limits]``, ``measure`` and ``require``.

::

    measure = "residual"            # ratio (β, the default) | residual (J, or m for points)
    require = 1e-4                  # the residual every scenario must stay within
    [limits]                        # replace the model's max_force / max_stroke
    max_force = 5000.0              # N, every candidate rod
    max_stroke = 1e-4               # m, every candidate rod
    rods = { c1_t2 = { max_force = 8000.0 } }    # rod by rod, over the two above

Each fault is one line naming the study file and the key path (the reader's
:class:`~vgtcore.validation.Checker`).
"""

from __future__ import annotations

from placement.campaign.study.types import StudyLimits
from placement.search.objective.measures import MEASURES
from vgtcore.correction.limits import LIMIT_KEYS, Limits
from vgtcore.validation import positive_float, show

#: the top-level keys this module reads
KEYS = ("limits", "measure", "require")


def read_actuator_keys(v, data: dict, model) -> dict:
    """``{"limits", "measure", "require"}`` of a study (``v``: the reader's Checker):
    ``limits`` its :class:`~placement.campaign.study.types.StudyLimits` (the model's own
    without a ``[limits]`` table), ``measure`` one of
    :data:`~placement.search.objective.measures.MEASURES`, ``require`` a positive number (only
    with the residual measure) or None."""
    measure = v.choice(data.get("measure", "ratio"), "measure", MEASURES)
    require = None
    if "require" in data:
        require = _positive(v, data["require"], "require")
        if measure != "residual":
            v.fail("require", "a requirement bounds the residual: set measure = \"residual\"")
    return {"limits": _limits(v, data.get("limits"), model), "measure": measure,
            "require": require}


def _limits(v, spec, model) -> StudyLimits:
    if spec is None:
        return StudyLimits(None, None, {}, Limits.of(model))
    where = "limits"
    v.table(spec, where)
    v.keys(spec, {*LIMIT_KEYS, "rods"}, where)
    out = {key: _positive(v, spec[key], f"{where}.{key}") for key in LIMIT_KEYS if key in spec}
    rods = {}
    for rid, table in v.table(spec.get("rods", {}), f"{where}.rods").items():
        at = f"{where}.rods.{rid}"
        if rid not in model.rod_ids:
            v.fail(at, f"unknown rod {show(rid)} in {model.source}")
        v.table(table, at)
        v.keys(table, set(LIMIT_KEYS), at)
        if not table:
            v.fail(at, "give max_force, max_stroke or both")
        rods[rid] = {key: _positive(v, x, f"{at}.{key}") for key, x in table.items()}
    if not out and not rods:
        v.fail(where, "give max_force, max_stroke or a rods table")
    return StudyLimits(out.get("max_force"), out.get("max_stroke"), rods,
                       Limits.of(model, **out, rods=rods))


def _positive(v, value, where: str) -> float:
    """A positive number (:func:`~vgtcore.validation.positive_float`) at key path ``where``."""
    x = positive_float(value)
    if x is None:
        v.fail(where, f"expected a positive number, got {v.number(value, where):g}")
    return x
