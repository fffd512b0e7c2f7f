"""Models and studies built in code: the builder against the file reader, writers that read
back to the same model and study, in-memory studies that campaigns hash and copy, run_study
against the CSV files, and the sweep's identities."""

import json
import tempfile

import numpy as np
import pandas as pd
import pytest

from placement import (
    StudyError,
    build_study,
    load_study,
    run_campaign,
    run_study,
    sweep,
    with_keys,
    write_study,
)
from placement.campaign import study_from_dict
from vgtcore import (
    ModelBuilder,
    ModelError,
    Statics,
    load_model,
    model_from_dict,
    model_to_dict,
    write_model,
)

from repo import MODELS

WARREN = MODELS / "warren8.toml"


def rebuilt(model):
    """The model rebuilt through ModelBuilder from its file form."""
    data = model_to_dict(model)
    b = ModelBuilder(model.name, dim=model.dim, description=data.get("description", ""))
    for node, xyz in data["nodes"].items():
        b.add_node(node, *xyz)
    for rod in data["rods"]:
        rod = dict(rod)
        b.add_rod(rod.pop("id"), *rod.pop("nodes"), **rod)
    for node, dirs in data["supports"].items():
        b.support(node, dirs)
    for case in data["loads"]:
        b.load_case(case["name"], case["forces"], case.get("gravity"))
    for p in data["precision_points"]:
        b.precision_point(p["node"], p["dofs"], p["weight"])
    return b.build()


@pytest.mark.parametrize("name", ["warren8", "vgt4", "fig7"])
def test_builder_gives_the_file_model(name, tmp_path):
    model = load_model(MODELS / f"{name}.toml")
    built = rebuilt(model)
    assert model_to_dict(built) == model_to_dict(model)
    for case in model.load_names:
        np.testing.assert_array_equal(Statics(built).displacements(case),
                                      Statics(model).displacements(case))
    for suffix in ("toml", "json"):
        back = load_model(write_model(built, tmp_path / f"m.{suffix}"))
        assert model_to_dict(back) == model_to_dict(model)


def test_builder_faults_are_the_readers_one_line_errors():
    b = ModelBuilder("frame", E=1e9, A=1e-4).add_node("A", 0, 0).add_node("B", 1, 0)
    with pytest.raises(ModelError, match=r"^frame: node 'A': added twice$"):
        b.add_node("A", 2, 2)
    b.add_rod("AB", "A", "C")
    with pytest.raises(ModelError) as info:
        b.build()
    assert str(info.value) == "frame: rod 'AB': unknown node 'C'"
    data = b.to_dict()
    data["rods"][0]["nodes"] = ["A", "C"]
    with pytest.raises(ModelError) as file_error:
        model_from_dict(data, source="frame")
    assert str(file_error.value) == str(info.value)


def small_study(**keys):
    return build_study(load_model(WARREN), links=[1, 2], objective="points",
                       methods=["exhaustive"], **keys)


def test_study_from_dict_runs_without_a_study_file(tmp_path):
    """The reported bug: run_campaign on study_from_dict(data, path) of a path that does not
    exist hashed the missing file; now the study is hashed from its serialized form."""
    data = {"model": str(WARREN), "links": 2, "objective": "points", "methods": ["exhaustive"]}
    study = study_from_dict(data, tmp_path / "never_written.toml")
    assert study.in_memory and not (tmp_path / "never_written.toml").exists()
    out = tmp_path / "out"
    result = run_campaign(study, output=out, quiet=True, plots=False)
    hashes = json.loads((out / "summary.json").read_text())
    assert hashes["study"] == "never_written" and result.results[0].u == 2
    again = load_study(out / "inputs" / "never_written.toml")        # the copy runs as it is
    rerun = run_campaign(again, output=tmp_path / "again", quiet=True, plots=False)
    assert rerun.results[0].links == result.results[0].links
    assert rerun.results[0].objective == result.results[0].objective


def test_in_memory_study_equals_its_file_form(tmp_path):
    study = small_study(loads=["F1", "1.5*F1+F2"])
    memory = run_study(study)
    path = write_study(study, tmp_path / "s" / "warren_study.toml")
    assert (path.parent / f"{study.name}.model.toml").is_file()
    from_file = run_study(load_study(path), output=tmp_path / "out")
    pd.testing.assert_frame_equal(memory.best, from_file.best)
    keep = ["method", "u", "scenario", "configuration", "load_set", "beta"]
    pd.testing.assert_frame_equal(memory.tables["scenarios"][keep],
                                  from_file.tables["scenarios"][keep])
    # the DataFrames are the CSV files, value for value
    on_disk = pd.read_csv(tmp_path / "out" / "links.csv")
    np.testing.assert_array_equal(on_disk["force_N"], from_file.tables["links"]["force_N"])
    # best per u is the minimum over the methods of placements.csv
    table = from_file.placements[from_file.placements["method"] != "reference"]
    assert from_file.best["objective"].tolist() == table.groupby("u")["objective"].min().tolist()
    assert from_file.scenario_set.n_scenarios == 2


def test_resume_hashes_the_serialized_study(tmp_path):
    study = small_study()
    out = tmp_path / "out"
    run_campaign(study, output=out, quiet=True, plots=False)
    # a changed in-memory study is refused on resume, like a changed study file
    (out / ".checkpoint").mkdir()
    from placement.campaign.folder.outputs import Checkpoint
    from placement.campaign.study.builder import input_digests
    digests = input_digests(study)
    Checkpoint(out).save_json("study", {"study": next(iter(digests)), "hashes": digests})
    changed = with_keys(study, links=[1, 3])
    from placement import OutputError
    with pytest.raises(OutputError, match="changed since the checkpoint"):
        run_campaign(changed, output=out, quiet=True, resume=True)
    assert input_digests(study) == input_digests(small_study())      # stable form


def test_with_keys_and_errors_are_one_line():
    study = small_study()
    wider = with_keys(study, links=[1, 4], candidates={"kinds": ["rod"], "exclude": ["b5"]})
    assert wider.links == (1, 2, 3, 4) and "b5" not in [study.model.rod_ids[i]
                                                       for i in wider.candidates]
    with pytest.raises(StudyError) as info:
        with_keys(study, methods=["annealing"])
    assert "methods[0]: expected one of ga" in str(info.value)
    assert "\n" not in str(info.value)
    with pytest.raises(StudyError, match="reduced: no such file \"nope.toml\""):
        build_study(load_model(WARREN), reduced="nope.toml", base=tempfile.gettempdir())


def test_run_study_without_output_leaves_nothing(tmp_path, monkeypatch):
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    result = run_study(small_study())
    assert list(tmp_path.iterdir()) == [] and result.output is None
    assert set(result.tables) >= {"placements", "scenarios", "coordinates", "links"}


def test_sweep_identities():
    """β of the energy objective is scale-free: scaling every area scales K, Φ, g and 2V
    alike (loads without gravity), so a sweep over a uniform factor gives one answer; and
    each row is the minimum of an independent exhaustive loop over vgtcore.correct."""
    base = load_model(WARREN)

    def make(scale):
        data = model_to_dict(base)
        for rod in data["rods"]:
            rod["A"] *= scale
        data["loads"] = [c for c in data["loads"] if c["name"] != "F1+F2"]
        return build_study(model_from_dict(data, source="scaled"), name="scaled",
                           links=[1, 2], methods=["exhaustive"])

    frame = sweep(make, {"scale": [0.5, 1.0, 3.0]})
    assert len(frame) == 6 and list(frame.columns[:2]) == ["scale", "u"]
    for _u, part in frame.groupby("u"):
        np.testing.assert_allclose(part["objective"], part["objective"].iloc[0], rtol=1e-10)
    from itertools import combinations

    from vgtcore import correct
    model = make(1.0).model
    statics = Statics(model)
    best = min(max(correct(statics, c, pair).beta for c in model.load_names)
               for pair in combinations(model.rod_ids, 2))
    assert frame[frame["u"] == 2]["objective"].iloc[0] == pytest.approx(best, rel=1e-9)
    with pytest.raises(StudyError, match="not a Study"):
        sweep(lambda scale: None, {"scale": [1.0]})
