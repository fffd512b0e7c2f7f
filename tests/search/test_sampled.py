"""Force/stroke limits with random load sets: the objective's seeded Monte Carlo estimate of
the pooled β = E[v] / E[V].

Checked against an independent Monte Carlo with many more realizations, each built from the
model's random errors directly (a fixed load case with the realized length errors) and
corrected by ``vgtcore.correct`` with the limits, within three standard errors; against the
closed form where the limits never bind; for common random numbers (the same sample
whatever the chunks, the storage and ``n_jobs``); and for the bounds and bnb.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from test_random_errors import direct_monte_carlo

from placement.search import Problem, build_scenarios, search
from placement.search.lower_bounds import BoundedPoolBound, root_bound
from placement.search.objective import sampled
from placement.search.objective.batched import KERNEL
from placement.search.realizations import MonteCarlo
from vgtcore import Statics
from vgtcore.correction.limits import Limits
from vgtcore.correction.random_errors import expected_correction, monte_carlo
from vgtexamples.models import error_load_sets, warren, with_errors


def errors_model():
    return with_errors(warren(bays=4, components=True))


def scenarios(model, limits, samples=300, seed=1, objective="energy", **kw):
    return build_scenarios(model, loads=error_load_sets(model), objective=objective, n_jobs=1,
                           limits=limits, monte_carlo=MonteCarlo(samples, seed), **kw)


@pytest.mark.parametrize("objective,load_set,links,force", [
    ("energy", "mix", ["B2", "D3"], 3e3), ("points", "fab", ["T1"], 40.0)])
def test_the_estimate_is_within_three_standard_errors_of_vgtcore_correct(objective, load_set,
                                                                           links, force):
    model = errors_model()
    limits = Limits.of(model, max_force=force)
    sc = scenarios(model, limits, samples=300, objective=objective)
    assert sc.sampled
    l = sc.loads.index(load_set)
    S = sc.positions(links)[None]
    objective_ = Problem(sc, S.shape[1]).objective()
    beta = objective_.beta(S)[0, 0, l]
    se = sampled.standard_errors(objective_, S, KERNEL)[0][0, 0, l]
    assert objective_.bounded_items > 0                                     # limits bind
    spec = error_load_sets(model)[load_set]
    ref, ref_se = direct_monte_carlo(model, spec, links, objective, limits, 1500, seed=7)
    assert 0 < se < 0.05 * beta and 0 < ref_se < se
    assert abs(beta - ref) <= 3 * np.hypot(se, ref_se)
    unbounded = expected_correction(Statics(model), spec, links, objective).beta
    assert ref > unbounded + 3 * ref_se                                     # limits matter


def test_limits_that_never_bind_give_the_closed_form_within_the_standard_error():
    model = errors_model()
    loose = scenarios(model, Limits.of(model, max_force=1e30), samples=400)
    free = build_scenarios(model, loads=error_load_sets(model), n_jobs=1)
    assert loose.sampled and not free.sampled
    rng = np.random.default_rng(4)
    for u in (1, 2, 3):
        X = np.sort(np.array([rng.choice(loose.n_candidates, u, replace=False)
                              for _ in range(6)]), 1)
        objective = Problem(loose, u).objective()
        beta = objective.beta(X)
        assert objective.bounded_items == 0
        se = sampled.standard_errors(objective, X, KERNEL)[0]
        closed = Problem(free, u).objective().beta(X)
        random = [l for l, w in enumerate(loose.error_columns) if w]
        assert np.all(se[:, :, random] > 0)
        assert np.all(np.abs(beta - closed) <= 3 * se + 1e-12)
        fixed = [l for l, w in enumerate(loose.error_columns) if not w]
        np.testing.assert_allclose(beta[:, :, fixed], closed[:, :, fixed], rtol=1e-12)
        assert np.all(se[:, :, fixed] == 0)


def test_common_random_numbers_whatever_the_chunks_storage_and_jobs():
    """One sample for every placement: the same values whatever the chunking, a lazy Φ,
    n_jobs; the same seed the same answer, another seed another; adding a link never raises
    the estimate (f = 0 stays feasible in every realization)."""
    model = errors_model()
    limits = Limits.of(model, max_force=3e3)
    coords = [model.coords, model.coords * 1.01]
    dense = scenarios(model, limits, samples=200, configurations=coords)
    lazy = scenarios(model, limits, samples=200, configurations=coords, storage="lazy")
    jobs = build_scenarios(model, coords, loads=error_load_sets(model), n_jobs=2, limits=limits,
                           monte_carlo=MonteCarlo(200, 1))
    other = scenarios(model, limits, samples=200, seed=2, configurations=coords)
    rng = np.random.default_rng(0)
    X = np.sort(np.array([rng.choice(dense.n_candidates, 3, replace=False) for _ in range(40)]), 1)
    ref = Problem(dense, 3).objective().beta(X)
    tiny = Problem(dense, 3).objective(chunk_bytes=20_000).beta(X)      # blocks of columns
    np.testing.assert_array_equal(tiny, ref)
    np.testing.assert_allclose(Problem(lazy, 3).objective().beta(X), ref, rtol=1e-12)
    np.testing.assert_array_equal(Problem(jobs, 3).objective().beta(X), ref)
    assert not np.allclose(Problem(other, 3).objective().beta(X), ref, rtol=1e-6)
    larger = np.hstack([X, ((X[:, -1] + 1) % dense.n_candidates)[:, None]])
    ok = np.array([len(set(r)) == 4 for r in larger])
    bigger = Problem(dense, 4).objective().beta(np.sort(larger[ok], 1))
    assert np.all(bigger <= ref[ok] + 1e-12)
    a = search(Problem(dense, 2), "ga", seed=5, n_jobs=1, population=12, generations=4, starts=1)
    b = search(Problem(dense, 2), "ga", seed=5, n_jobs=2, population=12, generations=4, starts=1)
    assert a.links == b.links and a.objective == b.objective


def test_the_bounds_are_valid_and_bnb_is_exhaustive_on_the_sample():
    model = errors_model()
    sc = scenarios(model, Limits.of(model, max_force=3e3), samples=60,
                   configurations=[model.coords, model.coords * 1.01])
    for aggregate, robust, measure in (("max", "none", "ratio"), ("mean", "none", "residual"),
                                       ("max", "one-failure", "ratio")):
        for u in (2, 3):
            problem = Problem(sc, u, aggregate, robust=robust, measure=measure)
            exact = search(problem, "exhaustive", n_jobs=1)
            X = np.array(list(itertools.combinations(range(sc.n_candidates), u)))
            values = problem.objective()(X)
            assert exact.objective == values.min()
            assert root_bound(problem) <= exact.objective * (1 + 1e-12)
            bnb = search(problem, "bnb", n_jobs=1)
            assert bnb.objective == pytest.approx(exact.objective, rel=1e-12) and bnb.gap == 0
            if u == 2:
                bound = BoundedPoolBound(problem, np.arange(sc.n_candidates))
                nodes = np.arange(sc.n_candidates)[:, None]
                for node, b in zip(nodes, bound(nodes)):
                    T = X[(X[:, 0] == node[0])]
                    if T.size:
                        assert b <= values[X[:, 0] == node[0]].min() * (1 + 1e-12)


def test_one_failure_with_limits_and_random_sets_is_the_worst_estimate_of_the_drops():
    """The triple: each S \\ {k} is estimated on the same sample, the worst drop wins; each
    drop's estimate agrees with vgtcore's bounded Monte Carlo on the links left."""
    model = errors_model()
    limits = Limits.of(model, max_force=3e3)
    sc = scenarios(model, limits, samples=300)
    X = np.array([sc.positions(["B2", "D3", "T1"])])
    robust = Problem(sc, 3, robust="one-failure").objective()
    ev = robust.evaluate(X, per_scenario=True)
    plain = Problem(sc, 2).objective()
    drops = np.array([[j for j in X[0] if j != k] for k in X[0]])
    per = plain.evaluate(np.sort(drops, 1), per_scenario=True).beta.reshape(3, -1)
    assert ev.values[0] == per.max(axis=1).max()
    assert ev.lost[0] == np.argmax(per.max(axis=1))
    rest = [sc.candidates[j] for j in drops[ev.lost[0]]]
    se = sampled.failure_errors(robust, X, ev.lost, KERNEL)[0][0]
    for l, (_name, spec) in enumerate(error_load_sets(model).items()):
        if not sc.error_columns[l]:
            continue
        mc = monte_carlo(Statics(model), spec, rest, samples=6000, seed=l, limits=limits)
        assert abs(ev.beta[0, 0, l] - mc.beta) <= 3 * np.hypot(se[0, l], mc.standard_error)


def test_a_set_with_limits_needs_the_gram_of_its_columns():
    from dataclasses import replace

    from placement.errors import PlacementError
    model = errors_model()
    sc = scenarios(model, Limits.of(model, max_force=3e3))
    with pytest.raises(PlacementError, match="Gram matrices"):
        Problem(replace(sc, column_gram=None), 2)
    with pytest.raises(PlacementError, match="samples must be an integer >= 2"):
        MonteCarlo(1, 0)


CAMPAIGN = {"model": "WARREN8", "objective": "points", "links": [1, 2],
            "methods": ["exhaustive", "greedy"], "robust": "one-failure", "measure": "residual",
            "require": 1.0, "monte_carlo": {"samples": 60, "seed": 3},
            "limits": {"max_force": 2e4},
            "loads": ["F1+F2", {"name": "fab", "kind": "random", "length_sigma": 2e-4}]}


def test_a_campaign_with_limits_random_sets_and_one_failure_says_it_estimates(tmp_path,
                                                                           same_outputs):
    """Every combination at once; n_jobs does not change a byte; the tables say which
    values are Monte Carlo estimates and give their standard errors; failures.csv's worst
    lost row is the objective; random_errors.csv holds the objective's estimate beside an
    independent bounded Monte Carlo and the unbounded closed form."""
    import json

    import pandas as pd

    from placement.campaign import run_campaign, study_from_dict

    from repo import ROOT as root
    data = dict(CAMPAIGN, model=str(root / "studies" / "models" / "warren8.toml"))
    study = study_from_dict(data, tmp_path / "s.toml")
    assert study.monte_carlo == {"samples": 60, "quantile": 0.95, "seed": 3}
    one = run_campaign(study, output=tmp_path / "one", quiet=True, n_jobs=1)
    run_campaign(study, output=tmp_path / "two", quiet=True, n_jobs=2, backend="loky")
    same_outputs(tmp_path / "one", tmp_path / "two")
    out = tmp_path / "one"
    assert one.scenarios.sampled and one.scenarios.monte_carlo == MonteCarlo(60, 3)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["estimate"]["method"] == "monte carlo"
    assert (summary["estimate"]["samples"], summary["estimate"]["seed"]) == (60, 3)
    assert all(r["standard_error"] >= 0 for r in summary["results"])
    places = pd.read_csv(out / "placements.csv")
    assert set(places["estimate"]) == {"monte carlo"} and (places["standard_error"] >= 0).all()
    scen = pd.read_csv(out / "scenarios.csv")
    assert {"beta_standard_error", "residual_standard_error_m"} <= set(scen.columns)
    random = scen["load_set"] == "fab"
    # u = 1 under one-failure loses its only link: nothing is corrected, nothing sampled
    assert (scen.loc[random & (scen["u"] == 2), "beta_standard_error"] > 0).all()
    assert (scen.loc[~random | (scen["u"] == 1), "beta_standard_error"] == 0).all()
    fails = pd.read_csv(out / "failures.csv")
    for (method, u), rows in fails.groupby(["method", "u"]):
        lost = rows[rows["lost"].notna()]
        objective = places[(places["method"] == method) & (places["u"] == u)]["objective"]
        assert lost["objective"].max() == pytest.approx(float(objective.iloc[0]), rel=1e-12)
    table = pd.read_csv(out / "random_errors.csv")
    assert set(table["estimate"]) == {"monte carlo"}
    assert (table["beta"] >= table["beta_unbounded"] - 3 * table["beta_standard_error"]).all()
    assert (abs(table["beta"] - table["mc_beta"])
            <= 3 * (table["beta_standard_error"] ** 2 + table["mc_standard_error"] ** 2) ** 0.5).all()
    links = pd.read_csv(out / "links.csv")
    assert (links["utilization"] <= 1 + 1e-9).all()
    assert (links.filter(like="sd_force").to_numpy() >= 0).all()
