"""Rod groups and per-rod tables of a model file: ``groups``, and the ``{rod or group: value}``
tables of the load cases (``temperature``, ``length_errors``, ``length_sigma``,
``temperature_sigma``).

``groups = { sun_side = ["l1", "l2"], legs = [...] }`` names sets of rods; a group may list
rods and other groups declared before it. A group's name may not be a rod id or ``default``.

A per-rod table is a number (every rod) or a table whose keys are rod ids and group names,
and optionally ``default`` (every rod not named otherwise). A rod that two named keys reach
(a rod and a group holding it, two overlapping groups) is refused, so that no value depends
on the order of the keys. Rods not reached get 0 (a load case's table) or the given fill
(the member keys of ``[defaults]``, :mod:`vgtcore.model.members`: NaN, not given).
"""

from __future__ import annotations

import numpy as np

from ..validation import Checker

#: the key of a per-rod table that reaches every rod not named otherwise
DEFAULT_KEY = "default"


def read_groups(v: Checker, spec, rod_ids: tuple) -> dict[str, np.ndarray]:
    """``{name: rod indices (ascending)}`` of the ``groups`` table."""
    groups = v.item_table(spec, "groups")
    index = {r: i for i, r in enumerate(rod_ids)}
    out: dict[str, np.ndarray] = {}
    for name, members in groups.items():
        where = f"group {name!r}"
        if name in index or name == DEFAULT_KEY:
            v.fail(where, "a group name must differ from every rod id and from 'default'")
        if not isinstance(members, list) or not members:
            v.fail(where, "must be a non-empty list of rod ids or earlier groups")
        rods = []
        for m in members:
            if isinstance(m, str) and m in index:
                rods.append(index[m])
            elif isinstance(m, str) and m in out:
                rods.extend(out[m].tolist())
            else:
                v.fail(where, f"unknown rod or group {m!r}")
        out[name] = np.unique(np.array(rods, dtype=np.intp))
    return out


def read_rod_values(v: Checker, spec, where: str, name: str, rod_ids: tuple, groups: dict,
                    nonnegative: bool = False, positive: bool = False,
                    fill: float = 0.0) -> np.ndarray:
    """The per-rod values (b,) of the table ``name`` of item ``where`` (module docstring):
    each value finite (not negative, or positive, when asked), ``fill`` for the rods it
    does not reach."""
    b = len(rod_ids)
    signs = {"nonnegative": nonnegative, "positive": positive}
    if not isinstance(spec, dict):
        value = v.item_number(spec, where, name, **signs)
        return np.full(b, value)
    if not spec:
        v.fail(where, f"{name} must name at least one rod or group")
    index = {r: i for i, r in enumerate(rod_ids)}
    out = np.full(b, fill)
    reached_by: dict[int, str] = {}
    for key, raw in spec.items():
        if key == DEFAULT_KEY and key not in index:
            continue
        value = v.item_number(raw, where, f"{name} of {key!r}", **signs)
        if key in index:
            rods = np.array([index[key]])
        elif key in groups:
            rods = groups[key]
        else:
            v.fail(where, f"{name}: unknown rod or group {key!r}")
        for r in rods.tolist():
            if r in reached_by:
                v.fail(where, f"{name}: rod {rod_ids[r]!r} is reached by both {reached_by[r]!r} "
                       f"and {key!r}")
            reached_by[r] = key
        out[rods] = value
    if DEFAULT_KEY in spec and DEFAULT_KEY not in index:
        value = v.item_number(spec[DEFAULT_KEY], where, f"{name} of 'default'", **signs)
        rest = np.setdiff1d(np.arange(b), np.fromiter(reached_by, dtype=np.intp, count=len(reached_by)))
        out[rest] = value
    return out


def write_rod_values(values: np.ndarray, rod_ids: tuple) -> dict:
    """A per-rod table for a model file: the nonzero values by rod id."""
    return {rod_ids[i]: float(values[i]) for i in np.flatnonzero(values)}
