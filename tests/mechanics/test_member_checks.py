"""The sign-off checks (vgtcore.member_checks): support reactions, axial forces before and
after a correction, stresses, utilization and the total load of each active link.

Checked against closed forms on the three-bar truss (three supported nodes, one loaded node:
two equations of equilibrium and one of compatibility, solved by hand), against the fact that
a stroke strains no statically determinate truss, and against OpenSeesPy on a 3D tower with
the case's free elongations and the links' strokes applied as initial strains (in a child
process, tests/support/opensees_run.py)."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from vgtcore import ModelError, Statics, correct, load_model, model_from_dict, model_to_dict
from vgtcore.correction.direct import influence_matrix
from vgtcore.member_checks import member_checks
from vgtexamples.models import tower3d

from opensees_run import truss_statics
from repo import MODELS

E, A1, A2, P = 2.0e11, 2.0e-4, 1.0e-4, 1.0e4
#: axial stiffnesses of the middle bar BD (1 m) and of each side bar AD, CD (√2 m)
K1, K2 = E * A1 / 1.0, E * A2 / math.sqrt(2.0)


def three_bar(down=True, rods=None, defaults=None):
    """Supports A (−1, 1), B (0, 1), C (1, 1), pinned; node D (0, 0) loaded by P down (or up).
    Symmetry keeps D on the y axis; with D's displacement v and a free elongation e of BD,
    N_BD = K1 (−v − e), N_AD = N_CD = K2 (−v) / √2, and D's equilibrium
    N_BD + √2 N_AD = ±P."""
    return model_from_dict({
        "dim": 2, "defaults": {"E": E, "A": A2, **(defaults or {})},
        "nodes": {"A": [-1.0, 1.0], "B": [0.0, 1.0], "C": [1.0, 1.0], "D": [0.0, 0.0]},
        "rods": [{"id": "AD", "nodes": ["A", "D"], **(rods or {}).get("AD", {})},
                 {"id": "BD", "nodes": ["B", "D"], "A": A1, **(rods or {}).get("BD", {})},
                 {"id": "CD", "nodes": ["C", "D"], **(rods or {}).get("CD", {})}],
        "supports": {n: ["x", "y"] for n in "ABC"},
        "loads": [{"name": "P", "forces": {"D": [0.0, -P if down else P]}}]}, source="three-bar")


def three_bar_forces(load, e=0.0):
    """(N_AD, N_BD, N_CD) by hand for a downward load ``load`` and a stroke e of BD:
    v = −(load + K1 e) / (K1 + K2)."""
    v = -(load + K1 * e) / (K1 + K2)
    side = K2 * (-v) / math.sqrt(2.0)
    return np.array([side, K1 * (-v - e), side])


def three_bar_reactions(N):
    """Reactions (4, 2) of bar forces (N_AD, N_BD, N_CD), by the joints A, B, C: a bar in
    tension pulls its support towards D, the support pushes back."""
    s = 1.0 / math.sqrt(2.0)
    return np.array([[-N[0] * s, N[0] * s], [0.0, N[1]], [N[2] * s, N[2] * s], [0.0, 0.0]])


def close(a, b, rel=1e-12):
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    assert np.abs(a - b).max() <= rel * np.abs(b).max(), (a, b)


@pytest.mark.parametrize("e", [0.0, 1e-5, -3e-4])
def test_a_stroke_on_the_three_bar_truss_gives_the_hand_forces_and_reactions(e):
    model = three_bar()
    checks = member_checks(Statics(model), "P", SimpleNamespace(links=("BD",), strokes=[e]))
    close(checks.axial_forces, three_bar_forces(P))
    close(checks.reactions, three_bar_reactions(three_bar_forces(P)))
    close(checks.axial_forces_after, three_bar_forces(P, e))
    close(checks.reactions_after, three_bar_reactions(three_bar_forces(P, e)))
    close(checks.link_loads, three_bar_forces(P, e)[[1]])
    np.testing.assert_array_equal(checks.strokes, [e])
    np.testing.assert_array_equal(checks.applied, [0.0, -P])
    assert np.abs(checks.imbalance).max() <= 1e-12 * P
    np.testing.assert_array_equal(checks.stresses, checks.axial_forces_after / model.A)


def test_the_link_carries_its_passive_load_plus_the_correction_force_not_f():
    """The energy optimum with the one link BD takes D back to its place (β = 0): then BD
    carries all of P in tension, and the side bars nothing, while its link force is f = −P
    (it shortens by P / K1). N*_j = N_j + k_j h_jᵀ U f − f_j, with U of eq 20."""
    model = three_bar()
    statics = Statics(model)
    res = correct(statics, "P", ["BD"], "energy")
    checks = member_checks(statics, "P", res)
    close(res.forces, [-P])
    close(checks.link_loads, [P])
    assert np.abs(checks.axial_forces_after[[0, 2]]).max() <= 1e-12 * P
    close(checks.reactions_after, [[0, 0], [0, P], [0, 0], [0, 0]])
    S = model.rod_indices(res.links)
    U = influence_matrix(statics, S)
    k = statics.k[S]
    close(checks.link_loads, checks.axial_forces[S] + k * (statics.H[:, S].T @ (U @ res.forces))
          - res.forces)
    # the corrected statics is the correction's own δ* (eq 21): elongations N*/k + e
    elongations = checks.axial_forces_after / statics.k + np.array([0.0, res.strokes[0], 0.0])
    assert np.abs(statics.H.T @ res.corrected - elongations).max() <= 1e-12 * abs(res.strokes[0])


def test_a_stroke_strains_no_statically_determinate_truss():
    """warren8 is statically determinate: any stroke of any link leaves every rod force and
    reaction as it was."""
    model = load_model(MODELS / "warren8.toml")
    statics = Statics(model)
    res = correct(statics, "F1+F2", ["b5", "t4"], "points")
    checks = member_checks(statics, "F1+F2", res)
    assert np.abs(res.strokes).min() > 1e-5
    scale = np.abs(checks.axial_forces).max()
    assert np.abs(checks.axial_forces_after - checks.axial_forces).max() <= 1e-9 * scale
    assert np.abs(checks.reactions_after - checks.reactions).max() <= 1e-9 * scale
    close(checks.link_loads, checks.axial_forces[model.rod_indices(["b5", "t4"])], 1e-9)


def test_utilization_by_hand_one_rod_at_yield_one_at_its_euler_load():
    """P up: every bar in compression. BD's fy is its stress, so it is at yield (no I: its
    buckling is not checked); AD's I makes P its Euler load (K = 0.7, no fy); CD has both,
    far from either."""
    N = -three_bar_forces(P)                                      # P up: compression
    L_side = math.sqrt(2.0)
    I_at_euler = -N[0] * (0.7 * L_side) ** 2 / (math.pi ** 2 * E)
    model = three_bar(down=False, rods={
        "BD": {"fy": -N[1] / A1},
        "AD": {"I": I_at_euler, "buckling_k": 0.7},
        "CD": {"fy": 1e12, "I": 1e3 * I_at_euler}})
    checks = member_checks(Statics(model), "P")
    close(checks.axial_forces, N)
    close(checks.stresses, N / np.array([A2, A1, A2]))
    close(checks.utilization[:2], [1.0, 1.0])
    close(checks.utilization[2], max(-N[2] / A2 / 1e12, 1.0 / (1e3 * 0.7 ** 2)))
    assert checks.governing == ("buckling", "yield", "buckling")
    assert checks.order[2] == 2 and sorted(checks.order[:2].tolist()) == [0, 1]
    assert checks.missing["fy"].tolist() == [0] and checks.missing["I or radius"].tolist() == [1]
    assert not checks.corrected and checks.links == () and checks.link_loads.size == 0
    # P down: all in tension, no buckling; AD, with no fy, has a utilization of 0
    down = member_checks(Statics(three_bar(rods={"AD": {"I": I_at_euler}})), "P")
    np.testing.assert_array_equal(down.buckling_utilization, [0.0, np.nan, np.nan])
    assert down.utilization[0] == 0.0 and np.isnan(down.utilization[1:]).all()


def test_a_model_without_the_keys_has_no_utilization():
    checks = member_checks(Statics(three_bar()), "P")
    assert np.isnan(checks.utilization).all() and checks.governing == (None,) * 3
    assert [m.tolist() for m in checks.missing.values()] == [[0, 1, 2], [0, 1, 2]]
    np.testing.assert_array_equal(checks.order, [0, 1, 2])


def test_random_cases_and_bad_corrections_are_refused_in_one_line():
    model = load_model(MODELS / "mast12.toml")
    statics = Statics(model)
    for case in ("fabrication", "tip+fabrication"):
        with pytest.raises(ModelError) as err:
            member_checks(statics, case)
        text = str(err.value)
        assert "\n" not in text and text.startswith(str(MODELS / "mast12.toml"))
        assert "'fabrication' is random" in text and "fixed cases only" in text
    small = Statics(three_bar())
    for correction, words in ((SimpleNamespace(links=("BD", "BD"), strokes=[1, 2]), "named twice"),
                              (SimpleNamespace(links=("BD",), strokes=[1, 2]), "one finite stroke"),
                              (SimpleNamespace(links=("BD",), strokes=[np.nan]), "one finite"),
                              (SimpleNamespace(links=("ZZ",), strokes=[1.0]), "unknown rod 'ZZ'")):
        with pytest.raises(ModelError, match=words):
            member_checks(small, "P", correction)


def test_a_utilization_beyond_double_precision_is_an_error():
    with pytest.raises(ModelError, match=r"rod 'BD': its stress or utilization is not a finite"):
        member_checks(Statics(three_bar(rods={"BD": {"fy": 1e-310}})), "P")


# -- OpenSeesPy: the corrected state as initial strains ------------------------------------

def strained_tower():
    """The 3D tower (statically indeterminate) with a case of forces, temperatures and length
    errors."""
    base = model_to_dict(tower3d(levels=3, seed=5))
    rng = np.random.default_rng(5)
    rods = [r["id"] for r in base["rods"]]
    for rod in base["rods"]:
        rod["alpha"] = 1.2e-5
    base["loads"].append({"name": "mixed", "forces": base["loads"][0]["forces"],
                          "temperature": dict.fromkeys(rods[::4], 30.0),
                          "length_errors": {r: float(x) for r, x in
                                            zip(rods[1::3], rng.normal(0, 2e-4, len(rods[1::3])))}})
    return model_from_dict(base, source="strained-tower")


def test_the_corrected_state_equals_opensees_with_the_strokes_as_initial_strains():
    model = strained_tower()
    statics = Statics(model)
    res = correct(statics, "mixed", ["d10", "e21", "v02"], "energy")
    checks = member_checks(statics, "mixed", res)
    S = model.rod_indices(res.links)
    e0 = model.free_elongations("mixed")
    e = np.zeros(model.n_rods)
    e[S] = res.strokes
    before, after = truss_statics(model, model.load_case("mixed").forces, [e0, e0 + e])
    close(checks.axial_forces, before["N"], 1e-9)
    close(checks.reactions, before["R"], 1e-9)
    close(checks.axial_forces_after, after["N"], 1e-9)
    close(checks.reactions_after, after["R"], 1e-9)
    close(checks.link_loads, np.array(after["N"])[S], 1e-9)
    # the energy optimum takes the links back to their lengths: N*_j = −f_j − k_j e⁰_j
    close(checks.link_loads, -res.forces - statics.k[S] * e0[S], 1e-9)
    # the correction strains the tower: its links' loads are not their passive ones
    change = np.abs(checks.link_loads - checks.axial_forces[S])
    assert change.min() > 1e-3 * np.abs(checks.axial_forces).max()
    assert np.abs(checks.imbalance).max() <= 1e-9 * np.abs(checks.applied).max()
