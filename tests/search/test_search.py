"""Placement search: every method against exhaustive enumeration, GA repair and resume."""

import math
from itertools import combinations

import numpy as np
import pytest

from placement.errors import PlacementError
from placement.search import METHODS, Problem, search
from placement.search.driver import WorstScenario, drive, run
from placement.search.lower_bounds import PoolBound
from placement.search.methods.bnb_tree import weakest_pool_order
from placement.search.methods.ga import (
    GAOptions,
    GAState,
    GeneticSearch,
    evaluation_budget,
    screening_order,
)
from placement.search.scenarios import build_scenarios
from vgtcore import load_model
from vgtexamples.models import vgt4_configurations, warren

from repo import MODELS

SMALL_GA = dict(population=40, generations=80, stall=30)


@pytest.fixture(scope="module")
def warren8():
    model = load_model(MODELS / "warren8.toml")
    return {obj: build_scenarios(model, objective=obj, n_jobs=1) for obj in ("energy", "points")}


@pytest.mark.parametrize("objective", ["energy", "points"])
@pytest.mark.parametrize("u", [2, 3])
def test_warren8_ga_and_bnb_agree_with_exhaustive(warren8, objective, u):
    problem = Problem(warren8[objective], u)
    best = search(problem, "exhaustive", n_jobs=1)
    assert best.evaluations == math.comb(33, u)
    for method, options in (("bnb", {}), ("ga", SMALL_GA)):
        r = search(problem, method, seed=3, n_jobs=1, **options)
        assert abs(r.objective - best.objective) <= 1e-12
        # the reported links have the reported value
        np.testing.assert_allclose(r.per_scenario["beta"].max(), r.objective, rtol=1e-14)
    greedy = search(problem, "greedy")
    swap = search(problem, "greedy+swap")
    assert greedy.objective >= best.objective - 1e-12
    assert best.objective - 1e-12 <= swap.objective <= greedy.objective


def test_greedy_swap_ends_in_a_swap_local_optimum(warren8):
    problem = Problem(warren8["energy"], 3)
    r = search(problem, "greedy+swap")
    obj = problem.objective()
    S = set(r.positions.tolist())
    swaps = [sorted((S - {i}) | {j}) for i in S for j in range(33) if j not in S]
    assert obj(np.array(swaps)).min() >= r.objective
    assert r.history["best"].is_monotonic_decreasing


def test_mean_aggregate(warren8):
    problem = Problem(warren8["energy"], 2, aggregate="mean")
    best = search(problem, "exhaustive", n_jobs=1)
    assert abs(search(problem, "bnb").objective - best.objective) <= 1e-12
    np.testing.assert_allclose(best.per_scenario["beta"].mean(), best.objective, rtol=1e-14)
    X = np.array(list(combinations(range(33), 2)))
    assert best.objective == pytest.approx(problem.objective()(X).min(), rel=1e-14)


def test_pool_bound_is_beta_of_the_union(warren8):
    for objective in ("energy", "points"):
        problem = Problem(warren8[objective], 3)
        order = weakest_pool_order(problem)
        assert sorted(order.tolist()) == list(range(33))
        bound = PoolBound(problem, order)
        rng = np.random.default_rng(0)
        obj = problem.objective()
        for k in (1, 2, 3):
            nodes = np.sort(np.array([rng.choice(30, k, replace=False) for _ in range(8)]), axis=1)
            union = [np.r_[nodes[i], nodes[i, -1] + 1 + np.arange(32 - nodes[i, -1])]
                     for i in range(8)]
            ref = [obj.value(np.sort(order[s])) for s in union]
            np.testing.assert_allclose(bound(nodes), ref, rtol=1e-10, atol=1e-13)
        np.testing.assert_allclose(bound.root(), obj.value(np.arange(33)), atol=1e-13)


def test_ga_never_evaluates_a_placement_with_a_repeated_rod(warren8):
    batches = []
    problem = Problem(warren8["points"], 4)
    drive(GeneticSearch(problem, GAOptions(**SMALL_GA), on_batch=batches.append), seed=1)
    X = np.vstack(batches)
    assert X.shape[0] > 500
    assert np.all(np.diff(X, axis=1) > 0)             # sorted rows of distinct rods
    assert X.min() >= 0 and X.max() < 33


def test_quota_per_component_is_respected_everywhere():
    model = warren(bays=4, components=True)           # components c1, c2
    sc = build_scenarios(model, n_jobs=1)
    problem = Problem(sc, 3, max_per_component=2)
    comps = np.array(sc.components)
    X = np.array(list(combinations(range(sc.n_candidates), 3)))
    ok = np.array([max(np.sum(comps[x] == "c1"), np.sum(comps[x] == "c2")) <= 2 for x in X])
    assert np.array_equal(problem.feasible(X), ok)
    brute = problem.objective()(X[ok]).min()
    batches = []
    ga = GeneticSearch(problem, GAOptions(**SMALL_GA), on_batch=batches.append)
    assert problem.feasible(drive(ga, seed=0).best[None, :])[0]
    for method, options in (("exhaustive", {}), ("bnb", {}), ("ga", SMALL_GA),
                            ("greedy+swap", {}), ("random", {"samples": 2000})):
        r = search(problem, method, seed=0, n_jobs=1, **options)
        assert problem.feasible(r.positions[None, :])[0]
        if method in ("exhaustive", "bnb", "ga"):
            assert abs(r.objective - brute) <= 1e-12
    assert np.all(problem.feasible(np.vstack(batches)))
    repaired = problem.repair(np.array([[0, 0, 0], [1, 2, 1]]), np.random.default_rng(0))
    assert np.all(np.diff(repaired, axis=1) > 0) and np.all(problem.feasible(repaired))
    with pytest.raises(PlacementError, match="at most"):
        Problem(sc, 3, max_per_component=1)
    with pytest.raises(PlacementError, match="unknown component"):
        Problem(sc, 3, max_per_component={"c9": 1})


def test_ga_is_reproducible_and_resumes_value_for_value(warren8, tmp_path):
    problem = Problem(warren8["energy"], 3)
    opts = dict(population=20, generations=14, stall=None)
    whole = drive(GeneticSearch(problem, GAOptions(**opts)), seed=7)
    assert whole.generation == 14 and whole.done
    driver = GeneticSearch(problem, GAOptions(**opts))
    state = driver.advance(driver.start(7), 5)
    assert state.generation == 5 and not state.done
    np.savez(tmp_path / "ckpt.npz", **state.to_arrays())
    with np.load(tmp_path / "ckpt.npz") as data:
        loaded = GAState.from_arrays(dict(data))
    resumed = drive(GeneticSearch(problem, GAOptions(**opts)), state=loaded)   # new driver, new pygad
    got = resumed.to_arrays()
    for key, value in whole.to_arrays().items():
        assert np.array_equal(got[key], value, equal_nan=value.dtype.kind == "f"), key
    again = search(problem, "ga", seed=7, **opts)
    assert again.objective == search(problem, "ga", seed=7, **opts).objective
    assert list(again.history.columns[:5]) == ["start", "iteration", "best", "mean", "evaluations"]
    assert again.history["best"].is_monotonic_decreasing


def test_the_worst_scenario_callback_builds_its_objective_once(warren8, monkeypatch):
    """WorstScenario evaluates the best placement after every generation: on one objective
    built once per run (building one copies Φ), not one per generation; the β of the worst
    scenario it records is the best placement's (aggregate max)."""
    problem = Problem(warren8["energy"], 3)
    built = []
    monkeypatch.setattr(Problem, "objective",
                        lambda self, _build=Problem.objective: built.append(1) or _build(self))
    counts = {}
    for generations in (5, 15):
        built.clear()
        r = run(GeneticSearch, problem, GAOptions(population=20, generations=generations,
                                                  stall=None), seed=7, n_jobs=1,
                callbacks=(WorstScenario(),))
        counts[generations] = len(built)
    assert counts[5] == counts[15]
    assert r.history["worst_beta"].tolist() == pytest.approx(r.history["best"].tolist(),
                                                             rel=1e-12)


def test_screening_order_is_the_union_of_every_scenarios_best():
    rng = np.random.default_rng(4)
    profile = rng.random((40, 6))
    order = screening_order(profile)
    assert sorted(order.tolist()) == list(range(40))
    for r in (1, 2, 3, 5):
        union = set(np.argsort(-profile, axis=0)[:r].ravel().tolist())
        assert set(order[: len(union)].tolist()) == union
    # a scenario no candidate changes carries no information
    flat = np.column_stack([profile, np.full(40, 0.3)])
    assert np.array_equal(screening_order(flat), order)


def test_elimination_seeds_are_swap_local_optima_of_their_pool(warren8):
    problem = Problem(warren8["energy"], 3)
    driver = GeneticSearch(problem, GAOptions(population=10, seeds=3, screen=12))
    pool = set(driver.pool.tolist())
    assert len(pool) == 12
    obj = problem.objective()
    rng = np.random.default_rng(0)
    for _ in range(3):
        S = driver._elimination_seed(rng)
        assert len(set(S.tolist())) == 3 and set(S.tolist()) <= pool
        swaps = [sorted((set(S.tolist()) - {i}) | {j}) for i in S for j in pool - set(S.tolist())]
        assert obj(np.array(swaps)).min() >= obj.value(S)
    batches = []
    state = GeneticSearch(problem, GAOptions(population=10, seeds=3, screen=12),
                          on_batch=batches.append).start(np.random.SeedSequence(5))
    assert np.all(np.diff(np.vstack(batches), axis=1) > 0)      # placements only, no supersets
    assert state.evaluations > 33 + 3 * sum(range(4, 13))           # profile + eliminations
    with pytest.raises(PlacementError, match="seeds"):
        GAOptions(seeds=-1)


def test_ga_stop_criteria(warren8):
    problem = Problem(warren8["energy"], 2)
    optimum = search(problem, "exhaustive", n_jobs=1).objective
    hit = drive(GeneticSearch(problem, GAOptions(population=20, generations=200, target=optimum)), 0)
    assert hit.best_value <= optimum and "target" in hit.message
    stall = drive(GeneticSearch(problem, GAOptions(population=20, generations=500, stall=5)), 0)
    assert "no improvement in 5" in stall.message and stall.generation < 500
    assert np.all(stall.history[-5:, 1] == stall.history[-6, 1])


def test_random_baseline_and_bad_requests(warren8):
    problem = Problem(warren8["energy"], 2)
    a = search(problem, "random", seed=5)
    assert a.evaluations == evaluation_budget()
    assert a.objective == search(problem, "random", seed=5).objective
    assert a.objective >= search(problem, "exhaustive", n_jobs=1).objective - 1e-12
    for u in (0, 34):
        with pytest.raises(PlacementError, match="out of range"):
            Problem(warren8["energy"], u)
    with pytest.raises(PlacementError, match="unknown search method"):
        search(problem, "anneal")
    with pytest.raises(PlacementError, match="unknown option 'generation'"):
        search(problem, "ga", generation=3)
    with pytest.raises(PlacementError, match="exceeds the limit"):
        search(Problem(warren8["energy"], 3), "exhaustive", limit=1000)
    assert set(METHODS) == {"ga", "exhaustive", "bnb", "greedy", "greedy+swap", "random"}


@pytest.fixture(scope="module")
def vgt_problem():
    full, configs = vgt4_configurations()
    sc = build_scenarios(full, configs, objective="energy", n_jobs=1)
    assert sc.n_configurations >= 10 and sc.n_loads >= 3 and sc.n_candidates == 93
    return Problem(sc, 4)


def test_vgt4_bnb_certifies_the_exhaustive_optimum(vgt_problem):
    best = search(vgt_problem, "exhaustive", n_jobs=2)
    bnb = search(vgt_problem, "bnb")
    assert bnb.links == best.links
    assert abs(bnb.objective - best.objective) <= 1e-12
    assert bnb.info["leaves"] < math.comb(93, 4) / 4                # the bound prunes
    # ga: 3 starts each, most seeds find the optimum with < 1% of the C(93, 4) sets
    found = 0
    for seed in range(4):
        r = search(vgt_problem, "ga", seed=seed, n_jobs=1, starts=3)
        assert r.evaluations < 0.01 * math.comb(93, 4)
        found += abs(r.objective - best.objective) <= 1e-12
    assert found >= 3
