"""``robust = "one-failure"``: the value of a placement is the worst over the loss of any one
of its links. Checked against an enumeration (drop each link, re-solve with the direct
formulas), the two evaluation paths against each other, monotonicity, and the methods
against exhaustive enumeration."""

from __future__ import annotations

import importlib
import itertools

import numpy as np
import pytest

from placement.errors import PlacementError
from placement.search import Problem, build_scenarios, search
from vgtcore import Statics, correct
from vgtexamples.models import tower3d, warren

objective_module = importlib.import_module("placement.search.objective.batched")


def enumeration(model, sc, X, aggregate, objective):
    """(values (P,), per lost link (P, u)): every link dropped in turn and the rest corrected
    by vgtcore.correction.direct.correct on a fresh Statics (no shared factorization)."""
    statics = Statics(model)
    per = np.empty(X.shape)
    for p, S in enumerate(X):
        for k in range(S.size):
            rest = [sc.candidates[j] for j in np.delete(S, k)]
            beta = [correct(statics, case, rest, objective).beta if rest else 1.0
                    for case in sc.loads]
            per[p, k] = max(beta) if aggregate == "max" else np.mean(beta)
    return per.max(axis=1), per


CASES = [("warren", lambda: warren(bays=4), "energy"),
         ("warren-points", lambda: warren(bays=4), "points"),
         ("tower", lambda: tower3d(levels=2, seed=2), "energy")]


@pytest.mark.parametrize("name, make, objective", CASES)
@pytest.mark.parametrize("aggregate", ["max", "mean"])
def test_one_failure_values_equal_an_enumeration(name, make, objective, aggregate):
    model = make()
    sc = build_scenarios(model, objective=objective, n_jobs=1)
    rng = np.random.default_rng(5)
    for u in (1, 2, 3):
        X = np.sort(np.array([rng.choice(sc.n_candidates, u, replace=False) for _ in range(12)]), 1)
        obj = Problem(sc, u, aggregate, robust="one-failure").objective()
        ev = obj.evaluate(X, per_scenario=True)
        ref, per = enumeration(model, sc, X, aggregate, objective)
        np.testing.assert_allclose(ev.values, ref, rtol=1e-9, atol=1e-11)
        np.testing.assert_array_equal(ev.lost, np.argmax(per, axis=1))
        flat = ev.beta.reshape(len(X), -1)
        agg = flat.max(axis=1) if aggregate == "max" else flat.mean(axis=1)
        np.testing.assert_allclose(agg, ev.values, rtol=1e-12)       # β of the worst failure
        lost = obj.failures(X)
        flat = lost.reshape(len(X), u, -1)
        np.testing.assert_allclose(flat.max(axis=2) if aggregate == "max" else flat.mean(axis=2),
                                   per, rtol=1e-9, atol=1e-11)
        intact = obj.evaluate(X, intact=True).values
        plain = Problem(sc, u, aggregate).objective()(X)
        np.testing.assert_array_equal(intact, plain)
        assert np.all(ev.values >= intact - 1e-12)


def test_downdate_and_refactorization_agree(monkeypatch):
    """Forcing every block onto the fallback path (u smaller factorizations) gives the same
    values as the Schur-complement downdate, dependent links included (a link twice)."""
    model = warren(bays=5)
    sc = build_scenarios(model, objective="energy", n_jobs=1)
    rng = np.random.default_rng(1)
    X = np.sort(np.array([rng.choice(sc.n_candidates, 4, replace=False) for _ in range(40)]), 1)
    X[0, 1] = X[0, 0]                                      # a dependent (repeated) link
    fast = Problem(sc, 4, robust="one-failure").objective()._failure_beta(X)
    monkeypatch.setattr(objective_module, "DOWNDATE_TOL", 2.0)
    slow = Problem(sc, 4, robust="one-failure").objective()._failure_beta(X)
    np.testing.assert_allclose(fast, slow, rtol=1e-9, atol=1e-12)


def test_one_failure_value_never_rises_with_a_link():
    model = tower3d(levels=2, seed=2)
    sc = build_scenarios(model, objective="energy", n_jobs=1)
    rng = np.random.default_rng(3)
    for u in (2, 3, 4):
        small = Problem(sc, u, robust="one-failure").objective()
        large = Problem(sc, u + 1, robust="one-failure").objective()
        for _ in range(20):
            S = rng.choice(sc.n_candidates, u + 1, replace=False)
            assert large.value(np.sort(S)) <= small.value(np.sort(S[:u])) + 1e-12


@pytest.mark.parametrize("aggregate", ["max", "mean"])
def test_methods_find_the_enumerated_one_failure_optimum(aggregate):
    model = warren(bays=4)
    sc = build_scenarios(model, objective="energy", n_jobs=1)
    for u in (2, 3):
        problem = Problem(sc, u, aggregate, robust="one-failure")
        X = np.array(list(itertools.combinations(range(sc.n_candidates), u)))
        best = enumeration(model, sc, X, aggregate, "energy")[0].min()
        for method in ("exhaustive", "bnb", "ga"):
            result = search(problem, method, seed=3, n_jobs=1)
            assert result.objective == pytest.approx(best, rel=1e-9), method


def test_unknown_robust_is_refused():
    sc = build_scenarios(warren(bays=3), n_jobs=1)
    with pytest.raises(PlacementError, match="unknown robust 'two'"):
        Problem(sc, 2, robust="two")
