"""`vgt check`, `vgt static`, `vgt correct`: JSON against the library, one-line errors, exit 2."""

import json
from pathlib import Path

import numpy as np
import pytest

from vgtcore import Statics, load_model
from vgtcore.correction.direct import correct
from vgtcore.initial_strain import error_deviations
from vgtcli import main

MODELS = Path(__file__).resolve().parents[1] / "studies" / "models"
WARREN = str(MODELS / "warren8.toml")
VGT = str(MODELS / "vgt4.toml")


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_check_reports_counts_and_modes(capsys):
    code, out, _ = run(capsys, "check", VGT, "--json")
    info = json.loads(out)
    model = load_model(VGT)
    assert code == 0
    assert info["nodes"] == model.n_nodes == 48
    assert info["rods"] == {"rod": 93, "actuator": 4, "spring": 0}
    assert info["modes_actuators_locked"] == 0 and info["modes_actuators_free"] == 4
    assert set(info["components"]) == set(model.components)


def test_static_json_is_the_library_solution(capsys):
    code, out, _ = run(capsys, "static", WARREN, "--case", "F1", "--json")
    data = json.loads(out)
    statics = Statics(load_model(WARREN))
    delta = statics.displacements("F1")
    assert code == 0 and data["case"] == "F1"
    got = np.array([data["displacements"][n] for n in statics.model.node_ids]).ravel()
    np.testing.assert_array_equal(got, delta)
    forces = statics.axial_forces(delta)
    assert [data["axial_forces"][r] for r in statics.model.rod_ids] == forces.tolist()


def test_static_of_a_fixed_and_a_random_case_reports_the_mean_beside_the_deviations(capsys):
    """``tip+fabrication`` on the mast: the mean is the fixed part's statics (the keys of a
    fixed case), beside the random part's standard deviations — from dense matrices, and
    at the tip by Monte Carlo within 3 standard errors. It once printed the deviations
    alone, as ``--case fabrication`` does (which has no mean)."""
    path = str(MODELS / "mast12.toml")
    code, out, _ = run(capsys, "static", path, "--case", "tip+fabrication", "--json")
    data = json.loads(out)
    model = load_model(path)
    statics = Statics(model)
    nodes = lambda key: np.array([data[key][n] for n in model.node_ids]).ravel()
    rods = lambda key: np.array([data[key][r] for r in model.rod_ids])
    assert code == 0 and data["random"] is True
    delta = statics.displacements("tip")
    forces = statics.case_axial_forces("tip")         # to round-off of the largest entry
    np.testing.assert_allclose(nodes("displacements"), delta, rtol=0,
                               atol=1e-12 * np.abs(delta).max())
    np.testing.assert_allclose(rods("axial_forces"), forces, rtol=0,
                               atol=1e-12 * np.abs(forces).max())
    assert np.abs(delta).max() > 10 * np.abs(nodes("displacement_std")).max() > 0
    # the deviations, independently: δ = K⁻¹ H k e⁰ per unit free elongation e⁰ of each rod
    free, k, H = statics.free, statics.k, statics.H.toarray()
    K = statics.K.toarray()[np.ix_(free, free)]
    s = error_deviations(model, model.load_case("fabrication"))
    T = np.zeros((model.n_dofs, model.n_rods))
    T[free] = np.linalg.solve(K, H[free] * k)
    Nmap = k[:, None] * (H.T @ T - np.eye(model.n_rods))
    np.testing.assert_allclose(nodes("displacement_std"), np.sqrt((T ** 2) @ s ** 2),
                               rtol=1e-9, atol=1e-18)
    np.testing.assert_allclose(rods("axial_force_std"), np.sqrt((Nmap ** 2) @ s ** 2),
                               rtol=1e-9, atol=1e-9)
    n, tip = 4000, model.node_index("n50") * model.dim + 1           # u_y at the tip
    z = np.random.default_rng(7).standard_normal((model.n_rods, n)) * s[:, None]
    samples = T[tip] @ z
    sigma = nodes("displacement_std")[tip]
    assert abs(samples.std(ddof=1) - sigma) < 3 * sigma / np.sqrt(2 * (n - 1))
    assert abs(samples.mean()) < 3 * sigma / np.sqrt(n)
    # the table: both columns, the tip's row
    code, out, _ = run(capsys, "static", path, "--case", "tip+fabrication")
    lines = out.splitlines()
    assert code == 0 and "mean (the fixed part)" in lines[0] and "std uy (m)" in lines[1]
    row = next(line.split() for line in lines if line.startswith("n50 "))
    at = slice(tip - 1, tip + 2)                                     # n50's x, y, z
    np.testing.assert_allclose([float(x) for x in row[1:]],
                               [*delta[at], *nodes("displacement_std")[at]], rtol=1e-6)
    # a random case alone: zero mean, no mean keys
    code, out, _ = run(capsys, "static", path, "--case", "fabrication", "--json")
    alone = json.loads(out)
    assert code == 0 and "displacements" not in alone
    assert alone["displacement_std"] == data["displacement_std"]


@pytest.mark.parametrize("objective", ["energy", "points"])
def test_correct_json_is_the_library_correction(capsys, objective):
    code, out, _ = run(capsys, "correct", WARREN, "--case", "F1+F2", "--links", "b5,t4",
                       "--objective", objective, "--json")
    data = json.loads(out)
    ref = correct(Statics(load_model(WARREN)), "F1+F2", ["b5", "t4"], objective)
    assert code == 0 and data["links"] == ["b5", "t4"] and data["objective"] == objective
    assert data["beta"] == ref.beta
    assert data["energy_after"] / data["energy_before"] == pytest.approx(ref.beta, rel=1e-14)
    assert [data["forces"][k] for k in ("b5", "t4")] == ref.forces.tolist()
    assert [data["strokes"][k] for k in ("b5", "t4")] == ref.strokes.tolist()
    assert set(data["points_before"]) == set(data["points_after"]) == {"B3", "B5"}


def test_correct_component_objective_reports_each_component(capsys):
    code, out, _ = run(capsys, "correct", VGT, "--case", "tip_down", "--links",
                       "c1_t2,c2_b2,c3_d2", "--objective", "component", "--json")
    data = json.loads(out)
    assert code == 0 and set(data["components"]) == {"c1", "c2", "c3", "c4"}
    parts = data["components"].values()
    total_before = sum(p["energy_before"] for p in parts)
    total_after = sum(p["energy_after"] for p in parts)
    assert data["beta"] == pytest.approx(total_after / total_before, rel=1e-12)
    assert data["components"]["c4"]["beta"] == 1.0     # no link in c4: nothing corrected


@pytest.mark.parametrize("argv, words", [
    (["static", WARREN, "--case", "F9"], "unknown load case 'F9'"),
    (["correct", WARREN, "--case", "F1", "--links", "b1,zz"], "unknown rod 'zz'"),
    (["correct", WARREN, "--case", "F1", "--links", ","], "at least one rod id"),
    (["correct", WARREN, "--case", "F1", "--links", "b1", "--objective", "volume"], "invalid choice"),
    (["check", "no/such/model.toml"], "cannot read model file"),
    (["static", WARREN], "--case"),
])
def test_bad_requests_exit_2_with_one_line(capsys, argv, words):
    code, out, err = run(capsys, *argv)
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and words in err
