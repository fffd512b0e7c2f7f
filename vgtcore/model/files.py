"""Model files: reading (:func:`load_model`, :func:`model_from_dict`) and writing
(:func:`model_to_dict`) the TOML / JSON form of a :class:`~vgtcore.model.types.Model`.

A file holds (TOML shown; JSON takes the same keys)::

    name = "warren-8"
    dim = 2
    [defaults]            # E, A, density, stiffness, max_force, max_stroke for rods
                          # that give none
    [nodes]               # id = [x, y(, z)]
    [[rods]]              # id, nodes, E, A, kind, stiffness, component, density,
                          # min_length, max_length, max_force, max_stroke
    [supports]            # node = ["x", "y"]
    [[loads]]             # name, forces = {node = [..]}, gravity = [..] (self-weight)
    [[precision_points]]  # node, dofs, weight

Every fault is reported as a :class:`~vgtcore.errors.ModelError` whose message is one line
naming the file, the item and what is wrong (:class:`~vgtcore.validation.Checker`).
"""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path

import numpy as np

from ..errors import ModelError
from ..validation import Checker, read_text
from .types import DIRECTIONS, ROD_KINDS, LoadCase, Model, PrecisionPoint

_TOP_KEYS = {"name", "dim", "description", "defaults", "nodes", "rods", "supports", "loads",
             "precision_points"}
_DEFAULT_KEYS = {"E", "A", "density", "stiffness", "max_force", "max_stroke"}
_ROD_KEYS = {"id", "nodes", "E", "A", "kind", "stiffness", "component", "density",
             "min_length", "max_length", "max_force", "max_stroke"}
#: per-rod numbers that may be absent (NaN: no bound, no limit)
_OPTIONAL = {"min_length", "max_length", "max_force", "max_stroke"}
_LOAD_KEYS = {"name", "forces", "gravity"}
_POINT_KEYS = {"node", "dofs", "weight"}


def load_model(path) -> Model:
    """Read a model from a ``.toml`` or ``.json`` file and validate it."""
    path = Path(path)
    text = read_text(path, "model file", ModelError)
    try:
        if path.suffix.lower() == ".json":
            data = json.loads(text, object_pairs_hook=_unique_keys)
        else:
            data = tomllib.loads(text)
    except (tomllib.TOMLDecodeError, json.JSONDecodeError, _DuplicateKey) as exc:
        raise ModelError(f"{path}: not valid {path.suffix.lstrip('.').upper() or 'TOML'}: "
                         f"{exc}") from None
    return model_from_dict(data, source=str(path))


class _DuplicateKey(ValueError):
    """A JSON object repeats a key (TOML refuses this itself; json keeps the last silently)."""


def _unique_keys(pairs: list) -> dict:
    """``object_pairs_hook`` for :func:`json.loads` that refuses repeated keys."""
    out = {}
    for key, value in pairs:
        if key in out:
            raise _DuplicateKey(f"duplicate key {key!r}")
        out[key] = value
    return out


def model_from_dict(data: dict, source: str = "<model>") -> Model:
    """Build a validated :class:`Model` from the parsed contents of a model file."""
    v = Checker(source, ModelError)
    if not isinstance(data, dict):
        v.fail("", "the file must hold a table of keys")
    v.item_keys(data, _TOP_KEYS, "top level")
    dim = data.get("dim")
    if not isinstance(dim, int) or isinstance(dim, bool) or dim not in (2, 3):
        v.fail("", f"dim must be 2 or 3, got {dim!r}")
    name = data.get("name", Path(source).stem)
    if not isinstance(name, str):
        v.fail("", "name must be a string")
    defaults = v.item_table(data.get("defaults", {}), "defaults")
    v.item_keys(defaults, _DEFAULT_KEYS, "defaults")
    nodes = v.item_table(data.get("nodes"), "nodes")
    if not nodes:
        v.fail("nodes", "the model has no nodes")
    node_ids = tuple(nodes)
    coords = np.array([v.vector(nodes[n], dim, f"node {n!r}") for n in node_ids], dtype=float)
    index = {n: i for i, n in enumerate(node_ids)}
    rod_ids, rod_nodes, kinds, comps, cols = _rods(v, data.get("rods", []), defaults, index,
                                                   coords)
    fixed = _supports(v, data.get("supports", {}), index, dim)
    loads = _loads(v, data.get("loads", []), index, dim, cols["density"])
    points = _precision_points(v, data.get("precision_points", []), index, dim)
    description = data.get("description", "")
    if not isinstance(description, str):
        v.fail("", "description must be a string")
    return Model(
        name=name, dim=dim, node_ids=node_ids, coords=coords, rod_ids=rod_ids,
        rod_nodes=rod_nodes, E=cols["E"], A=cols["A"], kind=kinds,
        stiffness=cols["stiffness"], component=comps, density=cols["density"],
        min_length=cols["min_length"], max_length=cols["max_length"], fixed=fixed,
        loads=loads, precision_points=points, source=source, description=description,
        max_force=cols["max_force"], max_stroke=cols["max_stroke"],
    )


#: per-rod numbers: (key, default when neither the rod nor [defaults] gives it, positive)
_ROD_NUMBERS = (("E", None, True), ("A", None, True), ("stiffness", 1.0, True),
                ("density", 0.0, False), ("min_length", math.nan, True),
                ("max_length", math.nan, True), ("max_force", math.nan, True),
                ("max_stroke", math.nan, True))


def _rods(v: Checker, rods, defaults: dict, index: dict, coords: np.ndarray):
    """(ids, end nodes (b, 2), kinds, components, {key: (b,) array of _ROD_NUMBERS}) of the
    ``[[rods]]`` list, each rod checked, then their lengths and length bounds."""
    if not isinstance(rods, list) or not rods:
        v.fail("rods", "the model needs a list of rods")
    rod_ids, ends, kinds, comps = [], [], [], []
    cols = {key: [] for key, _, _ in _ROD_NUMBERS}
    for k, rod in enumerate(rods):
        rid, pair, kind, comp, values = _rod(v, k, rod, defaults, index, rod_ids)
        for key in cols:
            cols[key].append(values[key])
        rod_ids.append(rid)
        ends.append((index[pair[0]], index[pair[1]]))
        kinds.append(kind)
        comps.append(comp)
    rod_nodes = np.array(ends, dtype=np.intp)
    lengths = np.linalg.norm(coords[rod_nodes[:, 1]] - coords[rod_nodes[:, 0]], axis=1)
    scale = max(float(np.ptp(coords, axis=0).max()), 1.0)
    for rid, length in zip(rod_ids, lengths):
        if not length > 1e-12 * scale:
            v.fail(f"rod {rid!r}", "zero length (its two nodes coincide)")
    cols = {key: np.array(values) for key, values in cols.items()}
    bad = np.flatnonzero(cols["min_length"] > cols["max_length"])
    if bad.size:
        v.fail(f"rod {rod_ids[bad[0]]!r}", "min_length is larger than max_length")
    return tuple(rod_ids), rod_nodes, tuple(kinds), tuple(comps), cols


def _rod(v: Checker, k: int, rod, defaults: dict, index: dict, seen: list):
    """(id, node pair, kind, component, {key: number}) of rod ``k`` of the list, checked
    (``seen``: the ids before it)."""
    where = f"rod #{k + 1}"
    rod = v.item_table(rod, where)
    rid = rod.get("id")
    if not isinstance(rid, str) or not rid:
        v.fail(where, "id must be a non-empty string")
    where = f"rod {rid!r}"
    v.item_keys(rod, _ROD_KEYS, where)
    if rid in seen:
        v.fail(where, "duplicate rod id")
    pair = rod.get("nodes")
    if not isinstance(pair, list) or len(pair) != 2:
        v.fail(where, "nodes must be a list of two node ids")
    for n in pair:
        if not isinstance(n, str) or n not in index:
            v.fail(where, f"unknown node {n!r}")
    if pair[0] == pair[1]:
        v.fail(where, f"both ends are node {pair[0]!r}")
    kind = rod.get("kind", "rod")
    if kind not in ROD_KINDS:
        v.fail(where, f"unknown kind {kind!r} (use one of {', '.join(ROD_KINDS)})")
    comp = rod.get("component")
    if comp is not None and not isinstance(comp, str):
        v.fail(where, "component must be a string")
    values = {}
    for key, default, positive in _ROD_NUMBERS:
        fallback = defaults.get(key, default) if key in _DEFAULT_KEYS else default
        value = rod.get(key, fallback)
        if value is None:
            v.fail(where, f"{key} is missing and [defaults] gives none")
        values[key] = v.item_number(value, where, key, positive=positive,
                                    nonnegative=key == "density",
                                    allow_nan=key in _OPTIONAL and key not in rod)
    return rid, pair, kind, comp, values


def _supports(v: Checker, supports, index: dict, dim: int) -> np.ndarray:
    """``fixed`` (n_nodes, dim) from the ``[supports]`` table."""
    fixed = np.zeros((len(index), dim), dtype=bool)
    supports = v.item_table(supports, "supports")
    for n, dirs in supports.items():
        if n not in index:
            v.fail("supports", f"unknown node {n!r}")
        for d in v.directions(dirs, DIRECTIONS[:dim], f"supports of node {n!r}"):
            fixed[index[n], d] = True
    return fixed


def _loads(v: Checker, loads_in, index: dict, dim: int, density: np.ndarray) -> tuple:
    """The :class:`LoadCase` s of the ``[[loads]]`` list (gravity needs a rod with mass)."""
    if not isinstance(loads_in, list):
        v.fail("loads", "must be a list of load cases")
    loads = []
    for k, case in enumerate(loads_in):
        case = v.item_table(case, f"load case #{k + 1}")
        lname = case.get("name")
        if not isinstance(lname, str) or not lname:
            v.fail(f"load case #{k + 1}", "name must be a non-empty string")
        where = f"load case {lname!r}"
        v.item_keys(case, _LOAD_KEYS, where)
        if any(c.name == lname for c in loads):
            v.fail(where, "duplicate load case name")
        F = np.zeros((len(index), dim))
        forces = v.item_table(case.get("forces", {}), f"{where}: forces")
        for n, vec in forces.items():
            if n not in index:
                v.fail(where, f"unknown node {n!r}")
            F[index[n]] += v.vector(vec, dim, f"{where}: force at node {n!r}")
        gravity = case.get("gravity")
        if gravity is not None:
            gravity = np.array(v.vector(gravity, dim, f"{where}: gravity"), dtype=float)
            if not np.any(density > 0):
                v.fail(where, "gravity needs a positive density on the rods")
        elif not np.any(F):
            v.fail(where, "applies no load (give nonzero forces, gravity or both)")
        loads.append(LoadCase(lname, F, gravity))
    return tuple(loads)


def _precision_points(v: Checker, points_in, index: dict, dim: int) -> tuple:
    """The :class:`PrecisionPoint` s of the ``[[precision_points]]`` list."""
    if not isinstance(points_in, list):
        v.fail("precision_points", "must be a list")
    points = []
    for k, p in enumerate(points_in):
        where = f"precision point #{k + 1}"
        p = v.item_table(p, where)
        v.item_keys(p, _POINT_KEYS, where)
        n = p.get("node")
        if not isinstance(n, str) or n not in index:
            v.fail(where, f"unknown node {n!r}")
        letters = DIRECTIONS[:dim]
        dofs = tuple(v.directions(p.get("dofs", list(letters)), letters, where))
        weight = v.item_number(p.get("weight", 1.0), where, "weight", positive=True)
        points.append(PrecisionPoint(index[n], dofs, weight))
    return tuple(points)


def model_to_dict(model: Model) -> dict:
    """The file form of a model (inverse of :func:`model_from_dict`), for writing."""
    nan_free = lambda x: None if math.isnan(x) else float(x)  # noqa: E731
    rods = []
    for i, rid in enumerate(model.rod_ids):
        rod = {"id": rid, "nodes": [model.node_ids[j] for j in model.rod_nodes[i]],
               "E": float(model.E[i]), "A": float(model.A[i]), "kind": model.kind[i],
               "stiffness": float(model.stiffness[i])}
        if model.component[i] is not None:
            rod["component"] = model.component[i]
        if model.density[i] > 0:
            rod["density"] = float(model.density[i])
        for key in ("min_length", "max_length", "max_force", "max_stroke"):
            values = getattr(model, key)
            value = None if values is None else nan_free(values[i])
            if value is not None:
                rod[key] = value
        rods.append(rod)
    supports = {n: [DIRECTIONS[d] for d in np.flatnonzero(model.fixed[i])]
                for i, n in enumerate(model.node_ids) if model.fixed[i].any()}
    loads = []
    for case in model.loads:
        entry = {"name": case.name,
                 "forces": {model.node_ids[i]: case.forces[i].tolist()
                            for i in np.flatnonzero(np.any(case.forces != 0, axis=1))}}
        if case.gravity is not None:
            entry["gravity"] = case.gravity.tolist()
        loads.append(entry)
    points = [{"node": model.node_ids[p.node], "dofs": [DIRECTIONS[d] for d in p.dofs],
               "weight": p.weight} for p in model.precision_points]
    out = {"name": model.name, "dim": model.dim}
    if model.description:
        out["description"] = model.description
    out.update(nodes=model.node_dict(model.coords), rods=rods, supports=supports,
               loads=loads, precision_points=points)
    return out
