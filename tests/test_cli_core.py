"""`vgt check`, `vgt static`, `vgt correct`: JSON against the library, one-line errors, exit 2."""

import json
from pathlib import Path

import numpy as np
import pytest

from vgtcore import Statics, load_model
from vgtcore.correction.direct import correct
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
