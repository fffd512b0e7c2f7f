"""``vgt direct``, ``vgt inverse`` and ``vgt kinematics`` through vgtcli.main."""

import json

import numpy as np

from vgtcli import main
from vgtcore import load_model, model_to_dict
from vgtcore.kinematics import solve_kinematics
from vgtcore.position import solve_inverse
from vgtexamples.models import fourbar

from repo import MODELS

FIG6 = f"{MODELS}/fig6.toml"
FIG7 = f"{MODELS}/fig7.toml"


def run_json(capsys, *argv):
    code = main([*argv, "--json"])
    out = capsys.readouterr()
    assert code == 0, out.err
    return json.loads(out.out)


def test_direct_json(capsys):
    out = run_json(capsys, "direct", FIG6, "--set", "a1=0.75", "--set", "a2=1.05")
    assert "converged" not in out and out["iterations"] >= 1 and out["phi"] < 1e-18
    X = np.array(list(out["nodes"].values()))
    m = load_model(FIG6)
    l = np.linalg.norm(X[m.rod_nodes[:, 1]] - X[m.rod_nodes[:, 0]], axis=1)
    expected = m.lengths.copy()
    expected[[m.rod_index("a1"), m.rod_index("a2")]] = [0.75, 1.05]
    np.testing.assert_allclose(l, expected, atol=1e-9)


def test_inverse_json_matches_library(capsys):
    out = run_json(capsys, "inverse", FIG7, "--target", "P=2.6,2.25")
    res = solve_inverse(load_model(FIG7), {"P": [2.6, 2.25]})
    assert "converged" not in out and out["iterations"] == res.nit
    assert out["nodes"]["P"] == [2.6, 2.25]
    assert set(out["actuator_lengths"]) == {"a1", "a2", "a3"}
    np.testing.assert_allclose(list(out["multipliers"].values()),
                               list(res.multipliers.values()), rtol=1e-12, atol=1e-15)


def test_kinematics_json(capsys):
    out = run_json(capsys, "kinematics", FIG7, "--rate", "a1=0.1", "--rate", "a3=-0.05",
                   "--accel", "a2=0.2")
    res = solve_kinematics(load_model(FIG7), {"a1": 0.1, "a3": -0.05}, {"a2": 0.2})
    np.testing.assert_allclose(list(out["velocities"].values()), res.velocities, atol=1e-15)
    np.testing.assert_allclose(list(out["accelerations"].values()), res.accelerations,
                               atol=1e-15)


def test_tables_without_json(capsys):
    for argv, header in ((["direct", FIG6, "--set", "a1=0.75"], "direct position problem: converged"),
                         (["inverse", FIG7, "--target", "P=2.6,2.25"],
                          "inverse position problem: converged"),
                         (["kinematics", FIG6, "--rate", "a2=0.1"], "velocities (m/s)")):
        assert main(argv) == 0
        lines = capsys.readouterr().out.splitlines()
        assert lines[0].startswith(header)
        assert lines[1].split()[:2] == ["node", "x" if argv[0] != "kinematics" else "vx"]
        assert any(line.startswith("P ") and len(line.split()) == 3 for line in lines)


def test_unreachable_target_is_one_line_exit_2(capsys):
    assert main(["inverse", FIG7, "--target", "P=6,2"]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1
    assert "inverse position problem" in err and "sum of squared rod length errors" in err


def test_unreachable_length_is_one_line_exit_2(capsys, tmp_path):
    path = tmp_path / "fourbar.json"
    path.write_text(json.dumps(model_to_dict(fourbar())))
    assert main(["direct", str(path), "--set", "act=20"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "direct position problem" in err[0] and "phi =" in err[0]


def test_bad_arguments_exit_2(capsys):
    for argv in (["direct", FIG6, "--set", "a1=5"],                  # outside its bounds
                 ["direct", FIG6, "--set", "c1_1=0.5"],              # not an actuator
                 ["inverse", FIG7, "--target", "P=1,2,3"],           # wrong dimension
                 ["kinematics", FIG7, "--rate", "a9=0.1"]):          # unknown rod
        assert main(argv) == 2
        assert len(capsys.readouterr().err.strip().splitlines()) == 1
