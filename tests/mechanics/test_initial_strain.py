"""Thermal loads and rod-length (fabrication) errors as initial strains (eq 1 with F⁰ = H k e⁰).

Checked against closed forms (a bar heated between two supports), against OpenSeesPy on a 3D
truss (its ``InitStrainMaterial``), and the model-file keys (groups, alpha, the per-rod
tables) against what they must resolve to.
"""

from __future__ import annotations

import numpy as np
import pytest

from vgtcore import ModelError, Statics, model_from_dict, model_to_dict
from vgtexamples.models import tower3d

from opensees_run import truss_statics

E, A, ALPHA = 2.1e11, 1e-4, 1.2e-5


def three_node_bar(loads, E2=E, dim=3):
    """Two collinear bars A-B (1 m) and B-C (2 m) between the fixed ends A and C; B moves along x."""
    held = ["y", "z"][:dim - 1]
    return model_from_dict({
        "dim": dim, "defaults": {"E": E, "A": A, "alpha": ALPHA},
        "nodes": {"A": [0.0] * dim, "B": [1.0] + [0.0] * (dim - 1), "C": [3.0] + [0.0] * (dim - 1)},
        "rods": [{"id": "ab", "nodes": ["A", "B"]}, {"id": "bc", "nodes": ["B", "C"], "E": E2}],
        "groups": {"both": ["ab", "bc"]},
        "supports": {"A": list("xyz"[:dim]), "C": list("xyz"[:dim]), "B": held},
        "loads": loads}, source="bar")


@pytest.mark.parametrize("dim", [2, 3])
def test_bar_heated_between_supports_keeps_its_place_and_pushes_back(dim):
    """Both bars heated by ΔT: B does not move and N = −E A α ΔT in both (statically
    indeterminate; the classical restrained-bar result)."""
    dT = 40.0
    model = three_node_bar([{"name": "hot", "temperature": {"both": dT}}], dim=dim)
    statics = Statics(model)
    delta = statics.displacements("hot")
    N = statics.case_axial_forces("hot", delta)
    assert np.abs(delta).max() < 1e-18
    np.testing.assert_allclose(N, -E * A * ALPHA * dT, rtol=1e-12)
    # the displacement energy of eq 22 is zero: nothing moved, nothing for links to correct
    assert statics.energy(delta) < 1e-20


@pytest.mark.parametrize("key, value, free", [
    ("temperature", 25.0, lambda L: ALPHA * 25.0 * L),
    ("length_errors", 3e-4, lambda L: 3e-4),
])
def test_one_strained_bar_between_supports_matches_the_closed_form(key, value, free):
    """Only A-B strained (free elongation e⁰), stiffnesses k1 = EA/1, k2 = E₂A/2: compatibility
    and equilibrium give u_B = k1 e⁰/(k1 + k2) and N = −k1 k2 e⁰/(k1 + k2) in both bars."""
    E2 = 0.7 * E
    model = three_node_bar([{"name": "c", key: {"ab": value}}], E2=E2)
    statics = Statics(model)
    delta = statics.displacements("c")
    k1, k2, e0 = E * A / 1.0, E2 * A / 2.0, free(1.0)
    np.testing.assert_allclose(delta[model.node_index("B") * 3], k1 * e0 / (k1 + k2), rtol=1e-12)
    np.testing.assert_allclose(statics.case_axial_forces("c", delta),
                               -k1 * k2 * e0 / (k1 + k2), rtol=1e-12)


def strained_tower(seed=3):
    """The 3D tower with alpha, a mixed case (forces + temperatures + length errors), groups."""
    base = model_to_dict(tower3d(levels=3, seed=seed))
    rng = np.random.default_rng(seed)
    rods = [r["id"] for r in base["rods"]]
    for r in base["rods"]:
        r["alpha"] = float(rng.uniform(0.5e-5, 2.5e-5))
    base["groups"] = {"sun": rods[::3], "shade": rods[1::3]}
    base["loads"].append({
        "name": "mixed", "forces": base["loads"][0]["forces"],
        "temperature": {"sun": 60.0, "shade": -15.0, "default": 5.0},
        "length_errors": {r: float(x) for r, x in zip(rods[::2], rng.normal(0, 2e-4, len(rods[::2])))}})
    return model_from_dict(base, source="strained-tower")


def opensees_statics(model, case):
    """Displacements (N,) and axial forces (b,) by OpenSees with the case's free elongations
    as initial strains (in a child process: tests/support/opensees_run.py)."""
    state, = truss_statics(model, case.forces, [model.free_elongations(case.name)])
    return state["delta"].ravel(), state["N"]


def test_thermal_and_fabrication_statics_equal_opensees_on_a_3d_truss():
    model = strained_tower()
    case = model.load_case("mixed")
    assert np.abs(model.free_elongations("mixed")).min() > 0     # every rod is strained
    statics = Statics(model)
    delta = statics.displacements("mixed")
    N = statics.case_axial_forces("mixed", delta)
    ref_delta, ref_N = opensees_statics(model, case)
    assert np.abs(delta - ref_delta).max() <= 1e-9 * np.abs(ref_delta).max()
    assert np.abs(N - ref_N).max() <= 1e-9 * np.abs(ref_N).max()
    # the equivalent load is the initial strains' part of the load vector
    plain = model.load_vector(model.load_names[0])
    np.testing.assert_allclose(model.load_vector("mixed") - plain,
                               statics.H @ (statics.k * model.free_elongations("mixed")), rtol=1e-12)


def test_groups_and_default_resolve_every_rod():
    model = strained_tower()
    e0 = model.free_elongations("mixed")
    case = model.load_case("mixed")
    L = model.lengths
    T = np.full(model.n_rods, 5.0)
    T[model.groups["sun"]] = 60.0
    T[model.groups["shade"]] = -15.0
    np.testing.assert_array_equal(case.temperature, T)
    np.testing.assert_allclose(e0, model.alpha * T * L + case.length_errors, rtol=1e-15)
    again = model_from_dict(model_to_dict(model), source="again")
    for key in ("temperature", "length_errors"):
        np.testing.assert_array_equal(getattr(again.load_case("mixed"), key), getattr(case, key))
    np.testing.assert_array_equal(again.alpha, model.alpha)
    assert {g: r.tolist() for g, r in again.groups.items()} == \
        {g: r.tolist() for g, r in model.groups.items()}
    np.testing.assert_array_equal(model.rod_selection(["sun", "r11"]),
                                  np.union1d(model.groups["sun"], [model.rod_index("r11")]))


@pytest.mark.parametrize("change, message", [
    (lambda d: d["loads"].append({"name": "x", "temperature": {"ab": 5.0}}) or
     d["defaults"].pop("alpha"), "has no alpha"),
    (lambda d: d["loads"].append({"name": "x", "temperature": {"ab": 5.0, "both": 1.0}}),
     "reached by both 'ab' and 'both'"),
    (lambda d: d["loads"].append({"name": "x", "length_errors": {"nope": 1e-4}}),
     "unknown rod or group 'nope'"),
    (lambda d: d["groups"].update(ab=["bc"]), "must differ from every rod id"),
    (lambda d: d["groups"].update(g2=["zz"]), "unknown rod or group 'zz'"),
    (lambda d: d["loads"].append({"name": "x", "kind": "random", "length_sigma": -1.0}),
     "must not be negative"),
    (lambda d: d["loads"].append({"name": "x", "kind": "random", "length_sigma": 0.0}),
     "needs a positive length_sigma or temperature_sigma"),
    (lambda d: d["loads"].append({"name": "x", "kind": "random", "forces": {}}),
     "unknown key 'forces'"),
    (lambda d: d["loads"].append({"name": "x", "kind": "chaos"}), "unknown kind 'chaos'"),
    (lambda d: d["loads"].append({"name": "x", "temperature": {"ab": float("nan")}}),
     "must be finite"),
])
def test_bad_initial_strain_keys_are_refused_in_one_line(change, message):
    data = {"dim": 2, "defaults": {"E": E, "A": A, "alpha": ALPHA},
            "nodes": {"A": [0.0, 0.0], "B": [1.0, 0.0], "C": [3.0, 0.0]},
            "rods": [{"id": "ab", "nodes": ["A", "B"]}, {"id": "bc", "nodes": ["B", "C"]}],
            "groups": {"both": ["ab", "bc"]}, "supports": {"A": ["x", "y"], "C": ["x", "y"]},
            "loads": []}
    change(data)
    with pytest.raises(ModelError) as err:
        model_from_dict(data, source="bad.toml")
    text = str(err.value)
    assert message in text and "\n" not in text and text.startswith("bad.toml: ")


def test_a_random_case_has_no_single_load_vector():
    model = three_node_bar([{"name": "fab", "kind": "random", "length_sigma": {"ab": 1e-4}}])
    with pytest.raises(ModelError, match="is random"):
        model.load_vector("fab")
