"""The member keys of the sign-off checks — ``fy``, ``I`` or ``radius``, ``buckling_k`` — in
model files (on a rod, in ``[defaults]``, per group there), written back, built in code and
from arrays, in the JSON Schema; bad values refused in one line naming the file, the item and
the key."""

import copy
import math

import jsonschema
import numpy as np
import pytest

from vgtcore import (
    ModelBuilder,
    ModelError,
    load_model,
    model_from_arrays,
    model_from_dict,
    model_schema,
    model_to_dict,
    write_model,
)

from repo import MODELS

#: five rods of three areas: a 'chords' group, a 'diagonals' group
BASE = {"name": "m", "dim": 2,
        "defaults": {"E": 2e11, "A": 1e-4},
        "nodes": {"A": [0.0, 0.0], "B": [1.0, 0.0], "C": [0.0, 1.0], "D": [1.0, 1.0]},
        "rods": [{"id": "ab", "nodes": ["A", "B"]}, {"id": "cd", "nodes": ["C", "D"], "A": 4e-4},
                 {"id": "ac", "nodes": ["A", "C"]}, {"id": "bd", "nodes": ["B", "D"]},
                 {"id": "ad", "nodes": ["A", "D"], "A": 2e-4}],
        "groups": {"chords": ["ab", "cd"], "diagonals": ["ad"]},
        "supports": {"A": ["x", "y"], "C": ["x"]},
        "loads": [{"name": "p", "forces": {"B": [0.0, -1e3]}}]}


def with_keys(defaults=None, rods=None) -> dict:
    data = copy.deepcopy(BASE)
    data["defaults"].update(defaults or {})
    for rod in data["rods"]:
        rod.update((rods or {}).get(rod["id"], {}))
    return data


def test_a_model_without_the_keys_has_none():
    for model in (model_from_dict(copy.deepcopy(BASE)), load_model(MODELS / "warren8.toml")):
        assert model.fy is None and model.I is None and model.buckling_k is None
    assert "fy" not in model_to_dict(model)["rods"][0]


def test_the_bundled_mast_has_the_yield_stress_and_radius_its_readme_claims():
    mast = load_model(MODELS / "mast6.toml")
    np.testing.assert_array_equal(mast.fy, np.full(mast.n_rods, 2.4e5))
    np.testing.assert_allclose(mast.I, mast.A * 0.012 ** 2, rtol=1e-15)
    assert mast.buckling_k is None


def test_defaults_groups_and_rods_resolve_in_that_order():
    data = with_keys(
        defaults={"fy": {"chords": 3.55e8, "default": 2.35e8}, "radius": {"chords": 0.01},
                  "I": {"ac": 2e-9}, "buckling_k": 0.9},
        rods={"cd": {"fy": 4.6e8, "I": 5e-9}, "bd": {"radius": 0.02},
              "ad": {"buckling_k": 0.5}})
    model = model_from_dict(data, source="m.toml")
    np.testing.assert_array_equal(model.fy, [3.55e8, 4.6e8, 2.35e8, 2.35e8, 2.35e8])
    # ab: defaults' radius of its group (A r² = 1e-4 · 1e-4); cd: its own I over the group's
    # radius; ac: defaults' I; bd: its own radius; ad: none (no buckling check)
    np.testing.assert_allclose(model.I[:4], [1e-4 * 0.01 ** 2, 5e-9, 2e-9, 1e-4 * 0.02 ** 2],
                               rtol=1e-15)
    assert math.isnan(model.I[4])
    np.testing.assert_array_equal(model.buckling_k, [0.9, 0.9, 0.9, 0.9, 0.5])
    only_k = model_from_dict(with_keys(rods={"ab": {"buckling_k": 2.0}}))
    np.testing.assert_array_equal(only_k.buckling_k, [2.0, 1, 1, 1, 1])
    assert only_k.fy is None and only_k.I is None


@pytest.mark.parametrize("suffix", [".toml", ".json"])
def test_the_writer_writes_the_keys_back(tmp_path, suffix):
    data = with_keys(defaults={"fy": 2.35e8, "radius": {"chords": 0.01}},
                     rods={"ad": {"I": 3e-9, "buckling_k": 0.7}})
    model = model_from_dict(data, source="m")
    again = load_model(write_model(model, tmp_path / f"m{suffix}"))
    for key in ("fy", "I", "buckling_k"):
        np.testing.assert_array_equal(getattr(again, key), getattr(model, key), err_msg=key)
    assert np.isnan(again.I[2:4]).all()               # ac, bd: no I, none written


def test_builder_and_arrays_take_the_keys():
    b = ModelBuilder("br", dim=2, E=2e11, A=1e-4, fy=2.35e8, radius=0.01)
    b.add_node("A", 0, 0).add_node("B", 1, 0).add_node("C", 0, 1)
    b.add_rod("AB", "A", "B", I=3e-9, buckling_k=0.7).add_rod("BC", "B", "C")
    b.add_rod("AC", "A", "C", fy=np.float64(3.55e8))
    b.support("A", "xy").support("C", "x").load_case("tip", forces={"B": [0, -1e3]})
    built = b.build()
    np.testing.assert_array_equal(built.fy, [2.35e8, 2.35e8, 3.55e8])
    np.testing.assert_allclose(built.I, [3e-9, 1e-4 * 0.01 ** 2, 1e-4 * 0.01 ** 2], rtol=1e-15)
    np.testing.assert_array_equal(built.buckling_k, [0.7, 1.0, 1.0])
    arrays = model_from_arrays(built.coords, built.rod_nodes, 2e11, [1e-4, 2e-4, 1e-4],
                               fy=2.35e8, radius=[0.01, 0.02, 0.03], buckling_k=0.8)
    np.testing.assert_array_equal(arrays.fy, np.full(3, 2.35e8))
    np.testing.assert_allclose(arrays.I, [1e-4 * 0.01 ** 2, 2e-4 * 0.02 ** 2, 1e-4 * 0.03 ** 2],
                               rtol=1e-15)
    np.testing.assert_array_equal(arrays.buckling_k, np.full(3, 0.8))
    plain = model_from_arrays(built.coords, built.rod_nodes, 2e11, 1e-4, I=[1e-9, 2e-9, 3e-9])
    assert plain.fy is None and plain.buckling_k is None and plain.I.tolist() == [1e-9, 2e-9, 3e-9]


@pytest.mark.parametrize("defaults, rods, words", [
    ({}, {"ab": {"fy": -1.0}}, "rod 'ab': fy must be positive, got -1.0"),
    ({}, {"cd": {"I": 0}}, "rod 'cd': I must be positive, got 0.0"),
    ({}, {"ad": {"radius": math.inf}}, "rod 'ad': radius must be finite, got inf"),
    ({}, {"ad": {"buckling_k": math.nan}}, "rod 'ad': buckling_k must be finite, got nan"),
    ({}, {"bd": {"fy": "steel"}}, "rod 'bd': fy must be a number, got 'steel'"),
    ({}, {"ac": {"I": 1e-9, "radius": 0.01}}, "rod 'ac': give I or radius, not both"),
    ({}, {"ac": {"radius": 1e-200}}, "rod 'ac': I = A · radius² = 0 (A 0.0001, radius 1e-200) "
                                     "is not a positive finite number"),
    ({"I": 1e-9, "radius": {"diagonals": 0.01}}, {},
     "defaults: rod 'ad': give I or radius, not both"),
    ({"fy": 0.0}, {}, "defaults: fy must be positive, got 0.0"),
    ({"fy": {"chords": 2e8, "ab": 3e8}}, {}, "defaults: fy: rod 'ab' is reached by both"),
    ({"radius": {"legs": 0.01}}, {}, "defaults: radius: unknown rod or group 'legs'"),
    ({"buckling_k": {"default": -2.0}}, {}, "defaults: buckling_k of 'default' must be positive"),
    ({"colour": 1.0}, {}, "defaults: unknown key 'colour'"),
])
def test_bad_member_keys_are_refused_in_one_line(defaults, rods, words):
    with pytest.raises(ModelError) as err:
        model_from_dict(with_keys(defaults, rods), source="bad.toml")
    text = str(err.value)
    assert text.startswith("bad.toml: ") and "\n" not in text
    assert words in text, text


@pytest.mark.parametrize("keys, words", [
    ({"fy": 0.0}, "rod 'r0': fy must be finite and positive"),
    ({"I": [1e-9, np.nan, 1e-9]}, "rod 'r1': I must be finite and positive"),
    ({"radius": [0.01, 0.01, np.inf]}, "rod 'r2': radius must be finite and positive"),
    ({"buckling_k": -1}, "rod 'r0': buckling_k must be finite and positive"),
    ({"I": 1e-9, "radius": 0.01}, "give I or radius, not both (I = A · radius²)"),
    ({"radius": 1e-300}, "rod 'r0': I = A · radius² is not a positive finite number"),
])
def test_bad_member_arrays_are_refused_in_one_line(keys, words):
    with pytest.raises(ModelError) as err:
        model_from_arrays([[0, 0], [1, 0], [0, 1]], [[0, 1], [1, 2], [0, 2]], 2e11, 1e-4,
                          source="gen", **keys)
    assert str(err.value) == f"gen: {words}"


def test_the_schema_takes_the_keys_and_refuses_i_with_radius():
    validator = jsonschema.Draft7Validator(model_schema())
    good = with_keys(defaults={"fy": {"chords": 3.55e8, "default": 2.35e8}, "radius": 0.01,
                               "buckling_k": 1.0},
                     rods={"ab": {"I": 1e-9, "buckling_k": 0.7, "fy": 2e8}})
    assert not list(validator.iter_errors(good))
    model_from_dict(good)
    for bad in (with_keys(rods={"ab": {"I": 1e-9, "radius": 0.01}}),
                with_keys(defaults={"fy": {"chords": -1.0}}),
                with_keys(rods={"ab": {"buckling_k": 0}})):
        assert list(validator.iter_errors(bad))
        with pytest.raises(ModelError):
            model_from_dict(bad)
