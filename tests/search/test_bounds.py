"""Lower bounds (placement.search.lower_bounds): never above the exhaustive optimum on random and
physical problems (nearly dependent links included), exact where the theory says so, and the
coupled blocks against the self-stresses of the truss."""

import itertools
import re

import numpy as np
import pytest
from scipy.linalg import null_space
from scipy.optimize import linprog
from scipy.sparse.csgraph import connected_components

from placement.search import Problem, build_scenarios, search
from placement.search.lower_bounds import (
    LagrangianBound,
    base_beta,
    block_options,
    coupling_blocks,
    lagrange_weights,
    relative_gap,
    root_bound,
    scenario_gains,
    semidefinite_factor,
    split_blocks,
)
from placement.search.scenarios import ScenarioSet
from vgtcore import Statics, load_model, model_from_dict, model_to_dict
from vgtexamples.models import tower3d, vgt4_configurations, warren

from repo import MODELS, ROOT


def random_set(rng, sizes, M=2, L=2, eps=1e-6) -> ScenarioSet:
    """A scenario set whose Φ_m = B_mᵀ B_m is block diagonal over blocks of ``sizes`` rods
    (in a random order of positions), some blocks rank deficient, and in most blocks two
    nearly dependent columns (B[:, 1] = B[:, 0] + eps · noise); g = Bᵀ e lies in range(Φ)
    and 2V = |e|² + extra energy no link reaches."""
    c = sum(sizes)
    Phi, g, twoV = np.zeros((M, c, c)), np.zeros((M, L, c)), np.zeros((M, L))
    for m in range(M):
        parts = []
        for b in sizes:
            B = rng.normal(size=(b + 1 if rng.random() < 0.5 else max(1, b - 1), b))
            if b >= 2 and rng.random() < 0.7:
                B[:, 1] = B[:, 0] + eps * rng.normal(size=B.shape[0])
            parts.append(B)
        rows = sum(B.shape[0] for B in parts)
        Bm, r, col = np.zeros((rows, c)), 0, 0
        for B in parts:
            Bm[r:r + B.shape[0], col:col + B.shape[1]] = B
            r, col = r + B.shape[0], col + B.shape[1]
        Bm *= rng.uniform(0.5, 2.0, size=c)
        e = rng.normal(size=(L, rows))
        Phi[m], g[m] = Bm.T @ Bm, e @ Bm
        twoV[m] = (e ** 2).sum(axis=1) + rng.uniform(0.0, 1.0, size=L) * rows
    perm = rng.permutation(c)
    return ScenarioSet(objective="energy", Phi=Phi[:, perm][:, :, perm], g=g[:, :, perm],
                       twoV=twoV, configurations=tuple(f"m{i}" for i in range(M)),
                       loads=tuple(f"l{i}" for i in range(L)),
                       candidates=tuple(f"r{i}" for i in range(c)), rod_indices=np.arange(c),
                       components=tuple("a" if i % 2 else "b" for i in range(c)))


def random_sizes(rng, c):
    sizes = []
    while sum(sizes) < c:
        sizes.append(int(min(c - sum(sizes), rng.choice([1, 1, 2, 3, 4, 6]))))
    return sizes


def brute_force(problem):
    X = np.array(list(itertools.combinations(range(problem.n_candidates), problem.u)))
    return float(problem.objective()(X[problem.feasible(X)]).min())


def test_the_bound_never_exceeds_the_optimum_on_random_problems():
    rng = np.random.default_rng(16)
    slack = []
    for trial in range(24):
        sc = random_set(rng, random_sizes(rng, int(rng.integers(6, 12))),
                        M=int(rng.integers(1, 4)), L=int(rng.integers(1, 3)),
                        eps=10 ** rng.uniform(-9, -3))
        for aggregate in ("max", "mean"):
            for u in (1, 2, 3):
                problem = Problem(sc, u, aggregate)
                optimum = brute_force(problem)
                bound = root_bound(problem)
                assert 0.0 <= bound <= optimum + 1e-12, (trial, aggregate, u)
                slack.append(optimum - bound)
                limited = search(problem, "bnb", n_jobs=1, node_limit=3, node_batch=2)
                assert limited.lower_bound <= optimum + 1e-12
    assert max(slack) > 1e-3          # not a trivially tight family: the bounds are tested


def test_the_bound_is_valid_on_trusses_with_dependent_and_coupled_links():
    # warren8 (determinate: every rod a block), its points form (one coupled block), a
    # redundant 3D tower (one block of 36), and a Warren truss with chord T1 doubled (two
    # collinear rods between the same nodes: exactly dependent links)
    data = model_to_dict(warren(bays=3))
    twin = next(r for r in data["rods"] if r["id"] == "T1")
    data["rods"].append({**twin, "id": "T1b"})
    doubled = model_from_dict(data)
    cases = [(load_model(MODELS / "warren8.toml"), "energy"),
             (load_model(MODELS / "warren8.toml"), "points"),
             (tower3d(levels=2), "energy"), (doubled, "energy")]
    for model, objective in cases:
        sc = build_scenarios(model, objective=objective, n_jobs=1)
        for aggregate in ("max", "mean"):
            for u in (2, 3):
                problem = Problem(sc, u, aggregate)
                optimum = search(problem, "exhaustive", n_jobs=1).objective
                assert root_bound(problem) <= optimum + 1e-12, (model.name, objective, u)


def test_the_mean_bound_is_the_optimum_when_every_block_is_enumerated():
    # fact 3 with the uniform λ is the mean itself, decomposed over blocks (fact 2): the
    # knapsack over the blocks' exact options is the optimum, not just below it
    rng = np.random.default_rng(3)
    for _ in range(6):
        sc = random_set(rng, random_sizes(rng, 10), M=2, L=2)
        for u in (1, 2, 3, 4):
            problem = Problem(sc, u, "mean")
            assert root_bound(problem) == pytest.approx(brute_force(problem), abs=1e-12)


def test_gains_add_up_over_the_coupled_blocks():
    full, configs = vgt4_configurations()
    sc = build_scenarios(full, configs, n_jobs=1)
    problem = Problem(sc, 5)
    blocks = coupling_blocks(sc)
    options = block_options(problem, blocks, problem.objective())
    index = {(int(b), tuple(r[r >= 0])): o for o, (b, r) in
             enumerate(zip(options.block, options.rods))}
    rng = np.random.default_rng(0)
    X = np.sort(np.array([rng.choice(93, 5, replace=False) for _ in range(200)]), axis=1)
    beta = problem.objective().beta(X).reshape(len(X), -1)
    for S, b in zip(X, beta):
        parts = [index[(k, tuple(np.intersect1d(S, blk)))] for k, blk in enumerate(blocks)
                 if np.intersect1d(S, blk).size]
        additive = base_beta(sc) - options.gain[parts].sum(axis=0)
        np.testing.assert_allclose(additive, b, rtol=0, atol=1e-12)


def test_blocks_are_the_self_stresses_of_the_truss():
    # independent of Φ: the self-stresses are the null space of H (H x = 0, rod forces in
    # equilibrium); Φ = k^{-1/2} (I − P_N) k^{-1/2} with P_N the projection on k^{-1/2} x,
    # and rods are coupled exactly when a chain of self-stresses links them
    model = load_model(MODELS / "vgt4.toml")
    statics = Statics(model)
    sc = build_scenarios(model, n_jobs=1)
    H = statics.H.toarray()
    k = model.axial_stiffness
    N = null_space(H @ np.diag(np.sqrt(k)))                     # k^{1/2} y: y = k^{-1/2} x
    rods = sc.rod_indices
    P = N @ N.T
    Phi = (np.eye(model.n_rods) - P) / np.sqrt(np.outer(k, k))
    np.testing.assert_allclose(sc.Phi[0], Phi[np.ix_(rods, rods)], rtol=0,
                               atol=1e-9 * Phi.diagonal().max())
    assert N.shape[1] == 5                                      # 97 rods, 92 free DOFs
    coupled = np.abs(P[np.ix_(rods, rods)]) > 1e-9
    _, label = connected_components(coupled, directed=False)
    expected = sorted((np.flatnonzero(label == j) for j in range(label.max() + 1)),
                      key=lambda b: b[0])
    found = coupling_blocks(sc)
    assert [b.tolist() for b in found] == [b.tolist() for b in expected]
    assert sorted(b.size for b in found)[-4:] == [6, 6, 6, 11]


def test_the_knapsack_over_blocks_is_the_best_weighted_choice():
    rng = np.random.default_rng(5)
    sc = random_set(rng, [1, 3, 2, 1, 2], M=2, L=2)
    problem = Problem(sc, 3)
    blocks = coupling_blocks(sc)
    options = block_options(problem, blocks, problem.objective())
    weights = rng.dirichlet(np.ones(4), size=3)
    order = rng.permutation(options.n_blocks)
    bound = LagrangianBound(weights, options, order, 3)
    groups = [options.of_block(b) for b in order]
    for level in range(len(groups) + 1):
        for slots in range(4):
            best = np.full(3, -np.inf)
            for pick in itertools.product(*groups[level:]):
                if options.size[list(pick)].sum() <= slots:
                    best = np.maximum(best, weights @ options.gain[list(pick)].sum(axis=0))
            np.testing.assert_allclose(bound.D[level, :, slots], best, rtol=0, atol=1e-14)


def test_the_weights_do_at_least_as_well_as_the_linear_relaxation():
    # for λ = the duals, the knapsack over integral choices is a bound at least as high as
    # the relaxation's own value, solved here independently over every option
    full, configs = vgt4_configurations()
    sc = build_scenarios(full, configs, n_jobs=1)
    for u in (2, 3):
        problem = Problem(sc, u)
        enumerated, pooled = split_blocks(coupling_blocks(sc), u, sc.n_scenarios)
        assert not pooled
        options = block_options(problem, enumerated, problem.objective())
        n, n_s = options.gain.shape
        A_ub = np.vstack([np.hstack([-options.gain.T, -np.ones((n_s, 1))]),
                          np.r_[options.size, 0.0][None, :]])
        A_eq = np.zeros((options.n_blocks, n + 1))
        A_eq[options.block, np.arange(n)] = 1.0
        lp = linprog(np.r_[np.zeros(n), 1.0], A_ub=A_ub, b_ub=np.r_[-base_beta(sc), u],
                     A_eq=A_eq, b_eq=np.ones(options.n_blocks),
                     bounds=[(0, 1)] * n + [(None, None)], method="highs")
        lam = lagrange_weights(options, base_beta(sc), u)
        assert lam.min() >= 0 and lam.sum() == pytest.approx(1.0)
        bound = root_bound(problem)
        assert bound >= lp.fun - 1e-9
        assert bound <= search(problem, "exhaustive", n_jobs=2).objective + 1e-12


def test_a_lazy_set_gives_the_same_blocks_and_bound():
    full, configs = vgt4_configurations()
    names = list(configs)[:3]
    part = {n: configs[n] for n in names}
    dense = build_scenarios(full, part, n_jobs=1, storage="dense")
    lazy = build_scenarios(full, part, n_jobs=1, storage="lazy")
    assert ([b.tolist() for b in coupling_blocks(lazy)]
            == [b.tolist() for b in coupling_blocks(dense)])
    for u in (1, 3):
        assert root_bound(Problem(lazy, u)) == pytest.approx(root_bound(Problem(dense, u)),
                                                             rel=1e-12)


def test_gap_and_gains_helpers():
    assert relative_gap(0.5, 0.4) == pytest.approx(0.2)
    assert relative_gap(0.5, 0.5) == 0.0 and relative_gap(0.5, 0.6) == 0.0
    assert relative_gap(0.0, 0.0) == 0.0
    sc = random_set(np.random.default_rng(1), [2, 1])
    sc = ScenarioSet(**{**sc.__dict__, "twoV": np.array([[1.0, 0.0], [2.0, 3.0]])})
    beta = np.array([[[0.25, 0.0], [0.5, 1.0]]])
    np.testing.assert_array_equal(scenario_gains(beta, sc), [[0.75, 0.0, 0.5, 0.0]])
    np.testing.assert_array_equal(base_beta(sc), [1.0, 0.0, 1.0, 1.0])


def test_the_docs_example_runs():
    text = (ROOT / "docs" / "bounds.md").read_text(encoding="utf-8")
    code = re.search(r"## Example\s+```python\n(.*?)```", text, re.S).group(1)
    scope = {}
    exec(compile(code, "docs/bounds.md", "exec"), scope)
    greedy, bnb, stopped = scope["greedy"], scope["bnb"], scope["stopped"]
    assert bnb.gap == 0.0 and bnb.lower_bound == bnb.objective
    assert greedy.lower_bound <= bnb.objective <= greedy.objective
    assert 0.0 < greedy.gap == pytest.approx(relative_gap(greedy.objective, greedy.lower_bound))
    assert not stopped.info["certified"] and stopped.lower_bound <= bnb.objective


def test_the_blocked_pool_factor_gives_every_pool_its_projection():
    # q(R) for every leading pool R from the prefix sums of y² (PoolBound), against the
    # pseudo-inverse, for a rank-deficient Φ larger than one panel (and a dependent column)
    rng = np.random.default_rng(2)
    M, n, L, rank = 2, 150, 2, 110
    B = rng.normal(size=(M, rank, n))
    B[:, :, 7] = B[:, :, 3]
    A, G = B.transpose(0, 2, 1) @ B, rng.normal(size=(M, L, rank)) @ B
    floor = 1e-14 * np.diagonal(A, axis1=1, axis2=2).max(axis=1)
    blocked, y = semidefinite_factor(A, G, floor)
    single, y1 = semidefinite_factor(A, G, floor, panel=1)
    for p in (5, 64, 100, 130, 150):
        ref = np.array([[G[m, l, :p] @ np.linalg.pinv(A[m, :p, :p], rcond=1e-10) @ G[m, l, :p]
                         for l in range(L)] for m in range(M)])
        for yy in (y, y1):
            np.testing.assert_allclose((yy[:, :, :p] ** 2).sum(axis=2), ref, rtol=1e-10)
    np.testing.assert_allclose(blocked[:, :100, :100], single[:, :100, :100], rtol=0,
                               atol=1e-9 * np.abs(single).max())
