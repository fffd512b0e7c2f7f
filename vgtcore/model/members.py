"""The member keys of a model file, what the sign-off checks of :mod:`vgtcore.member_checks`
need: ``fy`` (yield stress, force/length²), ``I`` (second moment of area, length⁴) or
``radius`` (radius of gyration, length: ``I = A · radius²``) and ``buckling_k`` (the
effective-length factor K of the Euler load, 1 for pinned ends).

Each is given on a rod (``[[rods]]``, a number) or in ``[defaults]``, there a number (every
rod) or a per-rod table ``{rod or group: value, default: value}``
(:mod:`vgtcore.model.rod_values`; a rod reached by two named keys is refused). A rod's own
value wins over ``[defaults]``, and a rod's own ``I`` or ``radius`` over both of
``[defaults]``. Every value must be finite and positive; a rod that gets both ``I`` and
``radius`` from the same place (its own keys, or ``[defaults]``) is refused. A rod reached by
neither has no value (NaN): no yield check without ``fy``, no buckling check without ``I``;
``buckling_k`` is 1 where not given. A key given for no rod is ``None`` in the model.
"""

from __future__ import annotations

import math

import numpy as np

from ..validation import Checker
from .rod_values import read_rod_values

#: the member keys, on a rod and in ``[defaults]``
MEMBER_KEYS = ("fy", "I", "radius", "buckling_k")


def read_members(v: Checker, rods: list, defaults: dict, rod_ids: tuple, groups: dict,
                 A: np.ndarray) -> dict[str, np.ndarray | None]:
    """``{"fy", "I", "buckling_k"}`` (b,) of the ``[[rods]]`` tables ``rods`` (already
    checked to be tables with ids ``rod_ids``) and ``[defaults]``, each None when no rod
    has it (module docstring); ``A`` the rods' areas, for ``radius``."""
    own = {key: np.array([_own(v, rod, key) for rod in rods]) for key in MEMBER_KEYS}
    given = {key: read_rod_values(v, defaults[key], "defaults", key, rod_ids, groups,
                                  positive=True, fill=math.nan)
             if key in defaults else np.full(len(rod_ids), math.nan) for key in MEMBER_KEYS}
    I_own = _second_moment(v, own, A, rod_ids, None)
    I_default = _second_moment(v, given, A, rod_ids, "defaults")
    out = {"fy": _first(own["fy"], given["fy"]),
           "I": _first(I_own, I_default),
           "buckling_k": _first(own["buckling_k"], given["buckling_k"])}
    if "buckling_k" not in defaults and np.isnan(own["buckling_k"]).all():
        out["buckling_k"] = None
    elif out["buckling_k"] is not None:
        out["buckling_k"] = np.where(np.isnan(out["buckling_k"]), 1.0, out["buckling_k"])
    return out


def _own(v: Checker, rod: dict, key: str) -> float:
    """The rod's own value of ``key``, NaN when it gives none."""
    if key not in rod:
        return math.nan
    return v.item_number(rod[key], f"rod {rod['id']!r}", key, positive=True)


def _second_moment(v: Checker, values: dict, A: np.ndarray, rod_ids: tuple,
                   place: str | None) -> np.ndarray:
    """``I`` (b,) from one place's ``I`` and ``radius`` (NaN: neither), ``A · radius²`` for the
    latter. ``place``: ``"defaults"``, or None for the rods' own keys. A rod given both there,
    or whose ``A · radius²`` is no positive finite number, is refused in one line."""
    I, r = values["I"], values["radius"]
    with np.errstate(over="ignore", under="ignore"):
        from_radius = A * r * r
    both = ~np.isnan(I) & ~np.isnan(r)
    bad = ~np.isnan(r) & ~((from_radius > 0) & np.isfinite(from_radius))
    for k in np.flatnonzero(both | bad)[:1].tolist():
        where, rod = (f"rod {rod_ids[k]!r}", "") if place is None else \
            (place, f"rod {rod_ids[k]!r}: ")
        if both[k]:
            v.fail(where, f"{rod}give I or radius, not both (I = A · radius²)")
        v.fail(where, f"{rod}I = A · radius² = {from_radius[k]:g} (A {A[k]:g}, radius "
               f"{r[k]:g}) is not a positive finite number")
    return np.where(np.isnan(I), from_radius, I)


def _first(own: np.ndarray, default: np.ndarray) -> np.ndarray | None:
    """The rod's own value where it gives one, else the default's; None when neither has any."""
    out = np.where(np.isnan(own), default, own)
    return None if np.isnan(out).all() else out
