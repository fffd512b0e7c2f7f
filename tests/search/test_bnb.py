"""Branch-and-bound on coupled blocks: the exhaustive optimum in every mode of the tree, the
same answer for any n_jobs, checkpoints that round-trip, and limits that end with a valid
bound; lower_bound and gap in the campaign's tables and the CLI."""

import itertools
import json

import numpy as np
import pandas as pd
import pytest

from placement.campaign.folder.outputs import Checkpoint
from placement.campaign.runner import run_campaign
from placement.errors import PlacementError
from placement.search import Problem, build_scenarios, search
from placement.search.driver import drive, run
from placement.search.lower_bounds import root_bound
from placement.search.methods.bnb import BnbOptions, BranchAndBound
from vgtcli import main
from vgtcore import load_model
from vgtexamples.models import tower3d, vgt4_configurations, warren

from repo import MODELS

#: enumerated blocks (default), every rod pooled (the pool bound alone), and both together
MODES = ({}, {"block_options": 1}, {"block_options": 8})


@pytest.fixture(scope="module")
def vgt12():
    full, configs = vgt4_configurations()
    return build_scenarios(full, configs, n_jobs=1)


@pytest.mark.parametrize("model, objective", [
    ("warren8", "energy"), ("warren8", "points"), ("tower", "energy"),
    ("components", "component")])
def test_every_mode_of_the_tree_finds_the_exhaustive_optimum(model, objective):
    model = {"warren8": lambda: load_model(MODELS / "warren8.toml"),
             "tower": lambda: tower3d(levels=2),
             "components": lambda: warren(bays=4, components=True)}[model]()
    sc = build_scenarios(model, objective=objective, n_jobs=1)
    for aggregate, u, quota in (("max", 2, None), ("max", 3, None), ("mean", 3, None),
                                ("max", 3, 2)):
        if quota is not None and not any(sc.components):
            continue
        problem = Problem(sc, u, aggregate, max_per_component=quota)
        best = search(problem, "exhaustive", n_jobs=1)
        for mode in MODES:
            r = search(problem, "bnb", n_jobs=1, **mode)
            assert abs(r.objective - best.objective) <= 1e-12, (aggregate, u, quota, mode)
            assert problem.feasible(r.positions[None, :])[0]
            assert r.gap == 0.0 and r.lower_bound == r.objective and r.info["certified"]


def test_vgt4_is_certified_with_a_fraction_of_the_old_nodes(vgt12):
    problem = Problem(vgt12, 3)
    best = search(problem, "exhaustive", n_jobs=1)
    new = search(problem, "bnb", n_jobs=1)
    pooled = search(problem, "bnb", n_jobs=1, block_options=1)   # the pool bound alone
    assert new.links == best.links == pooled.links
    assert new.info["blocks"] == 68 and new.info["largest_block"] == 11
    assert new.info["pooled"] == 0 and pooled.info["pooled"] == 93
    assert new.info["nodes"] * 10 < pooled.info["nodes"]
    assert root_bound(problem) <= new.info["root_bound"] <= best.objective


def test_results_do_not_depend_on_n_jobs(vgt12):
    # small rounds, four subtrees each: several rounds with parallel tasks
    problem = Problem(vgt12, 4)
    opts = dict(round_nodes=1000, subtrees=4)
    one = search(problem, "bnb", n_jobs=1, **opts)
    two = search(problem, "bnb", n_jobs=2, backend="loky", **opts)
    threads = search(problem, "bnb", n_jobs=2, backend="threading", **opts)
    assert one.info["rounds"] > 3
    for other in (two, threads):
        assert other.links == one.links and other.objective == one.objective
        assert other.info == one.info and other.evaluations == one.evaluations
        pd.testing.assert_frame_equal(other.history, one.history)
    assert one.objective == search(problem, "bnb", n_jobs=1).objective     # one round


def test_a_checkpointed_state_resumes_value_for_value(vgt12, tmp_path):
    problem = Problem(vgt12, 4)
    options = BnbOptions(round_nodes=300, subtrees=3, order="best")
    method = BranchAndBound(problem, options, n_jobs=1)
    state = method.start(None)
    for _ in range(3):
        state = method.advance(state)
    assert state.stack and not state.done
    arrays = state.to_arrays()
    np.savez(tmp_path / "bnb.npz", **arrays)
    back = method.state_from_arrays(dict(np.load(tmp_path / "bnb.npz")))
    again = back.to_arrays()
    assert set(again) == set(arrays)
    for key, value in arrays.items():
        np.testing.assert_array_equal(again[key], value, err_msg=key)
    ends = [drive(BranchAndBound(problem, options, n_jobs=1), state=s) for s in (state, back)]
    for key in ("best", "value", "evaluations", "history"):
        np.testing.assert_array_equal(getattr(ends[0], key), getattr(ends[1], key))
    assert ends[0].data.keys() == ends[1].data.keys()
    for key in ends[0].data:
        if key != "seconds":
            np.testing.assert_array_equal(ends[0].data[key], ends[1].data[key])


class Killed(Exception):
    """Raised by a checkpoint right after its n-th save: the process dies there."""


class DyingCheckpoint(Checkpoint):
    def __init__(self, out, saves):
        super().__init__(out)
        self.saves = saves

    def save_npz(self, name, **arrays):
        super().save_npz(name, **arrays)
        self.saves -= 1
        if self.saves == 0:
            raise Killed


def test_a_run_killed_after_a_checkpoint_resumes_to_the_same_result(vgt12, tmp_path):
    problem = Problem(vgt12, 4)
    options = BnbOptions(round_nodes=300, subtrees=3)
    with pytest.raises(Killed):
        run(BranchAndBound, problem, options, checkpoint=DyingCheckpoint(tmp_path, 4))
    resumed = run(BranchAndBound, problem, options, checkpoint=Checkpoint(tmp_path))
    plain = run(BranchAndBound, problem, options)
    assert resumed.links == plain.links and resumed.objective == plain.objective
    assert resumed.info == plain.info and resumed.evaluations == plain.evaluations
    assert plain.info["rounds"] > 4
    pd.testing.assert_frame_equal(resumed.history, plain.history)


@pytest.mark.parametrize("order", ["depth", "best"])
def test_limits_end_with_a_valid_bound(vgt12, order):
    problem = Problem(vgt12, 4)
    optimum = search(problem, "bnb", n_jobs=1).objective
    limited = search(problem, "bnb", n_jobs=1, node_limit=500, round_nodes=200, order=order)
    assert limited.info["nodes"] == 500 and not limited.info["certified"]
    assert "node limit reached" in limited.message
    assert root_bound(problem) <= limited.lower_bound <= optimum <= limited.objective
    assert limited.gap == pytest.approx((limited.objective - limited.lower_bound)
                                        / limited.objective)
    assert (limited.history["lower_bound"] <= optimum + 1e-12).all()     # valid every round
    assert search(problem, "bnb", n_jobs=1, order=order).objective == optimum
    timed = search(problem, "bnb", n_jobs=1, time_limit=1e-9, order=order)
    assert "time limit reached" in timed.message and timed.lower_bound <= optimum
    again = search(problem, "bnb", n_jobs=1, node_limit=500, round_nodes=200, order=order)
    assert again.lower_bound == limited.lower_bound and again.links == limited.links


def test_bad_options_and_lazy_sets_are_refused(vgt12):
    problem = Problem(vgt12, 2)
    with pytest.raises(PlacementError, match="bnb.order: expected one of depth, best"):
        search(problem, "bnb", order="breadth")
    with pytest.raises(PlacementError, match="bnb.time_limit: expected a number >= 0"):
        search(problem, "bnb", time_limit=-1.0)
    with pytest.raises(PlacementError, match="bnb.node_limit: expected an integer"):
        search(problem, "bnb", node_limit=1.5)


def test_the_campaign_reports_bounds_and_gaps(tmp_path):
    study = tmp_path / "s.toml"
    study.write_text(f"""
name = "bounds"
model = "{(MODELS / 'vgt4.toml').as_posix()}"
links = [1, 3]
objective = "energy"
methods = ["greedy", "bnb"]
""", encoding="utf-8")
    out = run_campaign(study, output=tmp_path / "out", quiet=True, n_jobs=1).output
    table = pd.read_csv(out / "placements.csv")
    assert list(table.columns[3:6]) == ["objective", "lower_bound", "gap"]
    bnb, greedy = table[table.method == "bnb"], table[table.method == "greedy"]
    assert (bnb.gap == 0).all() and (bnb.lower_bound == bnb.objective).all()
    assert (greedy.lower_bound.to_numpy() <= bnb.objective.to_numpy() + 1e-12).all()
    np.testing.assert_allclose(greedy.gap, (greedy.objective - greedy.lower_bound)
                               / greedy.objective, rtol=1e-12)
    summary = json.loads((out / "summary.json").read_text())
    assert [b["gap"] for b in summary["best"]] == [0.0] * 3
    assert all("lower_bound" in r and "gap" in r for r in summary["results"])
    assert summary["featured"]["gap"] == 0.0


def test_the_cli_prints_bound_and_gap(capsys):
    code = main(["search", str(MODELS / "vgt4.toml"), "-u", "4", "--method", "bnb", "--json"])
    got = json.loads(capsys.readouterr().out)
    assert code == 0 and got["gap"] == 0.0 and got["lower_bound"] == got["objective"]
    model = load_model(MODELS / "vgt4.toml")
    X = np.array(list(itertools.combinations(range(93), 2)))
    problem = Problem(build_scenarios(model, n_jobs=1), 2)
    assert main(["search", str(MODELS / "vgt4.toml"), "-u", "2", "--method", "greedy"]) == 0
    text = capsys.readouterr().out
    assert f"bound      {root_bound(problem):.6g}" in text
    assert root_bound(problem) <= problem.objective()(X).min() + 1e-12


def test_a_subtree_task_started_after_the_round_s_deadline_processes_nothing(vgt12):
    """The time limit is one wall-clock deadline for every subtree task of a round: a task
    that a busy worker starts late gets what is left of it, not a clock of its own."""
    import time

    from placement.search.methods.bnb_tree import Tree
    o = BnbOptions()
    tree = Tree(Problem(vgt12, 3), o.block_options, o.node_batch, o.tol)
    items, _ = tree.root_items()
    deadline = time.time() + 0.2
    time.sleep(0.3)                                      # queued behind the other tasks
    late = tree.explore(items, np.inf, 10**6, deadline)
    assert late.nodes == 0 and len(late.items) == 1
    on_time = tree.explore(items, np.inf, 10**6, time.time() + 60.0)
    assert on_time.nodes > 0 and on_time.best is not None
