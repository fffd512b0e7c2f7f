"""A model straight from arrays: generated models, no file (:func:`model_from_arrays`)."""

from __future__ import annotations

import numpy as np

from ..errors import ModelError
from ..validation import Checker, check_rod_lengths
from .types import ROD_KINDS, LoadCase, Model, NumberedIds
from .units import SI


def model_from_arrays(coords, rod_nodes, E, A, *, fixed=None, loads=None, kind=None,
                      component=None, stiffness=1.0, density=0.0, alpha=None, fy=None,
                      I=None, radius=None, buckling_k=None, node_ids=None,
                      rod_ids=None, name="generated", source=None, units=SI) -> Model:
    """Build a validated :class:`Model` straight from arrays (generated models, no file).

    ``coords`` (n, dim); ``rod_nodes`` (b, 2) node indices; ``E``, ``A``, ``stiffness``,
    ``density`` scalars or (b,); ``fixed`` (n, dim) bool; ``loads`` ``{name: forces (n, dim)}``;
    ``kind``/``component`` sequences of length b; ``alpha``: thermal expansion (1/K), a scalar
    or (b,), None for none; ``units`` a :class:`~vgtcore.model.units.Units` (SI by default).
    The member data of the sign-off checks (:mod:`vgtcore.model.members`), each a scalar or
    (b,), finite and positive, None for none: ``fy`` (force/length²), ``I`` (length⁴) or
    ``radius`` (length, ``I = A · radius²``; not both) and ``buckling_k`` (K, 1 when None).
    Validation is vectorized over all rods and
    skips what holds by construction: generated ids (made only when first read) and kinds; a
    scalar property is checked once.
    """
    source = source or name
    v = Checker(source, ModelError)
    coords = np.array(coords, dtype=float)
    if coords.ndim != 2 or coords.shape[1] not in (2, 3):
        v.fail("", f"coordinates must be an (n, 2) or (n, 3) array, got shape {coords.shape}")
    if not np.isfinite(coords).all():
        bad = int(np.flatnonzero(~np.isfinite(coords).all(1))[0])
        v.fail(f"node #{bad}", "coordinates not finite")
    n, dim = coords.shape
    rod_nodes = np.array(rod_nodes, dtype=np.intp).reshape(-1, 2)
    b = len(rod_nodes)
    if b == 0 or rod_nodes.min() < 0 or rod_nodes.max() >= n:
        v.fail("rods", "end node indices must lie in 0..n_nodes-1")
    node_ids = _given_ids(node_ids, "n", n)
    rod_ids = _given_ids(rod_ids, "r", b)
    if rod_ids is None or node_ids is None:
        v.fail("", "duplicate node or rod ids")
    ends = np.take(coords, rod_nodes.T, axis=0)                  # (2, b, dim)
    check_rod_lengths(v, rod_ids, ends[0], ends[1])
    per_rod = {key: _per_rod(v, key, value, b, rod_ids)
               for key, value in (("E", E), ("A", A), ("stiffness", stiffness),
                                  ("density", density))}
    if kind is None:
        kind = ("rod",) * b
    else:
        kind = tuple(kind)
        bad = [k for k in kind if k not in ROD_KINDS]
        if bad:
            v.fail("", f"unknown kind {bad[0]!r} (use one of {', '.join(ROD_KINDS)})")
    component = tuple(component) if component is not None else (None,) * b
    fixed = np.zeros((n, dim), dtype=bool) if fixed is None else np.array(fixed, dtype=bool)
    cases = tuple(LoadCase(lname, np.array(F, dtype=float).reshape(n, dim))
                  for lname, F in (loads or {}).items())
    nan = np.full(b, np.nan)
    if alpha is not None:
        alpha = np.broadcast_to(np.asarray(alpha, dtype=float), (b,)).copy()
        if not np.isfinite(alpha).all():
            v.fail(f"rod {rod_ids[int(np.argmax(~np.isfinite(alpha)))]!r}", "alpha must be finite")
    members = _members(v, per_rod["A"], rod_ids, fy=fy, I=I, radius=radius,
                       buckling_k=buckling_k)
    return Model(name=name, dim=dim, node_ids=node_ids, coords=coords, rod_ids=rod_ids,
                 rod_nodes=rod_nodes, E=per_rod["E"], A=per_rod["A"], kind=kind,
                 stiffness=per_rod["stiffness"], component=component,
                 density=per_rod["density"], min_length=nan, max_length=nan.copy(),
                 fixed=fixed, loads=cases, source=source, alpha=alpha, units=units,
                 **members)


def _given_ids(ids, prefix: str, count: int):
    """The given ids as a tuple, or ``None`` when they are not ``count`` distinct ids; when not
    given, ``prefix0, prefix1, ...`` (made on first read)."""
    if ids is None:
        return NumberedIds(prefix, count)
    ids = tuple(ids)
    return ids if len(set(ids)) == count else None


def _per_rod(v: Checker, key: str, value, b: int, rod_ids) -> np.ndarray:
    """A per-rod property (a scalar or b values) as a new (b,) array, checked positive (density:
    not negative); a scalar is checked once."""
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        x = float(arr)
        bad = not (x >= 0 if key == "density" else x > 0)
        arr = np.empty(b)
        arr.fill(x)
        first = 0
    else:
        arr = np.broadcast_to(arr, (b,)).copy()
        wrong = ~(arr >= 0) if key == "density" else ~(arr > 0)
        bad, first = wrong.any(), int(np.argmax(wrong))
    if bad:
        rule = "must not be negative" if key == "density" else "must be positive"
        v.fail(f"rod {rod_ids[first]!r}", f"{key} {rule}")
    return arr


def _members(v: Checker, A: np.ndarray, rod_ids, **given) -> dict:
    """``{"fy", "I", "buckling_k"}`` of the member keys given (scalars or (b,), None: not
    given), each finite and positive; ``radius`` becomes ``I = A · radius²``."""
    b = A.size
    out = {}
    for key, value in given.items():
        if value is None:
            out[key] = None
            continue
        arr = np.broadcast_to(np.asarray(value, dtype=float), (b,)).copy()
        wrong = ~(np.isfinite(arr) & (arr > 0))
        if wrong.any():
            v.fail(f"rod {rod_ids[int(np.argmax(wrong))]!r}", f"{key} must be finite and positive")
        out[key] = arr
    radius = out.pop("radius")
    if radius is not None:
        if out["I"] is not None:
            v.fail("", "give I or radius, not both (I = A · radius²)")
        with np.errstate(over="ignore", under="ignore"):
            out["I"] = A * radius * radius
        wrong = ~(np.isfinite(out["I"]) & (out["I"] > 0))
        if wrong.any():
            v.fail(f"rod {rod_ids[int(np.argmax(wrong))]!r}", "I = A · radius² is not a "
                   "positive finite number")
    return out
