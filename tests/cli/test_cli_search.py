"""``vgt search``: JSON output agrees with the API; bad requests exit with code 2 and one line."""

import json

import pytest

from placement.search import Problem, search
from placement.search.scenarios import build_scenarios
from vgtcli import main
from vgtcore import load_model, model_from_dict, model_to_dict

from repo import ROOT

WARREN8 = ROOT / "studies" / "models" / "warren8.toml"


def run(capsys, *argv):
    code = main(["search", *map(str, argv)])
    out, err = capsys.readouterr()
    return code, out, err


def test_json_output_matches_the_api(capsys):
    code, out, err = run(capsys, WARREN8, "-u", 2, "--objective", "points", "--method",
                         "exhaustive", "--n-jobs", 1, "--json", "--quiet")
    assert code == 0 and err == ""
    got = json.loads(out)
    assert set(got) == {"method", "u", "links", "objective", "lower_bound", "gap",
                        "per_scenario", "worst", "evaluations", "seconds"}
    assert got["lower_bound"] == got["objective"] and got["gap"] == 0      # exhaustive proves it
    model = load_model(WARREN8)
    ref = search(Problem(build_scenarios(model, objective="points", n_jobs=1), 2), "exhaustive",
                 n_jobs=1)
    assert got["method"] == "exhaustive" and got["u"] == 2
    assert got["links"] == sorted(got["links"]) == list(ref.links)
    assert got["objective"] == pytest.approx(ref.objective, rel=1e-14)
    assert list(got["per_scenario"]) == list(model.load_names)
    assert max(got["per_scenario"].values()) == pytest.approx(got["objective"], rel=1e-14)
    assert got["evaluations"] == 528 and got["seconds"] >= 0


def test_candidates_seed_backend_and_text_output(capsys):
    args = (WARREN8, "-u", 2, "--method", "ga", "--seed", 4, "--candidates", "b1,b2,t3,d3,d6",
            "--backend", "threading", "--n-jobs", 2)
    code, out, _ = run(capsys, *args, "--json")
    first = json.loads(out)
    assert code == 0 and set(first["links"]) <= {"b1", "b2", "t3", "d3", "d6"}
    _, again, _ = run(capsys, *args, "--json")
    assert json.loads(again)["links"] == first["links"]
    code, text, _ = run(capsys, WARREN8, "-u", 1, "--method", "greedy")
    assert code == 0 and "links" in text and "beta F1+F2" in text


def write(tmp_path, data, name="m.toml"):
    path = tmp_path / name.replace(".toml", ".json")
    path.write_text(json.dumps(data))
    return path


@pytest.mark.parametrize("argv, message", [
    (["-u", 34], "u = 34 active links is out of range"),
    (["-u", 0], "u = 0 active links is out of range"),
    (["-u", 2, "--candidates", "b1,nope"], "unknown rod 'nope'"),
    (["-u", 2, "--candidates", "b1,,b2"], "--candidates"),
    (["-u", 2, "--method", "anneal"], "invalid choice"),
    (["-u", 2, "--scheduler", "tcp://127.0.0.1:1"], "needs the dask backend"),
])
def test_bad_requests_exit_2_with_one_line(capsys, argv, message):
    code, out, err = run(capsys, WARREN8, *argv)
    assert code == 2 and out == ""
    assert message in err and err.count("\n") == 1


def test_model_without_loads_or_with_singular_K(capsys, tmp_path):
    data = model_to_dict(load_model(WARREN8))
    data["loads"] = []
    code, _, err = run(capsys, write(tmp_path, data), "-u", 2)
    assert code == 2 and "no load cases" in err and err.count("\n") == 1
    data = model_to_dict(load_model(WARREN8))
    data["rods"] = [r for r in data["rods"] if r["id"] != "d4"]    # a mechanism
    path = write(tmp_path, data, "mech.toml")
    model_from_dict(data)                                           # the file itself is valid
    code, _, err = run(capsys, path, "-u", 2)
    assert code == 2 and "configuration 'm0'" in err and "mechanism" in err
    assert err.count("\n") == 1


def test_method_options_go_through_the_methods_schema(capsys):
    """``--option`` values are the method's Options fields: the same answer as the API, and
    the same checks (a bad value or name is one line, exit 2)."""
    code, out, err = run(capsys, WARREN8, "-u", 2, "--method", "ga", "--seed", 3, "--json",
                         "--option", "population=24", "--option", "generations=12",
                         "--option", "crossover=two_points", "--option", "descent=false")
    assert code == 0, err
    ref = search(Problem(build_scenarios(load_model(WARREN8), n_jobs=1), 2), "ga", seed=3,
                 population=24, generations=12, crossover="two_points", descent=False)
    got = json.loads(out)
    assert got["links"] == list(ref.links) and got["evaluations"] == ref.evaluations
    for option, fault in (("population=1", "ga.population: expected an integer >= 2, got 1"),
                          ("local=1.5", "ga.local: expected a probability in [0, 1], got 1.5"),
                          ("populaton=3", "unknown option 'populaton'")):
        code, out, err = run(capsys, WARREN8, "-u", 2, "--option", option)
        assert code == 2 and out == "" and len(err.strip().splitlines()) == 1 and fault in err
