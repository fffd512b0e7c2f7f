"""Refinement: on the tilting mast a 3 × 3 grid misses the worst configuration of its optimal
pair of links; a dense grid (solved point by point, β of every pair by the closed-form 2 × 2
inverse, independently of the campaign) shows it, refinement finds it, and the pair it
chooses is better in the true worst case. Resume in the middle of a refinement, with another
n_jobs, ends with the same numbers."""

import itertools
import json
import os
import shutil
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import placement.campaign.phases.refine as refine_module
from placement.campaign.phases.workspace import INTACT, maximize
from placement.campaign.runner import run_campaign
from placement.campaign.study.reader import load_study
from vgtcli import main
from vgtcore import Influence, Statics
from vgtcore.errors import ConvergenceError, SingularStructureError
from vgtcore.model import load_model, model_to_dict
from vgtcore.position import solve_direct
from vgtexamples.models import tilting_mast

from repo import ROOT

STUDY = ROOT / "studies" / "tilting_mast.toml"
#: the dense grid: 33 levels per actuator, the 3 × 3 grid's levels among them (0, 16, 32)
DENSE = 33
TIMING = ("seconds", "compute_seconds", "resumed")


def dense_beta(model):
    """β (33, 33, pairs) of every pair of candidate rods, worst over the load sets, NaN where
    the setting cannot be assembled; the pairs (rod ids)."""
    a1 = np.linspace(0.9, 1.3, DENSE)
    a2 = np.linspace(0.92, 1.3, DENSE)
    rods = model.rods_of_kind("rod")
    pairs = np.array(list(itertools.combinations(range(rods.size), 2)))
    out = np.full((DENSE, DENSE, len(pairs)), np.nan)
    for i, j in itertools.product(range(DENSE), range(DENSE)):
        try:
            conf = model.with_coords(solve_direct(model, {"a1": a1[i], "a2": a2[j]}).x)
            statics = Statics(conf)
        except (ConvergenceError, SingularStructureError):
            continue
        f = Influence(statics, rods, {l: conf.load_vector(l) for l in conf.load_names}).energy_form
        p, q = pairs[:, 0], pairs[:, 1]
        a, b, c = f.Phi[p, p], f.Phi[p, q], f.Phi[q, q]
        gp, gq = f.g[:, p], f.g[:, q]
        reduction = (c * gp ** 2 - 2 * b * gp * gq + a * gq ** 2) / (a * c - b * b)
        out[i, j] = (1 - reduction / f.twoV[:, None]).max(axis=0)
    names = [tuple(sorted((model.rod_ids[rods[p]], model.rod_ids[rods[q]]))) for p, q in pairs]
    return out, names


@pytest.fixture(scope="module")
def dense():
    return dense_beta(tilting_mast())


@pytest.fixture(scope="module")
def refined(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("refine")
    result = run_campaign(STUDY, output=tmp / "out", quiet=True)
    return result, tmp / "out"


def pair_index(names, links):
    return names.index(tuple(sorted(links)))


def test_the_bundled_model_file_is_the_generator():
    bundled = load_model(STUDY.parent / "models" / "tilting_mast.json")
    assert model_to_dict(bundled) == {**model_to_dict(tilting_mast()),
                                      "description": bundled.description}
    # what studies/models/README.md says of it
    assert (bundled.n_nodes, bundled.n_dofs, bundled.n_rods) == (12, 24, 21)
    assert [bundled.rod_ids[i] for i in bundled.rods_of_kind("actuator")] == ["a1", "a2"]
    assert bundled.free_dofs.size == 18 and bundled.rods_of_kind("rod").size == 19


@pytest.mark.slow
def test_a_3x3_grid_misses_the_worst_configuration_of_its_optimal_pair(dense, refined):
    beta, names = dense
    grid = beta[np.ix_([0, 16, 32], [0, 16, 32])].reshape(9, -1)
    grid = grid[~np.isnan(grid).any(axis=1)]                      # the 7 settings reached
    assert len(grid) == 7
    grid_worst, true_worst = grid.max(axis=0), np.nanmax(beta.reshape(-1, len(names)), axis=0)
    on_grid = int(np.argmin(grid_worst))
    truly = int(np.argmin(true_worst))
    assert names[on_grid] == ("leg", "tr") and names[truly] == ("leg", "tl")
    # the grid's choice is worse between the grid points than anywhere on the grid ...
    assert true_worst[on_grid] > grid_worst[on_grid] + 0.04
    # ... and worse there than the true optimum anywhere
    assert true_worst[on_grid] > true_worst[truly] + 0.03
    # the campaign's exhaustive search on the grid chose the same pair, with the same value
    summary = json.loads((refined[1] / "summary.json").read_text())
    before = summary["refinement"]["per_u"][0]["before"]
    assert tuple(before["links"]) == names[on_grid]
    assert before["objective"] == pytest.approx(grid_worst[on_grid], abs=1e-9)


def test_refinement_finds_it_and_chooses_a_pair_better_in_the_true_worst_case(dense, refined):
    beta, names = dense
    true_worst = np.nanmax(beta.reshape(-1, len(names)), axis=0)
    result, out = refined
    d = result.summary["refinement"]["per_u"][0]
    on_grid = pair_index(names, d["before"]["links"])
    chosen = pair_index(names, d["after"]["links"])
    # the worst configuration of the grid's choice: found (at least as bad as on the dense
    # grid, and not worse than the truth by more than the dense grid's resolution)
    assert d["sampled_choice_worst"] >= true_worst[on_grid] - 1e-6
    assert d["sampled_choice_worst"] == pytest.approx(true_worst[on_grid], abs=2e-3)
    worst_added = max(d["added"], key=lambda a: a["beta"])
    assert worst_added["beta"] == pytest.approx(d["sampled_choice_worst"], abs=1e-9)
    # exhaustive on the refined set chooses the pair that is best in the true worst case
    assert chosen == int(np.argmin(true_worst))
    assert true_worst[chosen] < true_worst[on_grid] - 0.03
    assert d["after"]["objective"] == pytest.approx(true_worst[chosen], abs=2e-3)
    # the check on an independent denser sample finds nothing worse beyond tol
    assert d["check"]["passed"] and d["check"]["worst"] <= d["after"]["objective"] + 1e-4
    assert result.summary["refinement"]["converged"]


def test_a_maximization_ends_at_a_local_maximum():
    model = tilting_mast()
    study = load_study(STUDY)
    rods = study.candidates
    positions = np.searchsorted(rods, model.rod_indices(["leg", "tr"]))
    box = study.configurations.box
    start = solve_direct(model, {"a1": 1.1, "a2": 1.3}).x
    best = maximize(study, rods, positions, (INTACT, 1), box.unit([1.1, 1.3]), start, 30)
    q = np.asarray(best["lengths"])
    assert best["value"] == pytest.approx(best["beta"][1])

    def beta_at(lengths):       # directly: the direct problem and the correction's own formulas
        conf = model.with_coords(solve_direct(model, dict(zip(("a1", "a2"), lengths))).x)
        f = Influence(Statics(conf), model.rod_indices(["leg", "tr"]),
                      {l: conf.load_vector(l) for l in conf.load_names}).energy_form
        return f.beta([0, 1]).max()

    assert beta_at(q) == pytest.approx(best["value"], abs=1e-9)
    for step in itertools.product((-2e-3, 0.0, 2e-3), repeat=2):
        moved = np.clip(q + np.array(step), box.lower, box.upper)
        assert beta_at(moved) <= best["value"] + 1e-9


def png_size(path: Path):
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    return struct.unpack(">II", data[16:24])


def test_the_outputs_report_rounds_additions_check_and_cost(refined):
    result, out = refined
    summary = result.summary["refinement"]
    history = pd.read_csv(out / "history.csv")
    rows = history[history["method"] == "refine"]
    rounds = result.refinement.rounds
    assert len(rows) == sum(len(f["tasks"]) for f in rounds) == 4 * summary["rounds"]
    assert list(rows["generation"]) == [f["round"] for f in rounds for _ in f["tasks"]]
    added = [a["configuration"] for a in summary["per_u"][0]["added"]]
    assert sorted(rows.loc[rows["added"].astype(bool), "worst_configuration"]) == sorted(added)
    configs = pd.read_csv(out / "configurations.csv")
    refined_rows = configs[configs["source"] == "refined"]
    assert list(refined_rows["configuration"]) == added
    for a in summary["per_u"][0]["added"]:
        row = refined_rows[refined_rows["configuration"] == a["configuration"]].iloc[0]
        assert row["round"] == a["round"] and row["found_for_u"] == 2
        assert row["length_a1_m"] == pytest.approx(a["lengths"]["a1"], abs=1e-9)
    check = pd.read_csv(out / "check.csv")
    assert len(check) == 2 * summary["per_u"][0]["check"]["points"]
    refined_check = check[(check["choice"] == "refined") & (check["status"] == "ok")]
    assert refined_check["beta"].max() == pytest.approx(summary["per_u"][0]["check"]["worst"])
    cost = summary["cost"]
    probes = [f["probe"] for f in summary["per_round"]]
    assert all(p["points"] == 64 for p in probes)
    assert cost["direct_solves"] == rows["direct_solves"].sum() + sum(
        p["direct_solves"] for p in probes) + result.refinement.check["direct_solves"]
    usable = int((check["status"] == "ok").sum() / 2)
    assert cost["evaluations"] == (rows["evaluations"].sum()            # 1 placement a point
                                   + sum(p["points"] - p["unreachable"] for p in probes)
                                   + 2 * usable)                        # 2 choices
    assert cost["seconds"]["total"] > 0
    table = pd.read_csv(out / "refinement.csv")
    assert json.loads(table.loc[0, "refined_links"]) == summary["per_u"][0]["after"]["links"]
    for name in ("refinement.png", "workspace.png"):
        w, h = png_size(out / name)
        assert w > 300 and h > 200


def assert_same(a: Path, b: Path):
    for name in ("placements.csv", "scenarios.csv", "configurations.csv", "check.csv",
                 "refinement.csv", "links.csv"):
        fa, fb = pd.read_csv(a / name), pd.read_csv(b / name)
        keep = [c for c in fa.columns if c not in TIMING]
        pd.testing.assert_frame_equal(fa[keep], fb[keep], check_exact=True, obj=name)
    ha, hb = (pd.read_csv(d / "history.csv") for d in (a, b))
    keep = [c for c in ha.columns if c not in TIMING]
    pd.testing.assert_frame_equal(ha[keep], hb[keep], check_exact=True)


@pytest.mark.slow
def test_resume_in_the_middle_of_a_refinement_with_other_n_jobs(tmp_path, refined,
                                                                 monkeypatch):
    _, reference = refined
    out = tmp_path / "out"
    real = refine_module.precompute

    def interrupted(*args, **kwargs):               # after round 1's maximizations
        raise KeyboardInterrupt
    monkeypatch.setattr(refine_module, "precompute", interrupted)
    with pytest.raises(KeyboardInterrupt):
        run_campaign(STUDY, output=out, quiet=True, n_jobs=2)
    assert (out / ".checkpoint" / "refine_r1.json").is_file()
    monkeypatch.setattr(refine_module, "precompute", real)
    run_campaign(STUDY, output=out, quiet=True, n_jobs=1, resume=True)
    assert_same(reference, out)


def test_vgt_place_refine_turns_refinement_on(tmp_path, capsys, refined):
    shutil.copytree(STUDY.parent / "models", tmp_path / "models")
    text = STUDY.read_text().replace("refine = { rounds = 3, starts = 4, tol = 1e-4 }\n", "")
    (tmp_path / "plain.toml").write_text(text)
    assert load_study(tmp_path / "plain.toml").refine is None
    out = tmp_path / "out"
    assert main(["place", str(tmp_path / "plain.toml"), "--output", str(out), "--refine"]) == 0
    printed = capsys.readouterr().out
    assert "refined u = 2" in printed and "2 setting(s) skipped" in printed
    summary = json.loads((out / "summary.json").read_text())
    assert summary["refinement"]["options"]["rounds"] == 3          # the defaults
    # which are the bundled study's table: the same refinement, value for value
    pd.testing.assert_frame_equal(pd.read_csv(out / "refinement.csv"),
                                  pd.read_csv(refined[1] / "refinement.csv"), check_exact=True)
    (tmp_path / "mean.toml").write_text(text.replace('aggregate = "max"', 'aggregate = "mean"'))
    assert main(["place", str(tmp_path / "mean.toml"), "--output", str(tmp_path / "m"),
                 "--refine", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "--refine: refinement looks for the worst configuration" in err
    assert len(err.strip().splitlines()) == 1


def test_grid_worst_case_judges_the_grid_choice_over_the_refined_workspace(dense, refined,
                                                                           tmp_path):
    """studies/grid_worst_case.py: the grid's choice, judged where the refined study looked
    and from there by maximizations, is as bad as the dense grid says."""
    beta, names = dense
    true_worst = np.nanmax(beta.reshape(-1, len(names)), axis=0)
    shutil.copytree(STUDY.parent / "models", tmp_path / "models")
    text = STUDY.read_text().replace("refine = { rounds = 3, starts = 4, tol = 1e-4 }\n", "")
    (tmp_path / "grid.toml").write_text(text)
    run_campaign(tmp_path / "grid.toml", output=tmp_path / "grid", quiet=True)
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    done = subprocess.run([sys.executable, str(ROOT / "studies" / "grid_worst_case.py"),
                           str(tmp_path / "grid"), str(STUDY), str(refined[1]),
                           "--output", str(tmp_path / "judged.csv")],
                          capture_output=True, text=True, env=env)
    assert done.returncode == 0, done.stderr
    row = pd.read_csv(tmp_path / "judged.csv").iloc[0]
    on_grid = pair_index(names, json.loads(row["links"]))
    assert names[on_grid] == ("leg", "tr")
    grid = beta[np.ix_([0, 16, 32], [0, 16, 32])].reshape(9, -1)
    assert row["promised"] == pytest.approx(np.nanmax(grid[:, on_grid]), abs=1e-9)
    assert row["worst_found"] >= true_worst[on_grid] - 1e-6
    assert row["worst_found"] == pytest.approx(true_worst[on_grid], abs=2e-3)
