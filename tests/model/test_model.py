"""Model files (TOML and JSON): loading, defaults, validation messages, self-weight, round trip."""

import copy
import json
import math
import pickle
import re

import numpy as np
import pytest

from vgtcore import ModelError, load_model, model_from_arrays, model_from_dict, model_to_dict

G = 9.81

# -- a tiny TOML writer (inline tables only; stdlib has a reader but no writer) ------------

def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_toml_key(k)} = {_toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(type(v))


def _toml_key(k: str) -> str:
    return k if re.fullmatch(r"[A-Za-z0-9_-]+", k) else json.dumps(k)


def to_toml(data: dict) -> str:
    return "".join(f"{_toml_key(k)} = {_toml_value(v)}\n" for k, v in data.items())


def write(tmp_path, data: dict, fmt: str, stem: str = "model"):
    path = tmp_path / f"{stem}.{fmt}"
    path.write_text(to_toml(data) if fmt == "toml" else json.dumps(data), encoding="utf-8")
    return path


# -- a complete model, written idiomatically in TOML and as the equivalent JSON -------------

FULL_TOML = """
name = "bracket"
dim = 2
description = "a test model with every key"

[defaults]
E = 2.0e11
A = 1.0e-4
density = 7800.0

[nodes]
a = [0.0, 0.0]
b = [2.0, 0.0]
c = [1.0, 1.5]
d = [3.0, 1.5]

[[rods]]
id = "ab"
nodes = ["a", "b"]

[[rods]]
id = "ac"
nodes = ["a", "c"]
A = 2.0e-4
component = "left"

[[rods]]
id = "bc"
nodes = ["b", "c"]
kind = "actuator"
stiffness = 5.0
min_length = 1.0
max_length = 3.0
component = "left"

[[rods]]
id = "cd"
nodes = ["c", "d"]
E = 7.0e10
density = 2700.0

[[rods]]
id = "bd"
nodes = ["b", "d"]
kind = "spring"

[supports]
a = ["x", "y"]
b = ["y"]

[[loads]]
name = "tip"
forces = { d = [0.0, -1000.0], c = [250.0, 0.0] }

[[loads]]
name = "weight"
gravity = [0.0, -9.81]

[[loads]]
name = "both"
forces = { d = [10.0, 0.0] }
gravity = [0.0, -9.81]

[[precision_points]]
node = "d"

[[precision_points]]
node = "c"
dofs = ["y"]
weight = 2.5
"""

FULL = {
    "name": "bracket", "dim": 2, "description": "a test model with every key",
    "defaults": {"E": 2.0e11, "A": 1.0e-4, "density": 7800.0},
    "nodes": {"a": [0.0, 0.0], "b": [2.0, 0.0], "c": [1.0, 1.5], "d": [3.0, 1.5]},
    "rods": [
        {"id": "ab", "nodes": ["a", "b"]},
        {"id": "ac", "nodes": ["a", "c"], "A": 2.0e-4, "component": "left"},
        {"id": "bc", "nodes": ["b", "c"], "kind": "actuator", "stiffness": 5.0,
         "min_length": 1.0, "max_length": 3.0, "component": "left"},
        {"id": "cd", "nodes": ["c", "d"], "E": 7.0e10, "density": 2700.0},
        {"id": "bd", "nodes": ["b", "d"], "kind": "spring"},
    ],
    "supports": {"a": ["x", "y"], "b": ["y"]},
    "loads": [
        {"name": "tip", "forces": {"d": [0.0, -1000.0], "c": [250.0, 0.0]}},
        {"name": "weight", "gravity": [0.0, -9.81]},
        {"name": "both", "forces": {"d": [10.0, 0.0]}, "gravity": [0.0, -9.81]},
    ],
    "precision_points": [{"node": "d"}, {"node": "c", "dofs": ["y"], "weight": 2.5}],
}

ARRAYS = ("coords", "rod_nodes", "E", "A", "stiffness", "density", "min_length", "max_length",
          "fixed")
TUPLES = ("name", "dim", "node_ids", "rod_ids", "kind", "component", "description")


def assert_same_model(m1, m2):
    for key in ARRAYS:
        a, b = getattr(m1, key), getattr(m2, key)
        assert a.shape == b.shape and a.dtype.kind == b.dtype.kind, key
        np.testing.assert_array_equal(a, b, err_msg=key)   # NaN == NaN here
    for key in TUPLES:
        assert getattr(m1, key) == getattr(m2, key), key
    assert m1.load_names == m2.load_names
    for c1, c2 in zip(m1.loads, m2.loads):
        np.testing.assert_array_equal(c1.forces, c2.forces)
        assert (c1.gravity is None) == (c2.gravity is None)
        if c1.gravity is not None:
            np.testing.assert_array_equal(c1.gravity, c2.gravity)
        np.testing.assert_array_equal(m1.load_vector(c1.name), m2.load_vector(c2.name))
    assert m1.precision_points == m2.precision_points


def test_toml_and_json_load_to_identical_arrays(tmp_path):
    (tmp_path / "full.toml").write_text(FULL_TOML, encoding="utf-8")
    (tmp_path / "full.json").write_text(json.dumps(FULL, indent=1), encoding="utf-8")
    mt, mj = load_model(tmp_path / "full.toml"), load_model(tmp_path / "full.json")
    assert_same_model(mt, mj)
    assert mt.source == str(tmp_path / "full.toml") and mj.source == str(tmp_path / "full.json")


def test_values_and_documented_defaults(tmp_path):
    (tmp_path / "full.toml").write_text(FULL_TOML, encoding="utf-8")
    m = load_model(tmp_path / "full.toml")
    assert (m.dim, m.n_nodes, m.n_rods, m.n_dofs) == (2, 4, 5, 8)
    assert m.node_ids == ("a", "b", "c", "d") and m.rod_ids == ("ab", "ac", "bc", "cd", "bd")
    np.testing.assert_array_equal(m.coords, [[0, 0], [2, 0], [1, 1.5], [3, 1.5]])
    np.testing.assert_array_equal(m.rod_nodes, [[0, 1], [0, 2], [1, 2], [2, 3], [1, 3]])
    # kind "rod" and stiffness 1 unless given; E, A, density from [defaults] unless given
    assert m.kind == ("rod", "rod", "actuator", "rod", "spring")
    np.testing.assert_array_equal(m.stiffness, [1, 1, 5, 1, 1])
    np.testing.assert_array_equal(m.E, [2e11, 2e11, 2e11, 7e10, 2e11])
    np.testing.assert_array_equal(m.A, [1e-4, 2e-4, 1e-4, 1e-4, 1e-4])
    np.testing.assert_array_equal(m.density, [7800, 7800, 7800, 2700, 7800])
    assert m.component == (None, "left", "left", None, None)
    assert list(m.components) == ["left"]
    np.testing.assert_array_equal(m.components["left"], [1, 2])
    # length bounds: NaN when absent
    absent = [0, 1, 3, 4]
    assert np.isnan(m.min_length[absent]).all() and np.isnan(m.max_length[absent]).all()
    assert (m.min_length[2], m.max_length[2]) == (1.0, 3.0)
    # supports and DOF numbering k*dim + d
    np.testing.assert_array_equal(m.fixed, [[True, True], [False, True], [False, False],
                                            [False, False]])
    np.testing.assert_array_equal(m.free_dofs, [2, 4, 5, 6, 7])
    # precision points: all dofs and weight 1 by default
    assert [(p.node, p.dofs, p.weight) for p in m.precision_points] == [(3, (0, 1), 1.0),
                                                                          (2, (1,), 2.5)]
    dofs, w = m.precision_dofs()
    np.testing.assert_array_equal(dofs, [6, 7, 5])
    np.testing.assert_array_equal(w, [1.0, 1.0, 2.5])
    # loads
    F = m.load_vector("tip").reshape(4, 2)
    np.testing.assert_array_equal(F, [[0, 0], [0, 0], [250, 0], [0, -1000]])
    assert m.load_case("weight").gravity.tolist() == [0.0, -9.81]


def test_defaults_without_a_defaults_table(tmp_path):
    data = {"dim": 3, "nodes": {"p": [0, 0, 0], "q": [0, 0, 2]},
            "rods": [{"id": "pq", "nodes": ["p", "q"], "E": 1, "A": 3}],
            "precision_points": [{"node": "q"}]}
    m = load_model(write(tmp_path, data, "toml", stem="tiny"))
    assert m.name == "tiny"                       # name defaults to the file's stem
    assert m.kind == ("rod",) and m.stiffness.tolist() == [1.0] and m.density.tolist() == [0.0]
    assert m.precision_points[0].dofs == (0, 1, 2) and m.precision_points[0].weight == 1.0
    assert not m.fixed.any() and m.loads == () and m.component == (None,)
    assert m.axial_stiffness.tolist() == [1.5]   # E A / L


# -- refused files: (mutation of FULL, words the one-line message must contain) -------------

def _set(path, value):
    def mutate(d):
        *keys, last = path
        for k in keys:
            d = d[k]
        d[last] = value
    return mutate


def _delete(path):
    def mutate(d):
        *keys, last = path
        for k in keys:
            d = d[k]
        del d[last]
    return mutate


def _append(path, value):
    def mutate(d):
        for k in path:
            d = d[k]
        d.append(value)
    return mutate


P = pytest.param
BAD = [
    P(_set(("rods", 0, "nodes"), ["a", "zz"]), ["rod 'ab'", "unknown node", "zz"],
      id="rod-unknown-node"),
    P(_set(("rods", 0, "nodes"), [["a"], "b"]), ["rod 'ab'", "unknown node"],
      id="rod-node-not-a-string"),
    P(_set(("supports", "zz"), ["x"]), ["supports", "unknown node", "zz"],
      id="support-unknown-node"),
    P(_set(("loads", 0, "forces", "zz"), [1.0, 0.0]), ["load case 'tip'", "unknown node", "zz"],
      id="load-unknown-node"),
    P(_set(("precision_points", 1, "node"), "zz"), ["precision point #2", "unknown node", "zz"],
      id="point-unknown-node"),
    P(_append(("rods",), {"id": "ac", "nodes": ["b", "c"]}), ["rod 'ac'", "duplicate"],
      id="duplicate-rod-id"),
    P(_append(("loads",), {"name": "tip", "forces": {"c": [1.0, 1.0]}}),
      ["load case 'tip'", "duplicate"], id="duplicate-load-name"),
    P(_set(("nodes", "c"), [1.0, 1.5, 0.0]), ["node 'c'", "needs 2 numbers", "got 3"],
      id="coords-too-long"),
    P(_set(("nodes", "c"), [1.0]), ["node 'c'", "needs 2 numbers", "got 1"],
      id="coords-too-short"),
    P(_set(("nodes", "c"), 1.0), ["node 'c'", "needs 2 numbers"], id="coords-not-a-list"),
    P(_set(("nodes", "c"), [1.0, math.nan]), ["node 'c'", "component 2", "finite", "nan"],
      id="coords-nan"),
    P(_set(("nodes", "c"), [math.inf, 1.0]), ["node 'c'", "component 1", "finite", "inf"],
      id="coords-inf"),
    P(_set(("nodes", "c"), [1.0, "1.5"]), ["node 'c'", "component 2", "must be a number"],
      id="coords-string"),
    P(_set(("nodes", "c"), [2.0, 0.0]), ["rod 'bc'", "zero length"], id="zero-length-rod"),
    P(_set(("rods", 0, "nodes"), ["a", "a"]), ["rod 'ab'", "both ends", "'a'"],
      id="rod-same-node-twice"),
    P(_set(("rods", 3, "E"), 0.0), ["rod 'cd'", "E", "positive"], id="E-zero"),
    P(_set(("rods", 3, "E"), -7.0e10), ["rod 'cd'", "E", "positive"], id="E-negative"),
    P(_set(("rods", 1, "A"), -1e-4), ["rod 'ac'", "A", "positive"], id="A-negative"),
    P(_set(("rods", 1, "A"), 10 ** 400), ["rod 'ac'", "A", "finite"], id="A-huge-int"),
    P(_set(("defaults", "A"), 0.0), ["rod 'ab'", "A", "positive"], id="defaults-A-zero"),
    P(_delete(("defaults", "E")), ["rod 'ab'", "E", "missing"], id="E-missing"),
    P(_set(("rods", 2, "stiffness"), 0.0), ["rod 'bc'", "stiffness", "positive"],
      id="stiffness-zero"),
    P(_set(("rods", 2, "stiffness"), -5.0), ["rod 'bc'", "stiffness", "positive"],
      id="stiffness-negative"),
    P(_set(("rods", 3, "density"), -1.0), ["rod 'cd'", "density", "negative"],
      id="density-negative"),
    P(_set(("rods", 2, "min_length"), 4.0), ["rod 'bc'", "min_length", "max_length"],
      id="min-above-max-length"),
    P(_set(("rods", 2, "kind"), "cable"), ["rod 'bc'", "unknown kind", "cable"],
      id="unknown-kind"),
    P(_set(("supports", "b"), ["z"]), ["supports of node 'b'", "unknown dof letter", "'z'"],
      id="dof-z-in-2d"),
    P(_set(("supports", "b"), ["w"]), ["supports of node 'b'", "unknown dof letter", "'w'"],
      id="dof-w"),
    P(_set(("supports", "b"), ["xy"]), ["supports of node 'b'", "unknown dof letter", "'xy'"],
      id="dof-xy"),
    P(_set(("supports", "b"), [""]), ["supports of node 'b'", "unknown dof letter"],
      id="dof-empty"),
    P(_set(("supports", "b"), ["y", "y"]), ["supports of node 'b'", "twice"], id="dof-twice"),
    P(_set(("supports", "b"), "y"), ["supports of node 'b'", "list of direction letters"],
      id="dof-not-a-list"),
    P(_set(("precision_points", 1, "dofs"), ["w"]),
      ["precision point #2", "unknown dof letter", "'w'"], id="point-dof-w"),
    P(_set(("precision_points", 1, "weight"), 0.0), ["precision point #2", "weight", "positive"],
      id="point-weight-zero"),
    P(_set(("dim",), 4), ["dim", "2 or 3", "4"], id="dim-4"),
    P(_set(("dim",), 1), ["dim", "2 or 3", "1"], id="dim-1"),
    P(_set(("dim",), 2.0), ["dim", "2 or 3", "2.0"], id="dim-float"),
    P(_set(("dim",), True), ["dim", "2 or 3"], id="dim-bool"),
    P(_delete(("dim",)), ["dim", "2 or 3", "None"], id="dim-missing"),
    P(_set(("loads", 0, "forces", "d"), [0.0, -1000.0, 0.0]),
      ["load case 'tip'", "force at node 'd'", "needs 2 numbers", "got 3"], id="force-too-long"),
    P(_set(("loads", 1, "gravity"), [-9.81]), ["load case 'weight'", "gravity", "needs 2 numbers"],
      id="gravity-too-short"),
    P(_set(("loads", 0, "forces"), {"d": [0.0, 0.0]}), ["load case 'tip'", "no load"],
      id="load-all-zero"),
    P(_delete(("loads", 0, "forces")), ["load case 'tip'", "gravity or both"],
      id="load-without-forces"),
    P(_set(("loads", 0, "name"), ""), ["load case #1", "name"], id="load-without-name"),
    P(_set(("colour",), "red"), ["top level", "unknown key", "colour"], id="unknown-top-key"),
    P(_set(("defaults", "G"), 1.0), ["defaults", "unknown key", "'G'"],
      id="unknown-defaults-key"),
    P(_set(("rods", 4, "area"), 1.0), ["rod 'bd'", "unknown key", "area"], id="unknown-rod-key"),
    P(_set(("loads", 1, "force"), {}), ["load case 'weight'", "unknown key", "force"],
      id="unknown-load-key"),
    P(_set(("precision_points", 0, "dof"), ["x"]), ["precision point #1", "unknown key", "dof"],
      id="unknown-point-key"),
    P(_set(("nodes",), {}), ["nodes", "no nodes"], id="no-nodes"),
    P(_set(("rods",), []), ["rods"], id="no-rods"),
]


@pytest.mark.parametrize("fmt", ["toml", "json"])
@pytest.mark.parametrize("mutate, words", BAD)
def test_invalid_model_is_refused_with_one_line_message(tmp_path, fmt, mutate, words):
    data = copy.deepcopy(FULL)
    load_model(write(tmp_path, data, fmt))       # the unmutated model is valid
    mutate(data)
    path = write(tmp_path, data, fmt, stem="bad")
    with pytest.raises(ModelError) as info:
        load_model(path)
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(f"{path}: ")
    for w in words:
        assert w.lower() in message.lower(), (w, message)


def test_gravity_without_density_is_refused(tmp_path):
    data = copy.deepcopy(FULL)
    data["defaults"]["density"] = 0.0
    data["rods"][3]["density"] = 0.0
    with pytest.raises(ModelError, match="load case 'weight': gravity needs a positive density"):
        load_model(write(tmp_path, data, "json"))


@pytest.mark.parametrize("name, text, words", [
    ("broken.toml", 'dim = = 2\n', ["not valid TOML"]),
    ("dupkey.toml", 'dim = 2\ndim = 3\n', ["not valid TOML"]),
    ("broken.json", '{"dim": 2,', ["not valid JSON"]),
    ("dupkey.json", '{"dim": 2, "nodes": {"a": [0, 0], "a": [1, 0]}}',
     ["not valid JSON", "duplicate key", "'a'"]),
    ("list.json", '[1, 2]', ["table of keys"]),
    ("binary.toml", b'\xff\xfe\x00dim = 2', ["not UTF-8"]),
])
def test_malformed_file_is_refused(tmp_path, name, text, words):
    path = tmp_path / name
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text, encoding="utf-8")
    with pytest.raises(ModelError) as info:
        load_model(path)
    message = str(info.value)
    assert "\n" not in message and message.startswith(f"{path}: ")
    for w in words:
        assert w in message, (w, message)


def test_missing_file_is_refused(tmp_path):
    path = tmp_path / "nowhere" / "model.toml"
    with pytest.raises(ModelError) as info:
        load_model(path)
    message = str(info.value)
    assert "\n" not in message and message.startswith(f"{path}: ")
    assert "cannot read" in message and "No such file" in message


def test_nan_from_toml_reaches_the_validator(tmp_path):
    """TOML writes nan and inf natively: both must be refused, not silently loaded."""
    path = tmp_path / "nan.toml"
    path.write_text(FULL_TOML.replace("c = [1.0, 1.5]", "c = [nan, 1.5]"), encoding="utf-8")
    with pytest.raises(ModelError, match=r"node 'c': component 1 must be finite, got nan"):
        load_model(path)
    path.write_text(FULL_TOML.replace("E = 7.0e10", "E = inf"), encoding="utf-8")
    with pytest.raises(ModelError, match=r"rod 'cd': E must be finite, got inf"):
        load_model(path)


# -- self-weight -----------------------------------------------------------------------------

def _weight_by_hand(coords, rods, rho, A, g):
    """Nodal self-weight: each rod's weight ρ A L g, half to each end node (loop over rods)."""
    F = np.zeros_like(coords)
    for (a, b), r, area in zip(rods, rho, A):
        L = math.dist(coords[a], coords[b])
        F[a] += 0.5 * r * area * L * np.asarray(g)
        F[b] += 0.5 * r * area * L * np.asarray(g)
    return F


@pytest.mark.parametrize("dim", [2, 3])
def test_self_weight(dim):
    rng = np.random.default_rng(7 + dim)
    n, b = 6, 9
    coords = rng.uniform(-2.0, 2.0, (n, dim))
    pairs = [(i, (i + 1) % n) for i in range(n)] + [(0, 2), (1, 4), (3, 5)]
    rho = rng.uniform(1000.0, 8000.0, b)
    A = rng.uniform(1e-4, 1e-3, b)
    g = [0.0] * (dim - 1) + [-G]
    data = {"dim": dim, "nodes": {f"n{k}": coords[k].tolist() for k in range(n)},
            "rods": [{"id": f"r{i}", "nodes": [f"n{p}", f"n{q}"], "E": 1.0, "A": A[i],
                      "density": rho[i]} for i, (p, q) in enumerate(pairs)],
            "loads": [{"name": "w", "gravity": g},
                      {"name": "w+f", "gravity": g, "forces": {"n3": [5.0] * dim}}]}
    m = model_from_dict(data)
    F = m.load_vector("w").reshape(n, dim)
    L = np.array([math.dist(coords[p], coords[q]) for p, q in pairs])
    total = float(np.sum(rho * A * L)) * G
    np.testing.assert_allclose(F.sum(axis=0), np.asarray(g) / G * total, rtol=1e-13, atol=0)
    np.testing.assert_allclose(F, _weight_by_hand(coords, pairs, rho, A, g), rtol=1e-13,
                               atol=1e-14 * total)
    F2 = m.load_vector("w+f").reshape(n, dim)
    F2[3] -= 5.0
    np.testing.assert_allclose(F2, F, rtol=1e-13, atol=1e-12 * total)


def test_self_weight_split_of_one_inclined_rod():
    data = {"dim": 2, "nodes": {"p": [0.0, 0.0], "q": [3.0, 4.0]},
            "rods": [{"id": "pq", "nodes": ["p", "q"], "E": 1.0, "A": 0.02, "density": 500.0}],
            "loads": [{"name": "w", "gravity": [0.0, -G]}]}
    F = model_from_dict(data).load_vector("w")
    half = 0.5 * 500.0 * 0.02 * 5.0 * G
    np.testing.assert_allclose(F, [0.0, -half, 0.0, -half], rtol=1e-15)


# -- round trip ------------------------------------------------------------------------------

def _random_3d_model():
    rng = np.random.default_rng(3)
    n = 7
    coords = rng.normal(size=(n, 3))
    pairs = [(i, j) for i in range(n) for j in range(i + 1, n) if (i + j) % 3 != 0]
    return {"name": "rand3", "dim": 3, "defaults": {"E": 1.5e9},
            "nodes": {f"N{k}": coords[k].tolist() for k in range(n)},
            "rods": [{"id": f"R{i}", "nodes": [f"N{p}", f"N{q}"], "A": float(rng.uniform(1, 2)),
                      "kind": ("rod", "actuator", "spring")[i % 3],
                      "stiffness": float(rng.uniform(0.5, 2)),
                      **({"component": f"c{p % 2}"} if i % 2 else {}),
                      **({"max_length": 10.0} if i % 4 == 0 else {})}
                     for i, (p, q) in enumerate(pairs)],
            "supports": {"N0": ["x", "y", "z"], "N1": ["z", "x"], "N2": ["y"]},
            "loads": [{"name": "a", "forces": {"N5": rng.normal(size=3).tolist()}}],
            "precision_points": [{"node": "N6", "dofs": ["z", "x"], "weight": 0.25}]}


@pytest.mark.parametrize("data", [FULL, _random_3d_model()], ids=["full-2d", "random-3d"])
def test_model_to_dict_round_trip(tmp_path, data):
    m = model_from_dict(copy.deepcopy(data), source="orig")
    assert_same_model(m, model_from_dict(model_to_dict(m)))
    # and through a JSON file
    path = tmp_path / "round.json"
    path.write_text(json.dumps(model_to_dict(m)), encoding="utf-8")
    assert_same_model(m, load_model(path))


def test_with_coords_and_node_dict():
    m = model_from_dict(copy.deepcopy(FULL))
    moved = m.with_coords(m.coords * 2.0)
    np.testing.assert_allclose(moved.lengths, 2.0 * m.lengths, rtol=1e-15)
    np.testing.assert_array_equal(m.coords, model_from_dict(copy.deepcopy(FULL)).coords)
    with pytest.raises(ModelError, match="coordinates must be finite"):
        m.with_coords(m.coords[:3])
    with pytest.raises(ModelError, match="coordinates must be finite"):
        m.with_coords(np.full_like(m.coords, np.nan))
    assert m.node_dict(np.arange(8.0)) == {"a": [0, 1], "b": [2, 3], "c": [4, 5], "d": [6, 7]}
    with pytest.raises(ModelError, match=r"unknown load case 'nope' \(known: tip, weight, both"):
        m.load_vector("nope")
    with pytest.raises(ModelError, match="unknown rod 'zz'"):
        m.rod_indices(["ab", "zz"])
    np.testing.assert_array_equal(m.rods_of_kind("actuator", "spring"), [2, 4])


# -- models from arrays ---------------------------------------------------------------------

ARRAYS = {"coords": [[0, 0], [1, 0], [0, 1], [1, 1]],
          "rod_nodes": [[0, 1], [1, 2], [0, 2], [2, 3], [1, 3]], "E": 1e9, "A": 1e-4}

ARRAY_FAULTS = [
    P({"coords": [[0], [1]]}, "coordinates must be an (n, 2) or (n, 3) array, got shape (2, 1)",
      id="shape"),
    P({"coords": [[0, 0], [np.nan, 0], [0, 1], [1, np.inf]]}, "node #1: coordinates not finite",
      id="not-finite"),
    P({"rod_nodes": [[0, 4]]}, "rods: end node indices must lie in 0..n_nodes-1", id="end"),
    P({"rod_nodes": []}, "rods: end node indices must lie in 0..n_nodes-1", id="no-rods"),
    P({"coords": [[0, 0], [1, 0], [1, 0], [1, 1]]},
      "rod 'r1': zero length (its two nodes coincide)", id="zero-length"),
    P({"E": 0.0}, "rod 'r0': E must be positive", id="scalar-E"),
    P({"A": [1, 1, 1, np.nan, 1]}, "rod 'r3': A must be positive", id="nan-A"),
    P({"stiffness": -1.0}, "rod 'r0': stiffness must be positive", id="stiffness"),
    P({"density": [0, 0, -1, 0, 0]}, "rod 'r2': density must not be negative", id="density"),
    P({"kind": ["rod", "bar", "rod", "rod", "rod"]},
      "unknown kind 'bar' (use one of rod, actuator, spring)", id="kind"),
    P({"node_ids": list("abcc")}, "duplicate node or rod ids", id="duplicate-node"),
    P({"rod_ids": list("abcd")}, "duplicate node or rod ids", id="too-few-rod-ids"),
    P({"rod_ids": list("abcde"), "A": [1, 1, 1, 0, 1]}, "rod 'd': A must be positive",
      id="given-rod-ids"),
]


@pytest.mark.parametrize("change, message", ARRAY_FAULTS)
def test_model_from_arrays_refuses_faults_with_one_line_message(change, message):
    with pytest.raises(ModelError) as info:
        model_from_arrays(**(ARRAYS | change), source="gen")
    assert str(info.value) == f"gen: {message}"


def test_model_from_arrays_ids_and_per_rod_values():
    F = np.arange(8.0).reshape(4, 2)
    fixed = [[True, True], [False, True], [False, False], [False, False]]
    m = model_from_arrays(**(ARRAYS | {"density": [0, 1, 2, 3, 4]}), fixed=fixed,
                          loads={"L": F})
    assert (m.n_nodes, m.n_rods, m.n_dofs) == (4, 5, 8)
    assert m.node_ids == ("n0", "n1", "n2", "n3")
    assert m.rod_ids == ("r0", "r1", "r2", "r3", "r4")
    assert m.node_index("n3") == 3 and m.rod_index("r4") == 4
    with pytest.raises(ModelError, match="unknown rod 'r5'"):
        m.rod_index("r5")
    np.testing.assert_array_equal(m.E, np.full(5, 1e9))
    np.testing.assert_array_equal(m.stiffness, np.ones(5))
    np.testing.assert_array_equal(m.density, [0, 1, 2, 3, 4])
    assert np.isnan(m.min_length).all() and np.isnan(m.max_length).all()
    assert m.kind == ("rod",) * 5 and m.component == (None,) * 5
    np.testing.assert_array_equal(m.free_dofs, [2, 4, 5, 6, 7])
    np.testing.assert_allclose(m.lengths, [1, math.sqrt(2), 1, 1, 1], rtol=1e-15)
    np.testing.assert_array_equal(m.load_vector("L"), F.ravel())
    for other in (pickle.loads(pickle.dumps(m)), m.with_coords(m.coords * 2)):
        assert other.rod_ids == m.rod_ids and other.node_ids == m.node_ids
        assert other.rod_index("r2") == 2
    given = model_from_arrays(**ARRAYS, node_ids="abcd", rod_ids=["ab", "bc", "ac", "cd", "bd"])
    assert given.node_ids == tuple("abcd") and given.rod_index("cd") == 3
