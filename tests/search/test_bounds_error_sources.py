"""Bounds with random load sets (β pools several load columns) and under one-failure: the
root bound, the pool bound of every node and bnb's result stay valid against exhaustive."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from placement.search import Problem, build_scenarios, search
from placement.search.lower_bounds import PoolBound, root_bound, separable
from vgtexamples.models import error_load_sets, warren, with_errors


def _random_scenarios():
    model = with_errors(warren(bays=4, components=True))
    return build_scenarios(model, [model.coords, model.coords * 1.01], loads=error_load_sets(model),
                           n_jobs=1)


def _problems():
    sc = _random_scenarios()
    assert sc.random
    plain = build_scenarios(warren(bays=4), objective="energy", n_jobs=1)
    for aggregate in ("max", "mean"):
        for u in (2, 3):
            yield f"random-{aggregate}-{u}", Problem(sc, u, aggregate)
            yield f"random-one-failure-{aggregate}-{u}", Problem(sc, u, aggregate,
                                                                 robust="one-failure")
            yield f"one-failure-{aggregate}-{u}", Problem(plain, u, aggregate,
                                                          robust="one-failure")


PROBLEMS = dict(_problems())


@pytest.mark.parametrize("name", list(PROBLEMS))
def test_root_bound_and_bnb_are_valid_against_exhaustive(name):
    problem = PROBLEMS[name]
    assert not separable(problem)
    exact = search(problem, "exhaustive", n_jobs=1)
    assert root_bound(problem) <= exact.objective + 1e-12
    bnb = search(problem, "bnb", n_jobs=1)
    assert bnb.objective == pytest.approx(exact.objective, rel=1e-9, abs=1e-12)
    assert bnb.lower_bound <= exact.objective + 1e-12 and bnb.gap == 0
    assert exact.lower_bound == exact.objective
    ga = search(problem, "greedy", n_jobs=1)
    assert ga.lower_bound <= exact.objective + 1e-12


@pytest.mark.parametrize("name", [n for n in PROBLEMS if n.endswith("-2")])
def test_every_node_bound_is_below_its_completions(name):
    """The pool bound of every partial set (pooled, with the lost-link bound under
    one-failure) is at most the objective of each of its completions."""
    problem = PROBLEMS[name]
    sc, u = problem.scenarios, problem.u
    order = np.arange(sc.n_candidates)
    bound = PoolBound(problem, order)
    objective = problem.objective()
    c = sc.n_candidates
    assert bound.root() <= objective(np.array(list(itertools.combinations(range(c), u)))).min() + 1e-12
    for k in range(1, u + 1):
        nodes = np.array(list(itertools.combinations(range(c), k)), dtype=np.intp)
        values = bound(nodes)
        for node, b in zip(nodes, values):
            rest = range(node[-1] + 1, c)
            T = np.array([sorted(list(node) + list(t))
                          for t in itertools.combinations(rest, u - k)], dtype=np.intp)
            if T.size:
                assert b <= objective(T).min() + 1e-12
