"""Refinement maximizes exactly the value the search minimizes, in every combination the
search has: the worst single link failure (``robust = "one-failure"``), force limits (the
bounded correction), the residual measure with a requirement, a random load set (the pooled
ratio of expectations), and a random set under one-failure. On the tilting mast, over a box sampled
by four Sobol' points (the worst configuration of each sampled choice lies between them, at a corner
of the box), every number refinement reports is checked against the value computed directly: the
direct position problem at the point, then ``vgtcore.correct`` link set by link set (each link
dropped and the correction solved again for one-failure, the bounded correction with the
limits, its energy after for the residual) or ``expected_correction`` for the random set —
on a dense grid of the box plus a local maximization from its worst point."""

import json
import tomllib

import numpy as np
import pandas as pd
import pytest
from scipy.optimize import minimize

import placement.campaign.phases.refine as refine_module
from placement.campaign.runner import run_campaign
from placement.campaign.study.reader import study_from_dict
from vgtcore import Statics, correct, solve_direct
from vgtcore.correction.random_errors import expected_correction

from repo import ROOT

STUDY = ROOT / "studies" / "tilting_mast.toml"
BOX = {"a1": [1.0, 1.3], "a2": [1.12, 1.3]}
REFINE = {"rounds": 2, "starts": 2, "tol": 1e-6, "probe": 16, "check": 16}
#: what each combination adds to the tilting mast's study (the random set over a box whose
#: worst corner the probes lead to: over a2 up to 1.3 its value has a second, narrow peak)
COMBINATIONS = {
    "one-failure": {"robust": "one-failure"},
    "limits": {"limits": {"max_force": 150.0}},
    "residual": {"measure": "residual", "require": 1e-4},
    "random": {"loads": ["down_right", {"name": "fab", "kind": "random", "length_sigma": 2e-4}],
               "box": {"a1": [1.0, 1.3], "a2": [1.12, 1.2]}},
    "random one-failure": {"loads": ["down_right", {"name": "fab", "kind": "random",
                                                    "length_sigma": 2e-4}],
                           "robust": "one-failure", "box": {"a1": [1.0, 1.3],
                                                            "a2": [1.12, 1.2]}},
}
TIMING = ("seconds", "compute_seconds", "resumed")


def study_of(name: str):
    data = tomllib.loads(STUDY.read_text(encoding="utf-8"))
    extra = dict(COMBINATIONS[name])
    box = extra.pop("box", BOX)
    data.update(name=f"tilting_mast_{name.replace('-', '_').replace(' ', '_')}", refine=REFINE,
                configurations={"sampling": "sobol", "n": 4, "seed": 1, "box": box}, **extra)
    return study_from_dict(data, STUDY, in_memory=True)


@pytest.fixture(scope="module", params=list(COMBINATIONS))
def refined(request, tmp_path_factory):
    study = study_of(request.param)
    out = tmp_path_factory.mktemp(request.param.replace(" ", "_")) / "out"
    result = run_campaign(study, output=out, quiet=True, plots=False)
    return request.param, study, result, out


# -- the value, directly ---------------------------------------------------------------------

def pieces(study, lengths, links) -> list[tuple[float, float, str, str]]:
    """(value, β, load set, lost link or "") of every piece of the value of ``links`` at the
    actuator lengths: the direct position problem from the model's own geometry, then the
    correction's own formulas load set by load set (and link set by link set)."""
    model, box = study.model, study.configurations.box
    lengths = np.clip(lengths, box.lower, box.upper)       # a configuration's: round-off out
    statics = Statics(model.with_coords(solve_direct(model, dict(zip(("a1", "a2"),
                                                                     lengths))).x))
    lost = [""] if study.robust == "none" else list(links)
    out = []
    for k in lost:
        S = [link for link in links if link != k]
        for ls in study.loads:
            if any(model.load_case(c).random for c in ls.cases):
                r = expected_correction(statics, dict(ls.cases), S)       # E[v] / E[V]
            else:
                r = correct(statics, dict(ls.cases), S, limits=study.limits.resolved)
            value = r.beta if study.measure == "ratio" else r.energy_after   # J
            out.append((value, r.beta, ls.name, k))
    return out


def value(study, lengths, links) -> tuple[float, float, str, str]:
    """The worst piece (the first on ties, as the objective takes it)."""
    found = pieces(study, lengths, links)
    return found[int(np.argmax([p[0] for p in found]))]


def worst_over_the_box(study, links, n: int = 9) -> tuple[float, float]:
    """(the worst of an n × n grid of the box, the local maximum from there)."""
    box = study.configurations.box
    levels = [np.linspace(lo, hi, n) for lo, hi in zip(box.lower, box.upper)]
    grid = np.array([[value(study, (a, b), links)[0] for b in levels[1]] for a in levels[0]])
    i, j = np.unravel_index(np.argmax(grid), grid.shape)
    res = minimize(lambda q: -value(study, q, links)[0], [levels[0][i], levels[1][j]],
                   method="L-BFGS-B", bounds=list(zip(box.lower, box.upper)))
    return float(grid.max()), max(float(-res.fun), float(grid.max()))


def close(a, b, rel=1e-9):
    return a == pytest.approx(b, rel=rel, abs=1e-12)


# -- the tests -------------------------------------------------------------------------------

def test_refinement_finds_the_worst_of_the_value_the_search_minimizes(refined):
    name, study, result, out = refined
    row = pd.read_csv(out / "refinement.csv").iloc[0]
    links = json.loads(row["sampled_links"])
    grid, worst = worst_over_the_box(study, links)
    # the samples missed it: the sampled choice is worse between them ...
    assert worst > row["sampled_objective"] + 10 * REFINE["tol"], name
    assert row["added"] >= 1
    # ... and refinement found how much (one-failure once reported the intact value here,
    # below the sampled objective of the one-failure value)
    assert row["sampled_worst"] >= row["sampled_objective"]
    assert row["sampled_worst"] >= grid * (1 - 1e-12)
    assert row["sampled_worst"] == pytest.approx(worst, rel=1e-7)


def test_every_value_refinement_reports_is_the_direct_one(refined):
    name, study, result, out = refined
    row = pd.read_csv(out / "refinement.csv").iloc[0]
    sampled, chosen = (json.loads(row[k]) for k in ("sampled_links", "refined_links"))
    # the maximizations of round 1 climbed the sampled choice's value
    tasks = [t for t in result.refinement.rounds[0]["tasks"] if t["value"] is not None]
    assert tasks
    for t in tasks:
        v, beta, load, lost = value(study, t["lengths"], sampled)
        assert close(t["value"], v) and close(t["beta"], beta), (name, t)
        assert t["worst_load"] == load and (t["worst_lost"] or "") == lost
    # the check evaluated the same value
    check = pd.read_csv(out / "check.csv", keep_default_na=False)
    column = "beta" if study.measure == "ratio" else "residual_J"
    assert list(check.columns[-2:]) == (["load_set", "lost_link"] if study.robust != "none"
                                        else [column, "load_set"])
    for choice, links in (("sampled", sampled), ("refined", chosen)):
        rows = check[(check["choice"] == choice) & (check["status"] == "ok")].head(4)
        for _, r in rows.iterrows():
            v, beta, load, lost = value(study, (r["length_a1_m"], r["length_a2_m"]), links)
            assert close(float(r[column]), v) and close(float(r["beta"]), beta), (name, r)
            assert r["load_set"] == load and r.get("lost_link", "") == lost
    worst = check[(check["choice"] == "refined") & (check["status"] == "ok")][column].max()
    assert close(row["check_worst"], worst)
    assert row["check_passed"] == (worst <= row["refined_objective"] + REFINE["tol"])
    # the refined objective is the refined choice's value over every configuration, the
    # added ones included, and the tables after refinement are of it
    configs = pd.read_csv(out / "configurations.csv")
    assert (configs["source"] == "refined").sum() == result.summary["refinement"]["added"]
    direct = max(value(study, q, chosen)[0]
                 for q in configs[["length_a1_m", "length_a2_m"]].to_numpy())
    assert close(row["refined_objective"], direct)
    placements = pd.read_csv(out / "placements.csv")
    assert close(placements.loc[placements["u"] == 2, "objective"].min(), direct)
    if study.require is not None:                     # judged on the refined results
        requirement = result.summary["requirement"]
        assert result.summary["required"] is None and direct > study.require
        assert f"{direct:.4g} J" in requirement["message"]


def test_a_refinement_with_a_random_set_resumes_to_the_same_numbers(tmp_path, monkeypatch):
    """Interrupted after round 1's maximizations, resumed with another n_jobs: the same
    tables as a run in one go (a random set with refine used to fail only after the
    searches, leaving a checkpoint that --resume failed on again)."""
    study = study_of("random")
    run_campaign(study, output=tmp_path / "once", quiet=True, plots=False)
    out = tmp_path / "out"
    real = refine_module.precompute

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt
    monkeypatch.setattr(refine_module, "precompute", interrupted)
    with pytest.raises(KeyboardInterrupt):
        run_campaign(study, output=out, quiet=True, plots=False)
    assert (out / ".checkpoint" / "refine_r1.json").is_file()
    monkeypatch.setattr(refine_module, "precompute", real)
    run_campaign(study, output=out, quiet=True, plots=False, n_jobs=2, resume=True)
    for table in ("placements.csv", "configurations.csv", "check.csv", "refinement.csv",
                  "history.csv", "random_errors.csv"):
        a, b = pd.read_csv(tmp_path / "once" / table), pd.read_csv(out / table)
        keep = [c for c in a.columns if c not in TIMING]
        pd.testing.assert_frame_equal(a[keep], b[keep], check_exact=True, obj=table)
