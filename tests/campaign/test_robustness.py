"""The bad inputs that ended in a traceback or in a silent zero, each a regression
test — one line on stderr naming the file, the item and the fault, exit code 2, nothing
written — and the limits checked before any work, each refused with the number, the limit
and how to raise it."""

import json
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import placement.campaign.runner as runner
from placement.campaign import study_from_dict
from placement.errors import LimitError
from placement.search import Problem, build_scenarios, search
from placement.search.resources import Resources
from vgtcli import main
from vgtcore import (
    ModelError,
    NothingToCorrect,
    Statics,
    load_model,
    model_from_dict,
    model_to_dict,
)
from vgtcore.correction.direct import correct
from vgtcore.correction.initial_residual import load_set_vector

from repo import MODELS, ROOT

WARREN = MODELS / "warren8.toml"


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def refused(capsys, *argv, words=()):
    """Run a command that must be refused: exit 2, one stderr line, the given words in it."""
    code, out, err = run(capsys, *argv)
    assert code == 2, err
    assert err.count("\n") == 1 and err.startswith("vgt: error: "), err
    assert "Traceback" not in err
    for w in words:
        assert w in err, (w, err)
    return err


def warren_text(**replace) -> str:
    text = WARREN.read_text(encoding="utf-8")
    for old, new in replace.items():
        assert old in text
        text = text.replace(old, new)
    return text


def write(tmp_path, name, text) -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def study(tmp_path, body: str, name="s.toml") -> Path:
    return write(tmp_path, name, f'model = "{WARREN.as_posix()}"\n' + body)


# ---------------------------------------------------------------------------------------
# tracebacks that became one line
# ---------------------------------------------------------------------------------------

@pytest.mark.parametrize("command", [["check"], ["static", "--case", "F1"]])
def test_a_deeply_nested_json_model_is_one_line(tmp_path, capsys, command):
    path = write(tmp_path, "deep.json", '{"name": ' + "[" * 100_000 + "]" * 100_000 + "}")
    refused(capsys, command[0], path, *command[1:], words=(str(path), "nested too deeply"))


def test_a_deeply_nested_toml_model_and_study_are_one_line(tmp_path, capsys):
    model = write(tmp_path, "deep.toml", "name = " + "[" * 50_000 + "]" * 50_000 + "\n")
    refused(capsys, "check", model, words=(str(model), "nested too deeply"))
    s = write(tmp_path, "s.toml", "name = " + "{a = " * 3000 + "1" + "}" * 3000 + "\n")
    refused(capsys, "place", s, "--output", tmp_path / "out", words=("nested too deeply",))


def test_a_quoted_value_is_cut_short_however_deep_or_long(tmp_path, capsys):
    # 900 levels parse (below the recursion limit); the message quotes a few of them
    path = write(tmp_path, "m.json", '{"dim": ' + "[" * 900 + "]" * 900 + "}")
    err = refused(capsys, "check", path, words=("dim must be 2 or 3",))
    assert len(err) < 200
    s = study(tmp_path, "objective = [" + ", ".join(["1"] * 10_000) + "]\n")
    err = refused(capsys, "place", s, "--output", tmp_path / "o", words=("objective",))
    assert len(err) < 300


def test_search_refuses_a_negative_seed_like_the_study_file(capsys):
    refused(capsys, "search", WARREN, "-u", "2", "--seed", "-5",
            words=("--seed", "non-negative", "-5"))
    problem = Problem(build_scenarios(load_model(WARREN), n_jobs=1), 2)
    with pytest.raises(Exception) as info:                    # the library says the same
        search(problem, "random", seed=-5, samples=10)
    assert "seed" in str(info.value) and type(info.value).__name__ == "PlacementError"


def test_a_population_bomb_is_refused_before_any_work_and_leaves_no_checkpoint(tmp_path,
                                                                              capsys):
    s = study(tmp_path, "links = 2\nmethods = [\"ga\"]\n[ga]\npopulation = 10000000000\n")
    out = tmp_path / "out"
    for _ in range(2):                          # the next plain run is refused the same way
        refused(capsys, "place", s, "--output", out,
                words=(str(s), "10,000,000,000", "ga.population", "100,000",
                       "resources.population"))
    assert not out.exists()


def test_a_trajectory_csv_with_a_word_or_binary_bytes_is_one_line(tmp_path, capsys):
    traj = write(tmp_path, "t.csv", "x,y\n2.75,2.1\n2.7598,abc\n")
    s = write(tmp_path, "s.toml", f'model = "{(MODELS / "fig7.toml").as_posix()}"\n'
              f'[configurations.trajectory]\nnode = "P"\nfile = "t.csv"\n')
    refused(capsys, "place", s, "--output", tmp_path / "o",
            words=(str(traj), "line 3, column y", '"abc"'))
    traj.write_bytes(bytes(range(256)) * 8)
    refused(capsys, "place", s, "--output", tmp_path / "o", words=(str(traj), "CSV"))


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    """A finished results folder (the Fig. 4 study, u = 2, exhaustive only)."""
    folder = tmp_path_factory.mktemp("results")
    s = write(folder, "s.toml", f'model = "{WARREN.as_posix()}"\nlinks = 2\n'
              f'objective = "points"\nmethods = ["exhaustive"]\nloads = ["F1+F2"]\n')
    draw, runner.draw_report = runner.draw_report, lambda out: []  # vgt report draws them
    try:
        assert main(["place", str(s), "--output", str(folder / "out"), "--quiet"]) == 0
    finally:
        runner.draw_report = draw
    return folder / "out"


@pytest.mark.parametrize("table, column, value, words", [
    ("nodes.csv", "x", "abc", ("column 'x'", "'abc' is not a number")),
    ("nodes.csv", "uy_after", "", ("column 'uy_after'", "finite number, got an empty cell")),
    ("placements.csv", "objective", "lots", ("column 'objective'", "'lots' is not a number")),
    ("scenarios.csv", "beta", "n/a", ("column 'beta'", "'n/a' is not a number")),
    ("history.csv", "evaluations", "many", ("column 'evaluations'", "not a number")),
    ("rods.csv", "chosen", "maybe", ("column 'chosen'", "True or False")),
    ("placements.csv", "featured", "yes", ("column 'featured'", "True or False")),
])
def test_report_refuses_a_table_with_a_cell_of_the_wrong_kind(tmp_path, capsys, results,
                                                            table, column, value, words):
    folder = tmp_path / "copy"
    folder.mkdir()
    for f in results.glob("*.csv"):
        (folder / f.name).write_bytes(f.read_bytes())
    frame = pd.read_csv(folder / table, dtype=str, keep_default_na=False)
    frame.loc[0, column] = value
    frame.to_csv(folder / table, index=False)
    refused(capsys, "report", folder, words=(str(folder / table), "line 2", *words))
    assert not list(folder.glob("*.png"))


@pytest.mark.parametrize("command", [
    ["static", "--case", "F1"],
    ["correct", "--case", "F1", "--links", "b5,t4"],
    ["correct", "--case", "F1", "--links", "b5,t4", "--objective", "points"],
    ["search", "-u", "2", "--method", "greedy"],
])
def test_a_tiny_young_modulus_overflows_into_one_line_not_nan(tmp_path, capsys, command):
    model = write(tmp_path, "m.toml", warren_text(**{"E = 2.1e11": "E = 1e-300"}))
    err = refused(capsys, command[0], model, *command[1:],
                  words=(str(model), "displacements overflow", "check the model's units"))
    assert "nan" not in err


# ---------------------------------------------------------------------------------------
# silent zeros that became errors naming the scenario
# ---------------------------------------------------------------------------------------

def test_a_precision_point_supported_in_every_direction_is_refused_by_the_reader(tmp_path,
                                                                                capsys):
    text = warren_text(**{'{ node = "B3", dofs = ["x", "y"], weight = 1.0 },   # P1':
                          '{ node = "B0", dofs = ["x", "y"], weight = 1.0 },'})
    text = text.replace('  { node = "B5", dofs = ["x", "y"], weight = 1.0 },   # P2\n', "")
    model = write(tmp_path, "m.toml", text)
    refused(capsys, "check", model, words=(str(model), "precision point #1", "'B0'",
                                            "supported in every direction"))
    # built in code it passes the reader; the correction still refuses it, by name
    data = model_to_dict(load_model(WARREN))
    data["precision_points"] = [{"node": "B8", "dofs": ["y"]}]
    data["supports"]["B8"] = ["x", "y"]
    with pytest.raises(ModelError, match="supported in every direction"):
        model_from_dict(data)


@pytest.mark.parametrize("cases", ['{ F1 = 0.0 }', '{ F1 = 1.0, F2 = 1.0, "F1+F2" = -1.0 }'])
def test_a_study_load_set_that_sums_to_zero_is_refused(tmp_path, capsys, cases):
    s = study(tmp_path, f'links = 2\nmethods = ["greedy"]\n[[loads]]\nname = "zero"\n'
              f'cases = {cases}\n')
    refused(capsys, "place", s, "--output", tmp_path / "o",
            words=(str(s), "loads[0]", "load set 'zero'", "sums to zero", "nothing to correct"))
    assert not (tmp_path / "o").exists()


def test_a_load_set_far_above_round_off_is_corrected_like_its_scaled_copy():
    model = load_model(WARREN)
    # F1 + F2 - (1 - 1e-6)(F1+F2) = 1e-6 (F1+F2): tiny, but far above round-off
    F = load_set_vector(model, "near", {"F1": 1.0, "F2": 1.0, "F1+F2": -(1 - 1e-6)})
    np.testing.assert_allclose(F, 1e-6 * model.load_vector("F1+F2"), rtol=1e-8, atol=1e-12)
    sc = build_scenarios(model, loads={"near": {"F1": 1.0, "F2": 1.0, "F1+F2": -(1 - 1e-6)},
                                       "F1+F2": "F1+F2"}, n_jobs=1)
    beta = Problem(sc, 2).objective().beta(np.array([[3, 20]]))[0, 0]
    assert beta[0] == pytest.approx(beta[1], rel=1e-8)          # β does not see the scale
    with pytest.raises(NothingToCorrect, match="'exact' = 1 × F1 \\+ 1 × F2 \\+ -1 × F1\\+F2"):
        load_set_vector(model, "exact", {"F1": 1.0, "F2": 1.0, "F1+F2": -1.0})


def test_a_load_only_on_supported_dofs_is_refused_in_correct_search_and_place(tmp_path,
                                                                               capsys):
    model = write(tmp_path, "m.toml", warren_text(
        **{'{ name = "F1", forces = { T2 = [0.0, -1.0e4] } }':
           '{ name = "F1", forces = { B0 = [0.0, -1.0e4] } }'}))
    words = (str(model), "load 'F1'", "no force on a free DOF", "nothing to correct")
    refused(capsys, "correct", model, "--case", "F1", "--links", "b5,t4", words=words)
    refused(capsys, "search", model, "-u", "2", "--method", "greedy",
            words=("configuration 'm0'",) + words)
    s = write(tmp_path, "s.toml", 'model = "m.toml"\nlinks = 2\nmethods = ["greedy"]\n')
    refused(capsys, "place", s, "--output", tmp_path / "o", words=(str(s), ": loads: ") + words)
    code, out, _ = run(capsys, "static", model, "--case", "F1", "--json")     # statics: fine
    assert code == 0 and not any(any(v) for v in json.loads(out)["displacements"].values())


def test_precision_points_that_a_load_does_not_move_are_refused():
    # two separate two-bar frames on three pins: a load on X cannot move Y
    data = {"name": "apart", "dim": 2, "defaults": {"E": 2.1e11, "A": 1e-4},
            "nodes": {"A": [0.0, 0.0], "B": [1.0, 0.0], "C": [2.0, 0.0], "X": [0.5, 1.0],
                      "Y": [1.5, 1.0]},
            "rods": [{"id": "ax", "nodes": ["A", "X"]}, {"id": "bx", "nodes": ["B", "X"]},
                     {"id": "by", "nodes": ["B", "Y"]}, {"id": "cy", "nodes": ["C", "Y"]}],
            "supports": {"A": ["x", "y"], "B": ["x", "y"], "C": ["x", "y"]},
            "loads": [{"name": "on_x", "forces": {"X": [0.0, -1e3]}}],
            "precision_points": [{"node": "Y"}]}
    model = model_from_dict(data, source="apart")
    statics = Statics(model)
    dofs, _ = model.precision_dofs()
    delta = statics.displacements("on_x")
    assert np.abs(delta[dofs]).max() == 0.0 < np.abs(delta).max()
    with pytest.raises(NothingToCorrect, match="apart: load 'on_x': the precision points do "
                                               "not move"):
        correct(statics, "on_x", ["ax", "by"], objective="points")
    with pytest.raises(NothingToCorrect, match="configuration 'm0': apart: load 'on_x'"):
        build_scenarios(model, objective="points", n_jobs=1)
    # the energy objective has something to correct: X's frame is determinate, so its two
    # rods as links cancel the deformation exactly
    assert abs(correct(statics, "on_x", ["ax", "bx"], objective="energy").beta) < 1e-12


@pytest.mark.parametrize("E", ["1e200", "1e308"])
def test_huge_young_modulus_on_the_points_objective_is_an_error_not_an_underflow(tmp_path,
                                                                                capsys, E):
    model = write(tmp_path, "m.toml", warren_text(**{"E = 2.1e11": f"E = {E}"}))
    words = (str(model), "load 'F1'", "too small to square", "rescale")
    refused(capsys, "correct", model, "--case", "F1", "--links", "b5,t4", "--objective",
            "points", words=words)
    refused(capsys, "search", model, "-u", "2", "--objective", "points", "--method", "greedy",
            words=words)


@pytest.mark.parametrize("E", [1e-200, 1e100, 1e308])
def test_the_energy_objective_does_not_see_the_scale_of_E(tmp_path, E):
    """β is a ratio: E × s gives the same β wherever double precision holds the numbers."""
    ref = correct(Statics(load_model(WARREN)), "F1+F2", ["b5", "t4"])
    data = model_to_dict(load_model(WARREN))
    for rod in data["rods"]:
        rod["E"] = E
    res = correct(Statics(model_from_dict(data)), "F1+F2", ["b5", "t4"])
    assert res.beta == pytest.approx(ref.beta, rel=1e-9)
    np.testing.assert_allclose(res.forces, ref.forces, rtol=1e-8)


def test_a_mistyped_huge_coordinate_blames_its_own_rod(tmp_path, capsys):
    model = write(tmp_path, "m.toml", warren_text(**{"nodes.T8 = [0.8, 0.1]":
                                                     "nodes.T8 = [1e300, 0.1]"}))
    err = refused(capsys, "check", model, words=(str(model), "rod 't8'", "1e+300 m long"))
    assert "zero length" not in err and "overflow" not in err
    model = write(tmp_path, "m2.toml", warren_text(**{"nodes.T8 = [0.8, 0.1]":
                                                      "nodes.T8 = [1e308, 0.1]",
                                                      "nodes.T7 = [0.7, 0.1]":
                                                      "nodes.T7 = [-1e308, 0.1]"}))
    refused(capsys, "check", model, words=("rod 't8'", "length overflows"))


# ---------------------------------------------------------------------------------------
# limits, checked before any work
# ---------------------------------------------------------------------------------------

GRID_STUDY = f"""
model = "{(MODELS / 'vgt4.toml').as_posix()}"
reduced = "{(MODELS / 'vgt4_reduced.toml').as_posix()}"
methods = ["greedy"]
[configurations]
grid = {{ {", ".join(f"a{k} = {{ steps = 178 }}" for k in range(1, 5))} }}
"""


def test_a_grid_of_a_billion_configurations_is_refused_at_once(tmp_path, capsys):
    s = write(tmp_path, "grid.toml", GRID_STUDY)
    refused(capsys, "place", s, "--output", tmp_path / "o",
            words=(str(s), "1,003,875,856 configurations in the grid (178 × 178 × 178 × 178)",
                   "100,000", "resources.configurations"))
    head = GRID_STUDY.split("grid =")[0]            # one axis of 10^12 steps: not made either
    s = write(tmp_path, "axis.toml", head + "grid = { a1 = { steps = 1000000000000 } }\n")
    refused(capsys, "place", s, "--output", tmp_path / "o",
            words=("1,000,000,000,000 configurations in the grid (1,000,000,000,000)",))
    assert not (tmp_path / "o").exists()


def test_a_trillion_random_samples_are_refused_in_a_study_and_on_the_command_line(tmp_path,
                                                                                  capsys):
    s = study(tmp_path, "links = 2\nmethods = [\"random\"]\n[random]\n"
                        "samples = 1_000_000_000_000\n")
    refused(capsys, "place", s, "--output", tmp_path / "o",
            words=("1,000,000,000,000 random placements (random.samples)", "100,000,000",
                   "resources.samples in the study file"))
    refused(capsys, "search", WARREN, "-u", "2", "--method", "random", "--option",
            "samples=1000000000000", words=("--limit samples=N",))


@pytest.mark.parametrize("limit, table, words", [
    ("population = 10", "[ga]\npopulation = 20\ngenerations = 2",
     ("20 placements per generation (ga.population)", "limit of 10")),
    ("samples = 100", "[random]\nsamples = 101",
     ("101 random placements", "limit of 100")),
    ("evaluations = 1000", "[ga]\npopulation = 20\ngenerations = 20",
     ("ga would evaluate up to 1,359 placement × scenario pairs (453 placements × 3 "
      "scenarios)", "limit of 1,000")),
    ("memory = 1000", "[ga]\npopulation = 20\ngenerations = 2",
     ("ga would hold 10.6 kB in one array", "20 × 33", "limit of 1.0 kB")),
])
def test_each_limit_refuses_with_the_number_and_a_raised_limit_runs(tmp_path, capsys, limit,
                                                                  table, words, monkeypatch):
    monkeypatch.setattr(runner, "draw_report", lambda out: [])     # the tables are enough
    method = "random" if "random" in table else "ga"
    body = f'links = 2\nmethods = ["{method}"]\n{table}\n'
    s = study(tmp_path, body + f"[resources]\n{limit}\n")
    key = limit.split()[0]
    refused(capsys, "place", s, "--output", tmp_path / "o",
            words=words + (f"resources.{key} in the study file",))
    assert not (tmp_path / "o").exists()
    raised = study(tmp_path, body + f"[resources]\n{key} = 100000000\n", name="raised.toml")
    assert main(["place", str(raised), "--output", str(tmp_path / "o"), "--quiet"]) == 0


def test_the_library_and_the_command_line_raise_limits_their_own_way(capsys):
    problem = Problem(build_scenarios(load_model(WARREN), n_jobs=1), 2)
    with pytest.raises(LimitError, match=r"Resources\(population=\.\.\.\)"):
        search(problem, "ga", seed=0, population=30, resources=Resources(population=10))
    r = search(problem, "ga", seed=0, population=30, generations=2,
               resources=Resources(population=30))
    assert r.u == 2
    refused(capsys, "search", WARREN, "-u", "2", "--option", "population=30",
            "--limit", "population=10", words=("--limit population=N",))
    code, out, err = run(capsys, "search", WARREN, "-u", "2", "--option", "population=30",
                         "--option", "generations=2", "--limit", "population=30", "--json")
    assert code == 0 and len(json.loads(out)["links"]) == 2
    refused(capsys, "search", WARREN, "-u", "2", "--limit", "speed=3",
            words=("--limit", "configurations, population, samples, evaluations, memory"))


def test_resources_table_of_a_study_is_checked(tmp_path, capsys):
    for bad, words in [("speed = 3", ("resources.speed", "unknown key")),
                       ("population = 0", ("resources.population", ">= 1")),
                       ("population = 1.5", ("resources.population", "integer"))]:
        s = study(tmp_path, f"[resources]\n{bad}\n")
        refused(capsys, "place", s, "--output", tmp_path / "o", words=words)


def test_the_readme_limit_example_runs_as_documented(capsys):
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    refuse = ("vgt search studies/models/warren8.toml -u 2 --option population=200 "
              "--limit population=100")
    accept = refuse.replace("population=100", "population=200")
    assert refuse in readme and accept in readme
    refused(capsys, *refuse.split()[1:], words=("warren8.toml", "200 placements per generation",
                                                "limit of 100", "--limit population=N"))
    code, out, err = run(capsys, *accept.split()[1:], "--json")
    assert code == 0 and len(json.loads(out)["links"]) == 2


def test_the_study_format_example_with_its_resources_table_reads(tmp_path):
    text = (ROOT / "docs" / "study-format.md").read_text(encoding="utf-8")
    block = text.split("```toml\n", 1)[1].split("```", 1)[0]
    s = study_from_dict(tomllib.loads(block), ROOT / "studies" / "example.toml")
    assert s.resources == Resources(configurations=200_000, population=100_000)
    assert s.configurations.count == 2 * 2 * 2        # the grid of the example


@pytest.mark.parametrize("argv, words", [
    (["direct", MODELS / "fig7.toml", "--set", "a1=0.9", "--tol", "-1"], ("--tol", "positive")),
    (["inverse", MODELS / "fig7.toml", "--target", "P=2.7,2.1", "--tol", "nan"], ("--tol",)),
    (["kinematics", MODELS / "fig7.toml", "--rate", "a1=1e308", "--accel", "a1=1e308"],
     ("fig7.toml", "overflow", "rates are too large")),
    (["search", WARREN, "-u", "2", "--n-jobs", "0"], ("--n-jobs", "0")),
])
def test_other_arguments_that_gave_nan_or_were_ignored_are_refused(capsys, argv, words):
    refused(capsys, *argv, words=words)


def test_an_exhaustive_search_over_its_own_limit_is_refused_when_the_study_is_read(tmp_path,
                                                                                  capsys):
    s = study(tmp_path, 'links = 3\nmethods = ["exhaustive"]\n[exhaustive]\nlimit = 1000\n')
    refused(capsys, "place", s, "--output", tmp_path / "o",
            words=(str(s), "exhaustive", "C(33, 3) = 5,456 placements exceeds the limit of 1,000"))
    assert not (tmp_path / "o").exists()


def test_an_allocation_that_fails_anyway_is_one_line(capsys, monkeypatch):
    def huge(path):
        raise MemoryError("Unable to allocate 2.40 TiB for an array with shape "
                          "(10000000000, 33) and data type float64")
    monkeypatch.setattr("vgtcli.mechanics.load_model", huge)
    refused(capsys, "check", WARREN, words=("out of memory (Unable to allocate 2.40 TiB",))
