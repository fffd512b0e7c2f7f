"""The lazy scenario set (Φ on demand, placement.search.lazy) against the dense one: the same β for
every objective, bit for bit whatever the cache evicts or which process computes a block;
the automatic switch when the dense Φ would not fit, and the methods that refuse it."""

import pickle
import warnings

import numpy as np
import pandas as pd
import pytest

from placement.campaign.runner import run_campaign
from placement.campaign.study.builder import build_study
from placement.campaign.study.reader import load_study
from placement.errors import PlacementError, StudyError
from placement.search import Problem, lazy, scenarios, search
from placement.search.objective.batched import Objective
from placement.search.scenarios import (
    ScenarioStorageWarning,
    build_scenarios,
    column_layout,
    dense_bytes,
)
from vgtcli import main
from vgtcore import load_model
from vgtexamples.models import tower3d, warren, with_errors

from repo import MODELS


def placements(c, u, n, seed=0):
    rng = np.random.default_rng(seed)
    return np.array([rng.choice(c, size=u, replace=False) for _ in range(n)], dtype=np.intp)


def shaken(model, k, scale=0.02, seed=1):
    """k configurations of ``model``: its nodes moved at random (same topology)."""
    rng = np.random.default_rng(seed)
    return [model.coords + scale * rng.standard_normal(model.coords.shape) for _ in range(k)]


CASES = {
    "energy": lambda: (tower3d(levels=6), "energy"),
    "points": lambda: (load_model(MODELS / "warren8.toml"), "points"),
    "component": lambda: (warren(bays=10, components=True), "component"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_lazy_beta_equals_dense_for_every_objective(case):
    model, objective = CASES[case]()
    confs = shaken(model, 3)
    dense = build_scenarios(model, confs, objective=objective, n_jobs=1, storage="dense")
    lz = build_scenarios(model, confs, objective=objective, n_jobs=1, storage="lazy")
    assert lz.lazy and not dense.lazy and lz.n_candidates > lazy.BLOCK
    np.testing.assert_array_equal(lz.g, dense.g)
    np.testing.assert_array_equal(lz.twoV, dense.twoV)
    np.testing.assert_allclose(lz.diagonal(), dense.diagonal(), rtol=1e-13, atol=0)
    for u in (1, 2, 3, 5):
        X = placements(lz.n_candidates, u, 200, seed=u)
        np.testing.assert_allclose(Objective(lz).beta(X), Objective(dense).beta(X),
                                   rtol=0, atol=1e-12)
        S = X[0]
        np.testing.assert_allclose(lz.block(1, S), dense.Phi[1][np.ix_(S, S)],
                                   rtol=1e-13, atol=1e-13 * dense.Phi.max())
        np.testing.assert_allclose(lz.forces(2, S), dense.form(2).forces(S), rtol=1e-9)


def test_eviction_and_pickling_do_not_change_a_bit(monkeypatch):
    monkeypatch.setattr(lazy, "BLOCK", 8)                 # 12 blocks of the 96 rods
    model = tower3d(levels=8)
    confs = shaken(model, 2)
    roomy = build_scenarios(model, confs, n_jobs=1, storage="lazy")
    X = placements(roomy.n_candidates, 3, 400)
    reference = Objective(roomy).beta(X)
    n_blocks = roomy.Phi.n_blocks
    assert roomy.Phi.blocks_computed == n_blocks * 2 and n_blocks >= 5     # each block once

    monkeypatch.setattr(lazy, "MIN_SLOTS", 3)
    tight = build_scenarios(model, confs, n_jobs=1, storage="lazy", cache_bytes=0)
    assert tight.Phi.slots == 3
    objective = Objective(tight, chunk_bytes=1)           # one placement per chunk
    np.testing.assert_array_equal(objective.beta(X), reference)
    assert tight.Phi.blocks_computed > 4 * n_blocks * 2   # it evicted and recomputed a lot
    back = pickle.loads(pickle.dumps(tight))              # what a parallel worker receives
    assert back.Phi.blocks_computed == 0 and back.Phi._store is None
    np.testing.assert_array_equal(Objective(back).beta(X[::-1]), reference[::-1])
    wide = placements(roomy.n_candidates, 6, 5, seed=3)   # one placement needing > 3 blocks
    np.testing.assert_array_equal(Objective(back).beta(wide), Objective(roomy).beta(wide))


def test_a_swap_neighbourhood_larger_than_the_cache_loads_each_block_once(monkeypatch):
    """Two sweeps over every candidate (both members of S swapped out) in one batch: in the
    visit order each block is computed once, not once per sweep as a cyclic scan would."""
    monkeypatch.setattr(lazy, "BLOCK", 8)
    model = tower3d(levels=8)
    confs = shaken(model, 2)
    monkeypatch.setattr(lazy, "MIN_SLOTS", 3)
    sc = build_scenarios(model, confs, n_jobs=1, storage="lazy", cache_bytes=0)
    c, n_blocks = sc.n_candidates, sc.Phi.n_blocks
    S = np.array([0, 1])
    others = np.arange(2, c)
    X = np.concatenate([np.column_stack([np.full(others.size, S[1]), others]),
                        np.column_stack([np.full(others.size, S[0]), others])])
    beta = Objective(sc).beta(X)
    assert sc.Phi.blocks_computed == n_blocks * 2                      # each block once
    dense = build_scenarios(model, confs, n_jobs=1, storage="dense")
    np.testing.assert_allclose(beta, Objective(dense).beta(X), rtol=0, atol=1e-12)


def test_lazy_searches_agree_with_dense_and_over_n_jobs():
    model = tower3d(levels=6)
    confs = shaken(model, 3)
    dense = build_scenarios(model, confs, n_jobs=1, storage="dense")
    lz = build_scenarios(model, confs, n_jobs=2, storage="lazy")
    for method, options in (("greedy+swap", {}), ("ga", dict(starts=2, population=20,
                                                           generations=15))):
        a = search(Problem(lz, 3), method, seed=4, n_jobs=1, **options)
        b = search(Problem(lz, 3), method, seed=4, n_jobs=2, **options)
        assert a.links == b.links and a.objective == b.objective
        assert a.evaluations == b.evaluations
        ref = search(Problem(dense, 3), method, seed=4, n_jobs=1, **options)
        assert abs(ref.objective - a.objective) <= 1e-12
    with pytest.raises(PlacementError, match="bnb .* lazy"):
        search(Problem(lz, 2), "bnb")
    with pytest.raises(PlacementError, match="lazy .* form"):
        lz.form(0)


def test_auto_turns_lazy_when_dense_would_not_fit_and_says_so(monkeypatch):
    model = tower3d(levels=6)
    confs = shaken(model, 2)
    c, L = model.n_rods, len(model.load_names)
    need = dense_bytes(2, c, L)
    monkeypatch.setattr(scenarios, "available_memory", lambda: need)   # half of it is free
    with pytest.warns(ScenarioStorageWarning, match=r"more than half .* on demand"):
        auto = build_scenarios(model, confs, candidates=list(model.rod_ids), n_jobs=1)
    assert auto.lazy and "Φ on demand" in auto.describe()
    with pytest.raises(PlacementError, match=r"dense .* more than half .* lazy storage"):
        build_scenarios(model, confs, candidates=list(model.rod_ids), n_jobs=1, storage="dense")
    monkeypatch.setattr(scenarios, "_configuration_forms",
                        lambda *a: pytest.fail("precompute started"))
    monkeypatch.setattr(scenarios, "available_memory", lambda: 16 * c)   # not even Φ_jj, g
    with pytest.raises(PlacementError, match="even computed on demand"):
        build_scenarios(model, confs, candidates=list(model.rod_ids), n_jobs=1)
    monkeypatch.undo()
    with warnings.catch_warnings():
        warnings.simplefilter("error")                                  # no note when it fits
        assert not build_scenarios(model, confs, n_jobs=1).lazy
    with pytest.raises(PlacementError, match="unknown scenario storage 'sparse'"):
        build_scenarios(model, confs, n_jobs=1, storage="sparse")


STUDY = f"""
name = "lazy"
model = "{(MODELS / 'fig7.toml').as_posix()}"
links = [1, 2]
methods = ["ga", "greedy+swap"]
seed = 3
STORAGE
[configurations.trajectory]
node = "P"
points = [[2.75, 2.1], [2.6, 2.25], [2.45, 2.3]]
[ga]
population = 16
generations = 10
"""


def test_a_lazy_campaign_writes_what_the_dense_one_writes(tmp_path, monkeypatch, capsys):
    outputs = {}
    for storage in ("dense", "lazy"):
        path = tmp_path / f"{storage}.toml"
        path.write_text(STUDY.replace("STORAGE", f'storage = "{storage}"'), encoding="utf-8")
        outputs[storage] = run_campaign(load_study(path), tmp_path / storage, quiet=True).output
    for name in ("placements.csv", "links.csv", "scenarios.csv"):
        a, b = (pd.read_csv(outputs[s] / name) for s in ("dense", "lazy"))
        assert list(a.columns) == list(b.columns) and len(a) == len(b)
        for col in a.columns:
            if col in ("seconds",):
                continue
            if a[col].dtype.kind == "f":
                np.testing.assert_allclose(b[col], a[col], rtol=1e-9, atol=1e-12, err_msg=col)
            else:
                assert a[col].tolist() == b[col].tolist(), col
    # auto, with too little memory for the dense Φ: the CLI says so in one line
    path = tmp_path / "auto.toml"
    path.write_text(STUDY.replace("STORAGE", ""), encoding="utf-8")
    monkeypatch.setattr(scenarios, "available_memory", lambda: 2000)
    assert main(["place", str(path), "--output", str(tmp_path / "auto"), "--quiet"]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("vgt: note: ") and "on demand" in err[0]
    auto = pd.read_csv(tmp_path / "auto" / "placements.csv")
    np.testing.assert_allclose(auto["objective"], pd.read_csv(outputs["dense"] / "placements.csv")
                               ["objective"], rtol=0, atol=1e-12)


@pytest.mark.parametrize("text, message", [
    ('storage = "sparse"', "storage: expected one of"),
    ('storage = "lazy"\nmethods = ["bnb"]', "storage: \"lazy\" cannot run bnb"),
])
def test_study_storage_faults_are_one_line(tmp_path, text, message):
    body = STUDY.replace("STORAGE", text)
    if "bnb" in text:
        body = body.replace('methods = ["ga", "greedy+swap"]\n', "")
        body = body.replace("[ga]\npopulation = 16\ngenerations = 10\n", "")
    path = tmp_path / "bad.toml"
    path.write_text(body, encoding="utf-8")
    with pytest.raises(StudyError, match=message) as info:
        load_study(path)
    assert "\n" not in str(info.value)


def test_the_check_before_any_work_counts_the_error_columns_of_random_sets(monkeypatch):
    """A random load set is its mean column and its error columns: the dense set the study
    asks for must fit with all of them, so the reader refuses it before any work (not the
    precompute, after the configurations are solved)."""
    model = with_errors(warren(bays=4, components=True))
    c, layout = model.n_rods, column_layout(model, {"fab": {"fab": 1.0}}, "energy")
    assert sum(layout) > 0
    monkeypatch.setattr(scenarios, "available_memory", lambda: 2 * dense_bytes(1, c, 1))
    with pytest.raises(PlacementError, match=r"dense .* more than half"):
        build_study(model, links=1, methods=["greedy"], loads=["fab"],
                    candidates="all", storage="dense")
