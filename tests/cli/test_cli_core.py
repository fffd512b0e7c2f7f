"""`vgt check`, `vgt static`, `vgt correct`: JSON against the library, one-line errors, exit 2."""

import json

import numpy as np
import pytest

from vgtcli import main
from vgtcore import Statics, load_model
from vgtcore.correction.direct import correct
from vgtcore.initial_strain import error_deviations

from repo import MODELS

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
    def nodes(key):
        return np.array([data[key][n] for n in model.node_ids]).ravel()

    def rods(key):
        return np.array([data[key][r] for r in model.rod_ids])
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


# -- the sign-off: reactions, rod forces after the correction, utilization -----------------

#: the three-bar truss: supports A, B, C pinned 1 m above D, which carries P down; BD (1 m,
#: 2 cm²) at yield under the load, AD and CD (√2 m, 1 cm²) with a radius of gyration
E, P = 2.0e11, 1.0e4
K1, K2 = E * 2e-4, E * 1e-4 / np.sqrt(2.0)
N_BD, N_SIDE = P * K1 / (K1 + K2), P * K2 / (np.sqrt(2.0) * (K1 + K2))
THREE_BAR = f"""
dim = 2
defaults = {{ E = {E!r}, A = 1e-4, radius = 0.004 }}
nodes = {{ A = [-1.0, 1.0], B = [0.0, 1.0], C = [1.0, 1.0], D = [0.0, 0.0] }}
rods = [{{ id = "AD", nodes = ["A", "D"] }},
        {{ id = "BD", nodes = ["B", "D"], A = 2e-4, fy = {float(N_BD / 2e-4)!r} }},
        {{ id = "CD", nodes = ["C", "D"] }}]
supports = {{ A = ["x", "y"], B = ["x", "y"], C = ["x", "y"] }}
loads = [{{ name = "P", forces = {{ D = [0.0, {-P!r}] }} }}]
"""


def test_static_and_correct_sign_off_the_three_bar_truss_by_hand(capsys, tmp_path):
    """Reactions by the joints A, B, C; BD exactly at yield; AD and CD in tension (no
    buckling, no fy); the energy correction by BD puts D back, so BD carries all of P."""
    path = tmp_path / "three.toml"
    path.write_text(THREE_BAR, encoding="utf-8")
    code, out, _ = run(capsys, "static", str(path), "--case", "P", "--json")
    data = json.loads(out)
    s = N_SIDE / np.sqrt(2.0)
    assert code == 0
    np.testing.assert_allclose([data["reactions"][n][d] for n, d in
                                (("A", "x"), ("A", "y"), ("B", "x"), ("B", "y"), ("C", "x"),
                                 ("C", "y"))], [-s, s, 0.0, N_BD, s, s], rtol=1e-12, atol=1e-12 * P)
    check = data["reaction_check"]
    assert check["applied"] == {"x": 0.0, "y": -P}
    assert abs(check["imbalance"]["y"]) <= 1e-12 * P
    np.testing.assert_allclose(check["reactions"]["y"], P, rtol=1e-12)
    assert data["stresses"]["BD"] == pytest.approx(N_BD / 2e-4, rel=1e-12)
    assert list(data["utilization"]) == ["BD", "AD", "CD"]
    assert data["utilization"]["BD"] == pytest.approx(1.0, rel=1e-12)
    assert data["utilization"]["AD"] == 0.0                     # in tension, no fy
    assert data["utilization_omitted"] == ("no yield check for the 2 rods without fy (AD, "
                                           "CD)")
    code, out, _ = run(capsys, "correct", str(path), "--case", "P", "--links", "BD", "--json")
    data = json.loads(out)
    assert code == 0
    assert data["forces"]["BD"] == pytest.approx(-P, rel=1e-12)
    assert data["link_loads"]["BD"] == pytest.approx(P, rel=1e-12)      # not f
    assert data["axial_forces"]["BD"] == pytest.approx(N_BD, rel=1e-12)
    assert abs(data["axial_forces_after"]["AD"]) <= 1e-12 * P
    assert data["reactions"]["B"]["y"] == pytest.approx(N_BD, rel=1e-12)
    assert data["reactions_after"]["B"]["y"] == pytest.approx(P, rel=1e-12)
    assert abs(data["reactions_after"]["A"]["y"]) <= 1e-12 * P
    assert data["utilization"]["BD"] == pytest.approx(P / N_BD, rel=1e-12)
    code, out, _ = run(capsys, "correct", str(path), "--case", "P", "--links", "BD")
    lines = out.splitlines()
    assert code == 0
    first = lines.index("utilization after the correction = max(|σ|/fy, −N/N_cr), the 3 most "
                        "utilized of 3 rods:")
    assert lines[first + 2].split()[0] == "BD" and lines[first + 2].endswith("yield")
    assert any(line.startswith("equilibrium: Σ reactions + Σ loads = x ") for line in lines)
    assert lines[-1] == "utilization omitted: no yield check for the 2 rods without fy (AD, CD)"


def test_a_model_without_the_sign_off_keys_gives_its_outputs_and_the_new_keys(capsys):
    """warren8 has no fy, I or radius: every key of before holds the library's numbers, the
    new keys come beside them with the note, and the tables only grow at their ends."""
    _, out, _ = run(capsys, "static", WARREN, "--case", "F1", "--json")
    data = json.loads(out)
    assert set(data) == {"case", "displacements", "axial_forces", "reactions",
                         "reaction_check", "stresses", "utilization_omitted"}
    assert data["utilization_omitted"] == ("no yield check: no rod has fy; no buckling check: "
                                           "no rod has I or radius")
    model = load_model(WARREN)
    statics = Statics(model)
    delta = statics.displacements("F1")
    R = statics.reactions(delta, model.case_vector("F1")).reshape(-1, 2)
    assert data["reactions"] == {"B0": {"x": R[0, 0], "y": R[0, 1]}, "B8": {"y": R[8, 1]}}
    _, out, _ = run(capsys, "correct", WARREN, "--case", "F1+F2", "--links", "b5,t4", "--json")
    corrected = json.loads(out)
    ref = correct(statics, "F1+F2", ["b5", "t4"])
    assert corrected["forces"] == dict(zip(ref.links, ref.forces.tolist()))
    assert set(corrected) - {"bounds", "beta_unbounded", "active_bounds"} == {
        "case", "objective", "links", "forces", "strokes", "energy_before", "energy_after",
        "beta", "points_before", "points_after", "axial_forces", "axial_forces_after",
        "link_loads", "reactions", "reactions_after", "reaction_check", "stresses",
        "utilization_omitted"}
    _, out, _ = run(capsys, "static", WARREN, "--case", "F1+F2", "--json")
    assert corrected["axial_forces"] == json.loads(out)["axial_forces"]
    _, table, _ = run(capsys, "static", WARREN, "--case", "F1")
    lines = table.splitlines()
    assert lines[2 + model.n_nodes + 1 + model.n_rods] == "reactions (N)" + " " * 17 + \
        f"{'Rx':>16}{'Ry':>16}"
    assert lines[-1].startswith("utilization omitted: no yield check: no rod has fy")


def test_random_cases_keep_their_outputs_without_the_sign_off(capsys):
    mast = str(MODELS / "mast12.toml")
    _, out, _ = run(capsys, "static", mast, "--case", "fabrication", "--json")
    assert set(json.loads(out)) == {"case", "random", "displacement_std", "axial_force_std"}
    _, out, _ = run(capsys, "correct", mast, "--case", "fabrication", "--links", "r7,r47",
                    "--samples", "10", "--json")
    assert "reactions" not in json.loads(out) and "utilization" not in json.loads(out)


def test_bad_sign_off_keys_exit_2_with_one_line(capsys, tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(THREE_BAR.replace('fy = ', 'I = 1e-9, radius = 0.01, fy = '),
                    encoding="utf-8")
    code, out, err = run(capsys, "static", str(path), "--case", "P")
    assert code == 2 and out == "" and err.count("\n") == 1
    assert f"{path}: rod 'BD': give I or radius, not both" in err
