"""Model files: reading (:func:`load_model`, :func:`model_from_dict`) and writing
(:func:`model_to_dict`, :func:`write_model`) the TOML / JSON form of a
:class:`~vgtcore.model.types.Model`. Every key, with its type, unit and default, is in
``docs/model-format.md``; the JSON Schema of the form is ``vgtcore/schemas/model.schema.json``
(:func:`model_schema`).

A file holds (TOML shown; JSON takes the same keys)::

    name = "warren-8"
    dim = 2
    [defaults]            # E, A, density, stiffness, max_force, max_stroke for rods
                          # that give none; fy, I or radius, buckling_k (also per rod
                          # or group: {rod or group: value, default: value})
    [nodes]               # id = [x, y(, z)]
    [[rods]]              # id, nodes, E, A, kind, stiffness, component, density,
                          # min_length, max_length, max_force, max_stroke,
                          # fy, I or radius, buckling_k
    [supports]            # node = ["x", "y"]
    [groups]              # name = [rod ids or earlier groups]
    [[loads]]             # name, forces = {node = [..]}, gravity = [..] (self-weight),
                          # temperature = {rod or group: ΔT}, length_errors = {rod or group: ΔL};
                          # or kind = "random", length_sigma = .., temperature_sigma = ..
    [[precision_points]]  # node, dofs, weight
    units = { length = "m", force = "N" }   # optional; the default (SI)

Every fault is reported as a :class:`~vgtcore.errors.ModelError` whose message is one line
naming the file, the item and what is wrong (:class:`~vgtcore.validation.Checker`).
"""

from __future__ import annotations

import json
import math
import tomllib
from importlib import resources
from pathlib import Path

import numpy as np
import tomli_w

from ..errors import ModelError
from ..validation import Checker, brief, check_rod_lengths, read_text
from .members import MEMBER_KEYS, read_members
from .rod_values import read_groups, read_rod_values, write_rod_values
from .types import DIRECTIONS, LOAD_KINDS, ROD_KINDS, LoadCase, Model, PrecisionPoint
from .units import SI, UNIT_KEYS, UNIT_NAME, Units

#: the keys of a model file (``$schema``: where an editor finds the JSON Schema; ignored)
_TOP_KEYS = {"$schema", "name", "dim", "description", "defaults", "nodes", "rods", "supports",
             "loads", "precision_points", "units", "groups"}
_DEFAULT_KEYS = {"E", "A", "density", "stiffness", "alpha", "max_force", "max_stroke",
                 *MEMBER_KEYS}
_ROD_KEYS = {"id", "nodes", "E", "A", "kind", "stiffness", "component", "density",
             "min_length", "max_length", "alpha", "max_force", "max_stroke", *MEMBER_KEYS}
#: per-rod numbers that may be absent (NaN: no bound, no limit, not given)
_OPTIONAL = {"min_length", "max_length", "max_force", "max_stroke", "alpha"}
_LOAD_KEYS = {"name", "kind", "forces", "gravity", "temperature", "length_errors"}
_RANDOM_KEYS = {"name", "kind", "length_sigma", "temperature_sigma"}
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
    except RecursionError:
        raise ModelError(f"{path}: values nested too deeply to read (no model nests more "
                         f"than a few levels)") from None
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
        v.fail("", f"dim must be 2 or 3, got {brief(dim)}")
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
    groups = read_groups(v, data.get("groups", {}), rod_ids)
    members = read_members(v, data["rods"], defaults, rod_ids, groups, cols["A"])
    rods = _RodTables(rod_ids, groups, cols["alpha"])
    loads = _loads(v, data.get("loads", []), index, dim, cols["density"], rods)
    points = _precision_points(v, data.get("precision_points", []), index, fixed)
    description = data.get("description", "")
    if not isinstance(description, str):
        v.fail("", "description must be a string")
    units = _units(v, data.get("units", {}))
    return Model(
        name=name, dim=dim, node_ids=node_ids, coords=coords, rod_ids=rod_ids,
        rod_nodes=rod_nodes, E=cols["E"], A=cols["A"], kind=kinds,
        stiffness=cols["stiffness"], component=comps, density=cols["density"],
        min_length=cols["min_length"], max_length=cols["max_length"], fixed=fixed,
        loads=loads, precision_points=points, source=source, description=description,
        units=units, alpha=cols["alpha"], groups=groups,
        max_force=cols["max_force"], max_stroke=cols["max_stroke"], **members,
    )


def _units(v: Checker, table) -> Units:
    """The model's :class:`~vgtcore.model.units.Units` from its ``units`` table (SI when
    absent; a missing key keeps its SI default)."""
    table = v.item_table(table, "units")
    v.item_keys(table, set(UNIT_KEYS), "units")
    names = {}
    for key in UNIT_KEYS:
        name = table.get(key, getattr(SI, key))
        if not isinstance(name, str) or not UNIT_NAME.fullmatch(name):
            v.fail("units", f"{key} must be a unit name (letters and digits, starting with a "
                            f"letter, e.g. {getattr(SI, key)!r}), got {name!r}")
        names[key] = name
    return Units(**names)


#: per-rod numbers: (key, default when neither the rod nor [defaults] gives it, positive)
_ROD_NUMBERS = (("E", None, True), ("A", None, True), ("stiffness", 1.0, True),
                ("density", 0.0, False), ("min_length", math.nan, True),
                ("max_length", math.nan, True), ("alpha", math.nan, False),
                ("max_force", math.nan, True), ("max_stroke", math.nan, True))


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
    check_rod_lengths(v, rod_ids, coords[rod_nodes[:, 0]], coords[rod_nodes[:, 1]])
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
            v.fail(where, f"unknown node {brief(n)}")
    if pair[0] == pair[1]:
        v.fail(where, f"both ends are node {pair[0]!r}")
    kind = rod.get("kind", "rod")
    if kind not in ROD_KINDS:
        v.fail(where, f"unknown kind {brief(kind)} (use one of {', '.join(ROD_KINDS)})")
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


class _RodTables:
    """What the per-rod tables of the load cases are read against: rod ids, groups, alpha."""

    def __init__(self, rod_ids: tuple, groups: dict, alpha: np.ndarray):
        self.rod_ids, self.groups, self.alpha = rod_ids, groups, alpha

    def read(self, v: Checker, case: dict, key: str, where: str, nonnegative: bool = False):
        """The table ``key`` of a load case as (b,) values, None when the case has none."""
        if key not in case:
            return None
        values = read_rod_values(v, case[key], where, key, self.rod_ids, self.groups,
                                 nonnegative)
        if key.startswith("temperature"):
            missing = np.flatnonzero((values != 0) & np.isnan(self.alpha))
            if missing.size:
                v.fail(where, f"{key}: rod {self.rod_ids[missing[0]]!r} has no alpha (give "
                       f"alpha in [defaults] or on the rod)")
        return values


def _loads(v: Checker, loads_in, index: dict, dim: int, density: np.ndarray,
           rods: _RodTables) -> tuple:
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
        if any(c.name == lname for c in loads):
            v.fail(where, "duplicate load case name")
        kind = case.get("kind", "fixed")
        if kind not in LOAD_KINDS:
            v.fail(where, f"unknown kind {kind!r} (use one of {', '.join(LOAD_KINDS)})")
        if kind == "random":
            loads.append(_random_case(v, case, where, len(index), dim, rods))
        else:
            loads.append(_fixed_case(v, case, where, index, dim, density, rods))
    return tuple(loads)


def _fixed_case(v: Checker, case: dict, where: str, index: dict, dim: int,
                density: np.ndarray, rods: _RodTables) -> LoadCase:
    """One load: forces, self-weight, temperatures, length errors, in any mix."""
    v.item_keys(case, _LOAD_KEYS, where)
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
    temperature = rods.read(v, case, "temperature", where)
    errors = rods.read(v, case, "length_errors", where)
    strains = any(x is not None and np.any(x) for x in (temperature, errors))
    if gravity is None and not np.any(F) and not strains:
        v.fail(where, "applies no load (give nonzero forces, gravity or both, temperature "
                      "or length_errors)")
    return LoadCase(case["name"], F, gravity, temperature, errors)


def _random_case(v: Checker, case: dict, where: str, n_nodes: int, dim: int,
                 rods: _RodTables) -> LoadCase:
    """Independent zero-mean rod errors: ``length_sigma`` (m), ``temperature_sigma`` (K)."""
    v.item_keys(case, _RANDOM_KEYS, where)
    sigma_l = rods.read(v, case, "length_sigma", where, nonnegative=True)
    sigma_t = rods.read(v, case, "temperature_sigma", where, nonnegative=True)
    if not any(x is not None and np.any(x) for x in (sigma_l, sigma_t)):
        v.fail(where, "a random case needs a positive length_sigma or temperature_sigma")
    return LoadCase(case["name"], np.zeros((n_nodes, dim)), kind="random",
                    length_sigma=sigma_l, temperature_sigma=sigma_t)


def _precision_points(v: Checker, points_in, index: dict, fixed: np.ndarray) -> tuple:
    """The :class:`PrecisionPoint` s of the ``[[precision_points]]`` list; a point that is
    supported in every direction it names cannot move, so there is nothing to correct."""
    dim = fixed.shape[1]
    if not isinstance(points_in, list):
        v.fail("precision_points", "must be a list")
    points = []
    for k, p in enumerate(points_in):
        where = f"precision point #{k + 1}"
        p = v.item_table(p, where)
        v.item_keys(p, _POINT_KEYS, where)
        n = p.get("node")
        if not isinstance(n, str) or n not in index:
            v.fail(where, f"unknown node {brief(n)}")
        letters = DIRECTIONS[:dim]
        dofs = tuple(v.directions(p.get("dofs", list(letters)), letters, where))
        weight = v.item_number(p.get("weight", 1.0), where, "weight", positive=True)
        if fixed[index[n], list(dofs)].all():
            v.fail(where, f"node {n!r} is supported in every direction it names "
                   f"({', '.join(DIRECTIONS[d] for d in dofs)}): it cannot move")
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
        for key in ("min_length", "max_length", "max_force", "max_stroke", "fy", "I",
                    "buckling_k"):
            values = getattr(model, key)
            value = None if values is None else nan_free(values[i])
            if value is not None:
                rod[key] = value
        if model.alpha is not None and not math.isnan(model.alpha[i]):
            rod["alpha"] = float(model.alpha[i])
        rods.append(rod)
    supports = {n: [DIRECTIONS[d] for d in np.flatnonzero(model.fixed[i])]
                for i, n in enumerate(model.node_ids) if model.fixed[i].any()}
    loads = [_case_dict(model, case) for case in model.loads]
    points = [{"node": model.node_ids[p.node], "dofs": [DIRECTIONS[d] for d in p.dofs],
               "weight": p.weight} for p in model.precision_points]
    out = {"name": model.name, "dim": model.dim}
    if model.description:
        out["description"] = model.description
    if not model.units.is_si:
        out["units"] = model.units.as_dict()
    out.update(nodes=model.node_dict(model.coords), rods=rods, supports=supports,
               loads=loads, precision_points=points)
    if model.groups:
        out["groups"] = {g: [model.rod_ids[i] for i in r] for g, r in model.groups.items()}
    return out


def write_model(model: Model, path) -> Path:
    """Write ``model`` to ``path`` in its file form (:func:`model_to_dict`): JSON for a
    ``.json`` suffix, TOML otherwise. Reading the file back gives the same model."""
    path = Path(path)
    data = model_to_dict(model)
    if path.suffix.lower() == ".json":
        text = json.dumps(data, indent=2, allow_nan=False) + "\n"
    else:
        text = tomli_w.dumps(data)
    try:
        path.write_text(text, encoding="utf-8")
    except OSError as exc:
        raise ModelError(f"{path}: cannot write model file ({exc.strerror})") from None
    return path


def model_schema() -> dict:
    """The JSON Schema of model files (``vgtcore/schemas/model.schema.json``)."""
    text = resources.files("vgtcore").joinpath("schemas/model.schema.json").read_text("utf-8")
    return json.loads(text)
def _case_dict(model: Model, case: LoadCase) -> dict:
    """The file form of one load case."""
    entry = {"name": case.name}
    if case.random:
        entry["kind"] = "random"
    else:
        entry["forces"] = {model.node_ids[i]: case.forces[i].tolist()
                           for i in np.flatnonzero(np.any(case.forces != 0, axis=1))}
    if case.gravity is not None:
        entry["gravity"] = case.gravity.tolist()
    for key in ("temperature", "length_errors", "length_sigma", "temperature_sigma"):
        values = getattr(case, key)
        if values is not None and np.any(values):
            entry[key] = write_rod_values(values, model.rod_ids)
    return entry
