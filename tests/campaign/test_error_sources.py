"""The error sources end to end: the README's example commands, a campaign with groups, a
random load set of the study's own and ``robust = "one-failure"``, and the bundled mast
studies' committed outputs re-evaluated."""

from __future__ import annotations

import json
import re
import shlex
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from placement.campaign import load_study, run_campaign
from placement.errors import StudyError
from placement.search import Problem, build_scenarios
from vgtcli import main
from vgtcore import Statics, correct, load_model, model_to_dict
from vgtcore.correction.random_errors import expected_correction, monte_carlo
from vgtexamples.models import warren

from repo import ROOT

MAST = ROOT / "studies" / "models" / "mast12.toml"


def readme_commands() -> list[list[str]]:
    """The vgt commands of the README's block on the bundled mast."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    block = re.search(r"On the bundled 12-bay mast.*?```bash\n(.*?)```", text, re.S).group(1)
    return [shlex.split(line.split("#")[0])[1:] for line in block.splitlines()
            if line.startswith("vgt ")]


def run(capsys, argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_readme_example_runs_and_its_numbers_are_the_library_s(capsys, monkeypatch):
    monkeypatch.chdir(ROOT)
    commands = readme_commands()
    assert [c[0] for c in commands] == ["static", "static", "correct", "correct", "search"]
    for argv in commands:
        code, out, err = run(capsys, argv)
        assert code == 0 and out and not err, argv
    model = load_model(MAST)
    statics = Statics(model)
    code, out, _ = run(capsys, commands[0] + ([] if "--json" in commands[0] else ["--json"]))
    data = json.loads(out)
    np.testing.assert_allclose([data["axial_forces"][r] for r in model.rod_ids],
                               statics.case_axial_forces("sun"), rtol=1e-12, atol=1e-9)
    code, out, _ = run(capsys, commands[2] + ["--json"])
    data = json.loads(out)
    ref = expected_correction(statics, {"fabrication": 1.0}, ["r7", "r47"])
    assert data["beta"] == pytest.approx(ref.beta, rel=1e-12)
    mc = data["monte_carlo"]
    assert abs(mc["beta"] - ref.beta) <= 3 * mc["standard_error"]
    code, out, _ = run(capsys, commands[3] + ["--json"])
    legs = [model.rod_ids[i] for i in model.groups["legs"]]
    assert json.loads(out)["beta"] == pytest.approx(
        correct(statics, "sun", legs, "points").beta, rel=1e-9, abs=1e-14)
    code, out, _ = run(capsys, commands[4] + ["--json"])
    data = json.loads(out)
    assert data["robust"] == "one-failure"
    assert data["objective"] == pytest.approx(max(data["failures"]["lost"].values()), rel=1e-12)
    assert data["failures"]["intact"] <= data["objective"]


def small_study(tmp_path: Path, robust: str) -> Path:
    d = model_to_dict(warren(bays=4))
    d["defaults"] = {"alpha": 1.2e-5}
    d["groups"] = {"chords": [f"{c}{i}" for c in "BT" for i in range(4)]}
    d["loads"].append({"name": "hot", "temperature": {"chords": 30.0}})
    (tmp_path / "w.json").write_text(json.dumps(d))
    (tmp_path / "s.toml").write_text(f'''
model = "w.json"
links = [2, 3]
methods = ["exhaustive", "bnb", "ga"]
robust = "{robust}"
candidates = {{ kinds = ["rod"], exclude = ["chords"] }}
monte_carlo = {{ samples = 400 }}
loads = ["F1", "hot",
         {{ name = "fab", kind = "random", length_sigma = {{ default = 1e-4, chords = 2e-4 }} }}]
[ga]
population = 20
generations = 15
''')
    return tmp_path / "s.toml"


def test_campaign_with_random_set_groups_and_one_failure(tmp_path):
    study = load_study(small_study(tmp_path, "one-failure"))
    assert not set(study.candidates) & set(study.model.groups["chords"].tolist())
    result = run_campaign(study, output=tmp_path / "out", quiet=True, n_jobs=1)
    out = tmp_path / "out"
    placements = pd.read_csv(out / "placements.csv")
    failures = pd.read_csv(out / "failures.csv", keep_default_na=False)
    randoms = pd.read_csv(out / "random_errors.csv")
    links = pd.read_csv(out / "links.csv")
    summary = json.loads((out / "summary.json").read_text())
    assert summary["robust"] == "one-failure" and "fab" in summary["random_load_sets"]
    for u in (2, 3):                                   # exhaustive = bnb = GA
        values = placements[placements.u == u].set_index("method")["objective"]
        assert values["bnb"] == pytest.approx(values["exhaustive"], rel=1e-12)
        assert values["ga"] == pytest.approx(values["exhaustive"], rel=1e-12)
    model = study.model
    statics = Statics(model)
    for r in result.results:
        rows = failures[(failures.method == r.method) & (failures.u == r.u)]
        lost = rows[rows.lost != ""].set_index("lost")["objective"]
        assert r.objective == pytest.approx(lost.max(), rel=1e-12)
        for link in r.links:                          # each loss re-solved by the direct formulas
            rest = [x for x in r.links if x != link]
            betas = [correct(statics, "F1", rest).beta, correct(statics, "hot", rest).beta,
                     expected_correction(statics, {"fab": 1.0}, rest).beta]
            assert lost[link] == pytest.approx(max(betas), rel=1e-9)
        row = randoms[(randoms.method == r.method) & (randoms.u == r.u)].iloc[0]
        ref = expected_correction(statics, {"fab": 1.0}, list(r.links))
        assert row["beta"] == pytest.approx(ref.beta, rel=1e-9)
        mc = monte_carlo(statics, {"fab": 1.0}, list(r.links), samples=400,
                         seed=np.random.SeedSequence([study.seed, r.u, 2]))
        assert row["mc_beta"] == pytest.approx(mc.beta, rel=1e-12)
        std = links[(links.method == r.method) & (links.u == r.u) & (links.load_set == "fab")]
        expected = dict(zip(ref.links, ref.stroke_std))
        np.testing.assert_allclose(std["sd_stroke_m"], [expected[x] for x in std["link"]],
                                   rtol=1e-8)


def test_study_refuses_bad_error_keys(tmp_path):
    path = small_study(tmp_path, "one-failure")
    text = path.read_text()
    for old, new, message in [
        ('robust = "one-failure"', 'robust = "two"', "robust: expected one of none, one-failure"),
        ('exclude = ["chords"]', 'exclude = ["nope"]', "unknown rod \"nope\""),
        ("default = 1e-4,", "default = -1e-4,", "must not be negative"),
        ('name = "fab"', 'name = "hot"', "is a load case of"),
        ("samples = 400", "samples = 1", "monte_carlo.samples: expected an integer >= 2"),
    ]:
        path.write_text(text.replace(old, new))
        with pytest.raises(StudyError) as err:
            load_study(path)
        assert message in str(err.value) and "\n" not in str(err.value), message


@pytest.mark.parametrize("name", ["mast_thermal", "mast_thermal_one_failure"])
def test_bundled_mast_studies_outputs_are_their_placements_values(name):
    """The committed placements.csv of each mast study re-evaluated from the study file."""
    study = load_study(ROOT / "studies" / f"{name}.toml")
    folder = ROOT / "results" / name
    placements = pd.read_csv(folder / "placements.csv")
    sc = build_scenarios(study.model, loads={ls.name: ls.cases for ls in study.loads},
                         objective=study.objective, candidates=[study.model.rod_ids[i]
                                                                for i in study.candidates],
                         n_jobs=1)
    for u, group in placements.groupby("u"):
        objective = Problem(sc, int(u), study.aggregate, robust=study.robust).objective()
        X = np.sort(np.stack([sc.positions(json.loads(links)) for links in group["links"]]), axis=1)
        np.testing.assert_allclose(objective(X), group["objective"], rtol=1e-9)
    failures = pd.read_csv(folder / "failures.csv", keep_default_na=False)
    assert set(failures.method) == set(placements.method)
    assert (pd.read_csv(folder / "random_errors.csv")["load_set"] == "fabrication").all()
