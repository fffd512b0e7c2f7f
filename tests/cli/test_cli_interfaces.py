"""One CLI: --quiet on every command (results printed all the same), --json where results are
reported, --candidates/--exclude, --case combinations (an exact case name wins), vgt search
on configurations, and vgt's own outputs read back as inputs."""

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from placement import build_study, run_study
from placement.search import Problem, build_scenarios, search
from vgtcli import main
from vgtcli.main import build_parser
from vgtcore import ModelBuilder, Statics, load_model, write_model
from vgtcore.position import solve_direct

from repo import MODELS, ROOT

WARREN = str(MODELS / "warren8.toml")
FIG7 = str(MODELS / "fig7.toml")


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_every_command_has_quiet_and_reporting_ones_json():
    sub = next(a for a in build_parser()._actions if a.dest == "command")
    for name, parser in sub.choices.items():
        flags = {o for a in parser._actions for o in a.option_strings}
        assert "--quiet" in flags, name
        if name != "schema":                                     # schema prints JSON anyway
            assert "--json" in flags, name


@pytest.mark.parametrize("argv", [
    ["check", WARREN], ["static", WARREN, "--case", "F1"],
    ["correct", WARREN, "--case", "F1", "--links", "b5,t4"],
    ["direct", FIG7, "--set", "a1=0.9"], ["kinematics", FIG7, "--rate", "a1=0.01"],
    ["search", WARREN, "-u", "1", "--method", "greedy"]])
def test_quiet_prints_the_same_results(capsys, argv):
    code, loud, _ = run(capsys, *argv, "--json")
    code_q, quiet, err = run(capsys, *argv, "--json", "--quiet")
    assert code == code_q == 0 and err == ""
    a, b = json.loads(loud), json.loads(quiet)
    a.pop("seconds", None), b.pop("seconds", None)
    assert a == b


def test_place_quiet_prints_results_and_json_the_summary(capsys, tmp_path):
    """(The text results under --quiet: test_place_overrides_change_the_run_not_the_file.)"""
    study = tmp_path / "small.toml"
    study.write_text(f'model = "{Path(WARREN).as_posix()}"\nlinks = 2\nobjective = "points"\n'
                     f'methods = ["exhaustive", "greedy"]\n')
    code, out, err = run(capsys, "place", study, "--output", tmp_path / "b", "--quiet", "--json")
    assert code == 0 and err == ""
    summary = json.loads(out)
    on_disk = json.loads((tmp_path / "b" / "summary.json").read_text())
    assert summary["output"] == str(tmp_path / "b")
    assert {k: v for k, v in summary.items() if k != "output"} == on_disk
    assert [r["method"] for r in summary["results"]] == ["exhaustive", "greedy"]
    code, out, _ = run(capsys, "report", tmp_path / "b", "--json", "--quiet")
    assert code == 0 and all(Path(p).is_file() for p in json.loads(out)["plots"])


def test_case_combinations_are_superpositions(capsys):
    code, out, _ = run(capsys, "static", WARREN, "--case", "1.2*F1 + -0.5*F2", "--json")
    got = json.loads(out)
    statics = Statics(load_model(WARREN))
    expected = 1.2 * statics.displacements("F1") - 0.5 * statics.displacements("F2")
    model = statics.model
    values = np.array([got["displacements"][n] for n in model.node_ids]).ravel()
    np.testing.assert_allclose(values, expected, rtol=1e-12, atol=1e-18)
    assert got["case"] == "1.2*F1 + -0.5*F2"
    code, out, err = run(capsys, "static", WARREN, "--case", "2*F1+F9")
    assert code == 2 and "unknown load case 'F9'" in err and err.count("\n") == 1


def test_an_exact_case_name_wins_over_a_combination(capsys, tmp_path):
    """A case named "A+B" that is not A plus B: --case "A+B" (and "A + B") is that case;
    "A+1*B" is the sum (a factor ends a case name)."""
    b = ModelBuilder("two", E=1e9, A=1e-4).add_node("P", 0, 0).add_node("Q", 1, 0)
    b.add_node("R", 0, 1).add_rod("PQ", "P", "Q").add_rod("QR", "Q", "R").add_rod("PR", "P", "R")
    b.support("P", "xy").support("R", "x")
    b.load_case("A", {"Q": [0, -1]}).load_case("B", {"Q": [1, 0]})
    b.load_case("A+B", {"Q": [0, 5]})
    path = write_model(b.build(), tmp_path / "two.toml")
    statics = Statics(load_model(path))
    named = json.loads(run(capsys, "static", path, "--case", "A+B", "--json")[1])
    spaced = json.loads(run(capsys, "static", path, "--case", "A + B", "--json")[1])
    assert spaced["displacements"] == named["displacements"]
    summed = json.loads(run(capsys, "static", path, "--case", "A+1*B", "--json")[1])
    np.testing.assert_allclose(named["displacements"]["Q"],
                               statics.displacements("A+B")[2:4], rtol=1e-12, atol=1e-18)
    np.testing.assert_allclose(summed["displacements"]["Q"],
                               (statics.displacements("A") + statics.displacements("B"))[2:4],
                               rtol=1e-12, atol=1e-18)
    assert not np.allclose(named["displacements"]["Q"], summed["displacements"]["Q"])


def test_search_exclude_is_the_complement_of_candidates(capsys):
    model = load_model(WARREN)
    keep = [r for r in model.rod_ids if r not in ("b5", "t4", "t5")]
    args = ["search", WARREN, "-u", 2, "--objective", "points", "--method", "exhaustive",
            "--json"]
    excluded = json.loads(run(capsys, *args, "--exclude", "b5,t4,t5")[1])
    listed = json.loads(run(capsys, *args, "--candidates", ",".join(keep))[1])
    assert excluded == {**listed, "seconds": excluded["seconds"]}
    assert excluded["evaluations"] == 30 * 29 // 2
    assert not {"b5", "t4", "t5"} & set(excluded["links"])


def test_search_on_configurations_from_vgt_direct(capsys, tmp_path):
    """`vgt direct --json` output is a configuration file; the scenarios are configurations
    × --case load sets, and the answer is the library's on the same coordinates."""
    files = []
    for k, length in enumerate((0.9, 1.0)):
        code, out, _ = run(capsys, "direct", FIG7, "--set", f"a1={length}", "--json")
        files.append(tmp_path / f"m{k}.json")
        files[-1].write_text(out)
    code, out, err = run(capsys, "search", FIG7, "-u", 1, "--method", "exhaustive",
                         "--configurations", *files, "--case", "payload",
                         "--case", "2*payload+side", "--json")
    assert code == 0, err
    got = json.loads(out)
    model = load_model(FIG7)
    coords = {f"m{k}": solve_direct(model, {"a1": length}).x
              for k, length in enumerate((0.9, 1.0))}
    loads = {"payload": {"payload": 1.0}, "2*payload+side": {"payload+side": 2.0}}
    ref = search(Problem(build_scenarios(model, coords, loads, n_jobs=1), 1), "exhaustive")
    assert got["links"] == list(ref.links)
    assert got["objective"] == pytest.approx(ref.objective, rel=1e-12)
    assert set(got["per_scenario"]) == {"m0", "m1"}
    assert set(got["per_scenario"]["m0"]) == set(loads)
    assert got["worst"] == {"configuration": ref.worst[0], "load_set": ref.worst[1]}


def test_campaign_coordinates_are_configurations_again(capsys, tmp_path):
    """coordinates.csv holds every configuration a campaign solved; fed back as
    configurations.files it gives the same scenario values."""
    first = tmp_path / "first"
    study = build_study(load_model(FIG7), links=2, methods=["exhaustive"],
                        configurations={"sequence": [{"a1": 0.9}, {"a2": 1.05}, {"a1": 1.0}]})
    a = run_study(study, output=first)
    coords = pd.read_csv(first / "coordinates.csv")
    assert list(coords["configuration"].unique()) == ["m1", "m2", "m3"]
    again = build_study(load_model(FIG7), links=2, methods=["exhaustive"],
                        configurations={"files": [str(first / "coordinates.csv")]})
    b = run_study(again)
    np.testing.assert_allclose(b.tables["scenarios"]["beta"], a.tables["scenarios"]["beta"],
                               rtol=1e-12)
    assert list(b.tables["configurations"]["source"]) == [
        f"{first / 'coordinates.csv'}:m{k}" for k in (1, 2, 3)]
    # and the search takes the same file
    code, out, err = run(capsys, "search", FIG7, "-u", 2, "--method", "exhaustive",
                         "--configurations", first / "coordinates.csv", "--json")
    assert code == 0, err and json.loads(out)["objective"] == pytest.approx(
        a.best.loc[2, "objective"], rel=1e-12)


def test_place_overrides_change_the_run_not_the_file(capsys, tmp_path):
    study = ROOT / "studies" / "paper_fig4.toml"
    before = study.read_text()
    out = tmp_path / "o"
    code, text, err = run(capsys, "place", study, "--output", out, "--quiet", "--exclude",
                          "b5,t5", "--case", "F1+F2", "--case", "1.5*F1+F2")
    assert code == 0 and err == "" and study.read_text() == before
    assert text.startswith("study paper_fig4:") and "exhaustive" in text     # --quiet prints
    placements = pd.read_csv(out / "placements.csv")
    assert not placements["links"].str.contains(r"\bb5\b|\bt5\b").any()
    assert list(pd.read_csv(out / "scenarios.csv")["load_set"].unique()) == ["F1+F2",
                                                                            "1.5*F1+F2"]
    written = (out / "inputs" / "paper_fig4.toml").read_text()
    assert "b5" in written and "1.5*F1+F2" in written             # the study as run
    code, _, err = run(capsys, "place", study, "--output", out, "--exclude", "zz")
    assert code == 2 and "zz" in err and err.count("\n") == 1


def test_links_from_vgt_outputs(capsys, tmp_path):
    code, out, _ = run(capsys, "search", WARREN, "-u", 2, "--objective", "points",
                       "--method", "exhaustive", "--json")
    (tmp_path / "s.json").write_text(out)
    code, out, err = run(capsys, "correct", WARREN, "--case", "F1+F2", "--links",
                         tmp_path / "s.json", "--objective", "points", "--json")
    assert code == 0, err
    assert json.loads(out)["links"] == json.loads((tmp_path / "s.json").read_text())["links"]
    (tmp_path / "bad.json").write_text('{"x": 1}')
    code, _, err = run(capsys, "correct", WARREN, "--case", "F1", "--links", tmp_path / "bad.json")
    assert code == 2 and "holds no list of links" in err


def test_a_setting_out_of_reach_says_so(capsys, tmp_path):
    """The friction point: 'did not converge (max length error = …)' now names the setting
    and where the assembly stops, on one line, exit 2."""
    b = ModelBuilder("crank", E=1e9, A=1e-4).add_node("A", 0, 0).add_node("B", 1, 0)
    b.add_node("E", 0, -2).add_rod("AB", "A", "B").add_rod("a1", "E", "B", kind="actuator")
    b.support("A", "xy").support("E", "xy")
    path = write_model(b.build(), tmp_path / "crank.toml")
    code, out, err = run(capsys, "direct", path, "--set", "a1=3.5")
    assert code == 2 and out == "" and err.count("\n") == 1
    assert "a1 = 3.5 is out of reach: the assembly stops at a1 = " in err
    stop = float(err.split("stops at a1 = ")[1].split()[0])
    assert 3.0 - 1e-5 < stop <= 3.0 + 1e-12                  # |EA| + |AB| = 2 + 1
