"""Combinations of the objective's options, each against a direct computation.

* force/stroke limits with ``robust = "one-failure"``: every link dropped in turn and the
  others corrected by ``vgtcore.correct`` with their limits (a box QP on the links left),
  the worst over the drops;
* the residual measure with ``one-failure`` (with and without limits): the residual left
  after the worst failure, the failure chosen by the residual;
* the requirement under ``one-failure``: the residual after any one failure, in every
  scenario.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from test_limits_placement import configurations, limits_of, twin_truss

from placement.search import Problem, build_scenarios, search
from placement.search.lower_bounds import BoundedPoolBound, PoolBound, root_bound
from vgtcore import Statics
from vgtcore.correction.direct import correct


def residual_of(res, objective: str, before: bool = False) -> float:
    """The residual measure of a direct correction: v (J), or √(2v) (m) for the points."""
    v = res.energy_before if before else res.energy_after
    return float(np.sqrt(2.0 * v)) if objective == "points" else float(v)


def enumeration(model, coords, sc, X, objective, aggregate, measure, limits):
    """(values (P,), per lost link (P, u), per scenario of each lost link (P, u, M, L)):
    every link of every placement dropped in turn, the links left corrected by
    ``vgtcore.correct`` with their limits on a fresh Statics of each configuration."""
    statics = [Statics(model.with_coords(coords[name])) for name in sc.configurations]
    P, u = X.shape
    per = np.empty((P, u, sc.n_configurations, sc.n_loads))
    for p, S in enumerate(X):
        for k in range(u):
            rest = [sc.candidates[j] for j in np.delete(S, k)]
            for m, st in enumerate(statics):
                for l, case in enumerate(sc.loads):
                    if rest:
                        res = correct(st, case, rest, objective, limits=limits)
                        value = res.beta if measure == "ratio" else residual_of(res, objective)
                    else:
                        res = correct(st, case, [sc.candidates[S[k]]], objective)
                        value = 1.0 if measure == "ratio" else residual_of(res, objective, True)
                    per[p, k, m, l] = value
    flat = per.reshape(P, u, -1)
    per_link = flat.max(axis=2) if aggregate == "max" else flat.mean(axis=2)
    return per_link.max(axis=1), per_link, per


@pytest.mark.parametrize("objective,aggregate,measure", [
    ("energy", "max", "ratio"), ("energy", "mean", "residual"), ("points", "max", "residual"),
    ("points", "mean", "ratio"), ("component", "max", "ratio")])
def test_limits_with_one_failure_equal_an_enumeration(objective, aggregate, measure):
    model = twin_truss()
    limits = limits_of(model, seed=3)
    coords = configurations(model, 2)
    sc = build_scenarios(model, coords, objective=objective, n_jobs=1, limits=limits)
    rng = np.random.default_rng(8)
    binds = 0
    for u in (1, 2, 3, 4):
        X = np.sort(np.array([rng.choice(sc.n_candidates, u, replace=False) for _ in range(5)]), 1)
        obj = Problem(sc, u, aggregate, robust="one-failure", measure=measure).objective()
        ev = obj.evaluate(X, per_scenario=True)
        values, per_link, per = enumeration(model, coords, sc, X, objective, aggregate,
                                            measure, limits)
        tol = dict(rtol=1e-9, atol=1e-12 * max(1.0, np.abs(per).max()))
        np.testing.assert_allclose(ev.values, values, **tol)
        np.testing.assert_array_equal(ev.lost, np.argmax(per_link, axis=1))
        chosen = per[np.arange(len(X)), ev.lost]
        np.testing.assert_allclose(ev.measured, chosen, **tol)         # the worst failure's
        fast = obj.evaluate(X)                                          # the worst-case path
        np.testing.assert_array_equal(fast.values, ev.values)
        np.testing.assert_array_equal(fast.lost, ev.lost)
        assert obj.evaluations == 2 * len(X)
        lost = obj.measured(obj.failures(X))                            # failures.csv's values
        np.testing.assert_allclose(lost, per, **tol)
        intact = obj.evaluate(X, intact=True).values
        assert np.all(ev.values >= intact - 1e-12 * np.abs(intact).max())
        free = Problem(build_scenarios(model, coords, objective=objective, n_jobs=1), u,
                       aggregate, robust="one-failure", measure=measure).objective()(X)
        binds += int(np.sum(ev.values > free * (1 + 1e-6) + 1e-15))
    assert binds > 3                                                    # the limits bind


def test_failure_values_with_limits_are_bounded_corrections():
    """What failures.csv reports of a study with limits (robust or not): with a link lost
    the others keep their bounds — not the unbounded downdate of the intact factor."""
    model = twin_truss()
    limits = limits_of(model, seed=5)
    coords = configurations(model, 2)
    sc = build_scenarios(model, coords, objective="points", n_jobs=1, limits=limits)
    X = np.sort(np.random.default_rng(1).choice(sc.n_candidates, 4, replace=False))[None]
    _, per_link, _ = enumeration(model, coords, sc, X, "points", "max", "ratio", limits)
    intact, _, lost, _ = Problem(sc, 4).objective().failure_values(X[0])
    np.testing.assert_allclose(lost, per_link[0], rtol=1e-9)
    free = Problem(build_scenarios(model, coords, objective="points", n_jobs=1), 4)
    assert np.any(lost > free.objective().failure_values(X[0])[2] * (1 + 1e-6))


@pytest.mark.parametrize("objective,aggregate", [("energy", "max"), ("energy", "mean"),
                                                 ("points", "max")])
def test_residual_with_one_failure_equals_an_enumeration(objective, aggregate):
    """Without limits (the Schur downdates): the residual after the worst failure, the
    failure chosen by the residual — which need not be the one of the largest β."""
    model = twin_truss()
    coords = configurations(model, 3)
    sc = build_scenarios(model, coords, objective=objective, n_jobs=1)
    rng = np.random.default_rng(2)
    for u in (1, 2, 3):
        X = np.sort(np.array([rng.choice(sc.n_candidates, u, replace=False) for _ in range(8)]), 1)
        obj = Problem(sc, u, aggregate, robust="one-failure", measure="residual").objective()
        ev = obj.evaluate(X, per_scenario=True)
        values, per_link, per = enumeration(model, coords, sc, X, objective, aggregate,
                                            "residual", None)
        np.testing.assert_allclose(ev.values, values, rtol=1e-9, atol=1e-12 * per.max())
        np.testing.assert_array_equal(ev.lost, np.argmax(per_link, axis=1))
        np.testing.assert_allclose(ev.measured, per[np.arange(len(X)), ev.lost], rtol=1e-9,
                                   atol=1e-12 * per.max())
        _, _, lost, _ = obj.failure_values(X[0])
        np.testing.assert_allclose(lost, per_link[0], rtol=1e-9, atol=1e-12 * per.max())


def test_one_failure_bounds_with_limits_and_the_residual_are_valid_and_bnb_is_exhaustive():
    """The root bound, every node's pool bound and bnb against exhaustive, under
    one-failure with limits, and with the residual measure."""
    model = twin_truss()
    coords = configurations(model, 2)
    limited = build_scenarios(model, coords, objective="energy", n_jobs=1,
                              limits=limits_of(model, seed=7))
    free = build_scenarios(model, coords, objective="points", n_jobs=1)
    for sc, measure in ((limited, "ratio"), (limited, "residual"), (free, "residual")):
        for u in (2, 3):
            problem = Problem(sc, u, "max", robust="one-failure", measure=measure)
            exact = search(problem, "exhaustive", n_jobs=1)
            X = np.array(list(itertools.combinations(range(sc.n_candidates), u)))
            assert exact.objective == pytest.approx(problem.objective()(X).min(), rel=1e-12)
            assert root_bound(problem) <= exact.objective * (1 + 1e-12)
            bnb = search(problem, "bnb", n_jobs=1)
            assert bnb.objective == pytest.approx(exact.objective, rel=1e-9)
            assert bnb.gap == 0
            if u == 2:
                objective = problem.objective()
                nodes = np.arange(sc.n_candidates)[:, None]
                kinds = (PoolBound,) if sc.bounds is None else (PoolBound, BoundedPoolBound)
                for kind in kinds:
                    bound = kind(problem, np.arange(sc.n_candidates))
                    for node, b in zip(nodes, bound(nodes)):
                        T = np.array([[node[0], j] for j in range(node[0] + 1, sc.n_candidates)])
                        if T.size:
                            assert b <= objective(T).min() * (1 + 1e-12)


def test_the_requirement_under_one_failure_is_met_after_any_failure():
    """Under one-failure a placement meets a requirement when the residual left after the
    loss of any one of its links stays within it in every scenario — whatever failure the
    aggregate (here the mean) calls the worst: the largest residual over every lost link and
    scenario of an enumeration with ``vgtcore.correct``."""
    from placement.search.requirement import smallest_u, worst_value
    model = twin_truss()
    limits = limits_of(model, seed=4)
    coords = configurations(model, 2)
    sc = build_scenarios(model, coords, objective="points", n_jobs=1, limits=limits)
    best, after_any = [], []
    for u in (1, 2, 3):
        problem = Problem(sc, u, "mean", robust="one-failure", measure="residual")
        best.append(search(problem, "exhaustive", n_jobs=1))
        _, _, per = enumeration(model, coords, sc, best[-1].positions[None], "points", "mean",
                                "residual", limits)
        after_any.append(per.max())
        assert worst_value(best[-1]) == pytest.approx(after_any[-1], rel=1e-9)
        assert worst_value(best[-1]) >= best[-1].per_scenario["residual"].max()
    assert after_any[2] < after_any[1] < after_any[0]
    answer = smallest_u(best, 0.5 * (after_any[1] + after_any[2]), "m")
    assert answer.result.u == 3 and answer.record()["value"] == pytest.approx(after_any[2])
    assert smallest_u(best, 0.5 * after_any[2], "m").result is None


def test_a_study_may_ask_for_limits_and_the_residual_under_one_failure(tmp_path):

    from placement.campaign import study_from_dict

    from repo import MODELS
    model = MODELS / "warren8.toml"
    s = study_from_dict({"model": str(model), "objective": "points", "robust": "one-failure",
                         "measure": "residual", "require": 1e-3,
                         "limits": {"max_force": 5e4}}, tmp_path / "s.toml")
    assert (s.robust, s.measure, s.require) == ("one-failure", "residual", 1e-3)


def test_vgt_search_with_limits_the_residual_and_a_requirement_under_one_failure(capsys):
    import json

    from test_limits_placement import WARREN8

    from vgtcli import main
    args = ["search", WARREN8, "--objective", "points", "--method", "exhaustive", "--measure",
            "residual", "--robust", "one-failure", "--max-force", "5e4", "--json", "--quiet"]
    assert main([*args, "-u", "3"]) == 0
    three = json.loads(capsys.readouterr().out)
    assert three["robust"] == "one-failure" and three["unit"] == "m"
    assert three["objective"] == pytest.approx(max(three["failures"]["lost"].values()))
    assert three["failures"]["intact"] <= three["objective"]
    assert main([*args, "-u", "3", "--require", str(1.0001 * three["objective"])]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["required"]["u"] <= 3 and out["required"]["value"] <= 1.0001 * three["objective"]
