"""The table formats a reviewer reads: integer seeds, one form of the links, per-scenario
values keyed by configuration and load set, copies and SHA-256 of the inputs."""

import hashlib
import json

import pandas as pd
import pytest

from placement.campaign import load_study
from placement.campaign.folder.outputs import prepare_output


def test_seed_is_an_integer_or_empty(mast_run):
    study, out, _ = mast_run
    raw = pd.read_csv(out / "placements.csv", dtype=str, keep_default_na=False)
    by_method = dict(zip(raw["method"], raw["seed"]))
    assert by_method["ga"] == "11"                        # the study's seed, as an integer
    assert by_method["greedy+swap"] == "" and by_method["reference"] == ""
    history = pd.read_csv(out / "history.csv", dtype=str, keep_default_na=False)
    ga = history[history["method"] == "ga"]
    assert ga["worst_scenario"].str.fullmatch(r"\d+").all()
    assert (history.loc[history["method"] != "ga", "worst_scenario"] == "").all()


def test_links_have_one_form_in_the_csv_and_the_summary(mast_run):
    _, out, result = mast_run
    placements = pd.read_csv(out / "placements.csv")
    summary = json.loads((out / "summary.json").read_text())
    csv_links = [json.loads(text) for text in placements["links"]]
    assert csv_links == [r["links"] for r in summary["results"]]
    assert csv_links == [list(r.links) for r in result.results]
    featured = placements[placements["featured"]].iloc[0]
    assert json.loads(featured["links"]) == summary["featured"]["links"]


def test_per_scenario_values_are_keyed_by_configuration_and_load_set(mast_run):
    _, out, result = mast_run
    summary = json.loads((out / "summary.json").read_text())
    scenarios = pd.read_csv(out / "scenarios.csv")
    for r, s in zip(result.results, summary["results"]):
        keyed = s["beta_per_scenario"]
        rows = scenarios[(scenarios["method"] == r.method) & (scenarios["u"] == r.u)]
        assert list(keyed) == list(dict.fromkeys(rows["configuration"]))
        for _, row in rows.iterrows():
            assert keyed[row["configuration"]][row["load_set"]] == row["beta"]
        assert sum(len(v) for v in keyed.values()) == len(rows) == 8


def test_inputs_are_copied_with_their_sha256(mast_run):
    study, out, _ = mast_run
    inputs = json.loads((out / "summary.json").read_text())["inputs"]
    assert set(inputs) == {"mast_tiny.toml", "mast6.toml"}
    for name, entry in inputs.items():
        original = (study.parent / name).read_bytes()
        copy = out / entry["copy"]
        assert copy.read_bytes() == original
        assert entry["sha256"] == hashlib.sha256(original).hexdigest()
    # the copied study reads as it is: its model is the copy beside it
    copied = load_study(out / inputs["mast_tiny.toml"]["copy"])
    assert copied.model.source == str(out / inputs["mast6.toml"]["copy"])


def test_force_removes_the_copies_and_the_page(mast_run, tmp_path):
    _, out, _ = mast_run
    folder = tmp_path / "old"
    (folder / "inputs" / "models").mkdir(parents=True)
    (folder / "inputs" / "models" / "m.toml").write_text("x")
    (folder / "report.html").write_text("<html>")
    keep = folder / "notes.txt"
    keep.write_text("mine")
    from placement.errors import OutputError
    with pytest.raises(OutputError, match="use --force"):
        prepare_output(folder, {"s": "h"})
    ckpt, _ = prepare_output(folder, {"s": "h"}, force=True)
    # nothing is removed until the run saves its first product (issue 13's folder rule)
    assert (folder / "inputs").exists() and (folder / "report.html").exists()
    ckpt.save_json("configurations", {})
    assert not (folder / "inputs").exists() and not (folder / "report.html").exists()
    assert keep.read_text() == "mine"
