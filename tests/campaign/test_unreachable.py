"""Settings that cannot be assembled: the position sequences skip them when asked, a campaign
probes every setting before any placement work (``unreachable = "error" | "skip"``), and a
run that fails before its first checkpoint leaves its output folder as it found it.

Which settings of the tilting mast are out of reach is known in closed form: the rigid leg
G3-B2 and the actuator a2 = |G2 B2| fix B2 (two circles), and B1 must lie at |B1 B2| = 0.8
from B2 and at a1 from G1, which needs |a1 − 0.8| ≤ |G1 B2| ≤ a1 + 0.8."""

import json
import math
import shutil

import numpy as np
import pandas as pd
import pytest

from placement.campaign.runner import run_campaign
from vgtcli import main
from vgtcore.errors import ConvergenceError
from vgtcore.model import load_model
from vgtcore.position import (
    DirectProblem,
    solve_direct,
    solve_direct_sequence,
    solve_inverse_sequence,
)
from vgtexamples.models import tilting_mast

from repo import MODELS

GRID = [{"a1": a, "a2": b} for a in (0.9, 1.1, 1.3) for b in (0.92, 1.11, 1.3)]
#: the order a campaign solves the 3 × 3 grid in: boustrophedon, one step at a time
SNAKE = [{"a1": a, "a2": b} for k, a in enumerate((0.9, 1.1, 1.3))
         for b in ((0.92, 1.11, 1.3) if k % 2 == 0 else (1.3, 1.11, 0.92))]

STUDY = """
model = "mast.json"
links = 2
methods = ["exhaustive"]
[configurations]
grid = { a1 = { steps = 3 }, a2 = { steps = 3 } }
"""


def reachable(model, setting) -> bool:
    """The closed form of the module docstring, from the model's own coordinates."""
    x = {n: model.coords[model.node_index(n)] for n in ("G1", "G2", "G3", "B1", "B2")}
    leg, base = (np.linalg.norm(x[a] - x[b]) for a, b in (("G3", "B2"), ("B1", "B2")))
    d = np.linalg.norm(x["G2"] - x["G3"])
    a1, a2 = setting["a1"], setting["a2"]
    if not abs(leg - a2) <= d <= leg + a2:
        return False
    along = (d * d + leg * leg - a2 * a2) / (2 * d)          # B2 from G3 towards G2
    b2 = x["G3"] + along * (x["G2"] - x["G3"]) / d + np.array([0.0, math.sqrt(leg ** 2 - along ** 2)])
    return abs(a1 - base) <= np.linalg.norm(b2 - x["G1"]) <= a1 + base


def mast_study(tmp_path, extra=""):
    shutil.copy(MODELS / "tilting_mast.json", tmp_path / "mast.json")
    path = tmp_path / "mast.toml"
    path.write_text(STUDY + extra, encoding="utf-8")
    return path


def test_the_closed_form_and_the_grid():
    m = tilting_mast()
    assert [reachable(m, s) for s in GRID] == [False, False] + [True] * 7
    assert all(reachable(m, {"a1": 1.3, "a2": b}) for b in np.linspace(0.92, 1.3, 9))


def test_a_direct_sequence_skips_exactly_the_settings_out_of_reach():
    m = tilting_mast()
    seq = solve_direct_sequence(m, GRID, skip_unreachable=True)
    assert sorted(seq.skipped) == [j for j, s in enumerate(GRID) if not reachable(m, s)]
    assert seq.solved == tuple(j for j in range(9) if j not in seq.skipped)
    for j, step in zip(seq.solved, seq.steps):            # the model's branch, as alone
        np.testing.assert_allclose(step.x, solve_direct(m, GRID[j]).x, atol=1e-9)
    for reason in seq.skipped.values():
        assert reason and not reason.startswith(m.source) and "\n" not in reason
    with pytest.raises(ConvergenceError, match="step 1 of 9"):
        solve_direct_sequence(m, GRID)


def test_the_direct_problem_from_a_nearby_start_finds_the_same_configuration():
    m = tilting_mast()
    problem = DirectProblem(m, tol=1e-12)
    near = solve_direct(m, {"a1": 1.2, "a2": 1.2}).x
    for setting in ({"a1": 1.21, "a2": 1.19}, {"a1": 1.3, "a2": 0.92}):
        from_near = problem.solve(setting, near)
        np.testing.assert_allclose(from_near.x, solve_direct(m, setting, tol=1e-12).x,
                                   atol=1e-10)
        lengths = m.with_coords(from_near.x).lengths
        assert lengths[m.rod_index("a1")] == pytest.approx(setting["a1"], abs=1e-11)
    with pytest.raises(ConvergenceError):
        problem.solve({"a1": 0.9, "a2": 0.92}, near)


def test_an_inverse_sequence_skips_a_target_out_of_reach():
    m = load_model(MODELS / "fig7.toml")
    P0 = m.coords[m.node_index("P")]
    ang = 2 * np.pi * np.arange(1, 5) / 12
    targets = [{"P": P0 + 0.3 * np.array([np.cos(a) - 1, np.sin(a)])} for a in ang]
    bad = targets[:2] + [{"P": [6.0, 2.0]}] + targets[2:]
    seq = solve_inverse_sequence(m, bad, skip_unreachable=True)
    assert list(seq.skipped) == [2] and seq.solved == (0, 1, 3, 4)
    plain = solve_inverse_sequence(m, targets)
    for a, b in zip(seq.steps, plain.steps):
        np.testing.assert_array_equal(a.x, b.x)


def test_error_names_every_unreachable_setting_and_leaves_the_folder_as_found(tmp_path,
                                                                              capsys):
    study = mast_study(tmp_path)
    out = tmp_path / "out"
    assert main(["place", str(study), "--output", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith(f"vgt: error: {study}: configurations:")
    assert "2 of 9 settings cannot be assembled" in err
    assert "#1 (a1 = 0.9, a2 = 0.92)" in err and "#2 (a1 = 0.9, a2 = 1.11)" in err
    assert not out.exists()                               # not even created
    # a folder with an earlier run's outputs, with --force: still untouched
    old = tmp_path / "old"
    old.mkdir()
    (old / "placements.csv").write_text("earlier\n")
    assert main(["place", str(study), "--output", str(old), "--quiet", "--force"]) == 2
    assert [p.name for p in old.iterdir()] == ["placements.csv"]
    assert (old / "placements.csv").read_text() == "earlier\n"
    # the study fixed, the same command runs: no "unfinished run", nothing to --resume
    study.write_text(STUDY + 'unreachable = "skip"\n', encoding="utf-8")
    capsys.readouterr()
    assert main(["place", str(study), "--output", str(out), "--quiet"]) == 0


def test_skip_drops_them_and_lists_them(tmp_path):
    study = mast_study(tmp_path, 'unreachable = "skip"\n')
    result = run_campaign(study, output=tmp_path / "out", quiet=True)
    m = load_model(tmp_path / "mast.json")
    table = pd.read_csv(tmp_path / "out" / "configurations.csv")
    assert list(table.columns[:4]) == ["configuration", "source", "status", "reason"]
    assert len(table) == 9
    for (_, row), setting in zip(table.iterrows(), SNAKE):
        assert (row["status"] == "ok") == reachable(m, setting)
        assert row["length_a1_m"] == pytest.approx(setting["a1"], abs=1e-9)
        assert row["length_a2_m"] == pytest.approx(setting["a2"], abs=1e-9)
    skipped = table[table["status"] == "unreachable"]
    assert skipped["configuration"].isna().all() and skipped["reason"].str.len().min() > 0
    assert list(table.loc[table["status"] == "ok", "configuration"]) == [f"m{k}" for k in
                                                                         range(1, 8)]
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert [u["setting"] for u in summary["unreachable"]] == [SNAKE[0], SNAKE[1]]
    assert summary["configurations"] == 7 and result.scenarios.n_scenarios == 14


def test_a_sobol_design_skips_exactly_what_the_closed_form_cannot_reach(tmp_path):
    from placement.campaign.study.designs import unit_design
    study = mast_study(tmp_path)
    study.write_text(STUDY.replace('grid = { a1 = { steps = 3 }, a2 = { steps = 3 } }',
                                   'sampling = "sobol"\nn = 32\nseed = 4\nunreachable = "skip"'),
                     encoding="utf-8")
    run_campaign(study, output=tmp_path / "out", quiet=True)
    m = load_model(tmp_path / "mast.json")
    table = pd.read_csv(tmp_path / "out" / "configurations.csv")
    asked = table[["length_a1_m", "length_a2_m"]].to_numpy()
    lo, hi = np.array([0.9, 0.92]), np.array([1.3, 1.3])
    design = lo + unit_design("sobol", 32, 2, 4) * (hi - lo)
    np.testing.assert_allclose(np.sort(asked, axis=0), np.sort(design, axis=0), atol=1e-9)
    for _, row in table.iterrows():
        setting = {"a1": row["length_a1_m"], "a2": row["length_a2_m"]}
        assert (row["status"] == "ok") == reachable(m, setting)
    assert (table["status"] == "unreachable").sum() >= 3


def test_a_trajectory_target_out_of_reach_is_named_or_skipped(tmp_path, capsys):
    text = (f'model = "{(MODELS / "fig7.toml").as_posix()}"\nmethods = ["greedy"]\n'
            '[configurations]\nUNREACHABLE\n[configurations.trajectory]\nnode = "P"\n'
            'points = [[2.75, 2.1], [6.0, 2.0], [2.6, 2.25]]\n')
    path = tmp_path / "t.toml"
    path.write_text(text.replace("UNREACHABLE\n", ""), encoding="utf-8")
    assert main(["place", str(path), "--output", str(tmp_path / "a"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "1 of 3 targets cannot be assembled: #2 (P = (6, 2)):" in err
    path.write_text(text.replace("UNREACHABLE", 'unreachable = "skip"'), encoding="utf-8")
    run_campaign(path, output=tmp_path / "b", quiet=True)
    table = pd.read_csv(tmp_path / "b" / "configurations.csv")
    assert list(table["status"]) == ["ok", "unreachable", "ok"]
    assert list(table["configuration"].fillna("")) == ["m1", "", "m2"]
    assert table.loc[1, "target_P_x_m"] == 6.0 and table.loc[1, "reason"]
