"""The bounded correction (vgtcore.correction.bounded) against independent solvers and the theory.

Every case is a least-squares problem ``½|R f + t|²`` (R tall, random; dependent columns
for the rank-deficient cases), so that ``A = RᵀR`` and ``b = Rᵀt`` give
``q(f) = ½ fᵀ A f + bᵀ f = ½|R f + t|² − ½|t|²``: ``scipy.optimize.lsq_linear`` (BVLS) on
(R, −t) and SLSQP on q itself are two references that share no code with box_qp. The KKT
check, the enumeration of active sets and the minimum-norm projection are written here
again, independently of the module.
"""

import itertools

import numpy as np
import pytest
from scipy.optimize import lsq_linear, minimize

from vgtcore import Influence, Statics, model_from_dict, model_to_dict
from vgtcore.correction.bounded import (
    NEWTON_PASSES,
    BoxQPError,
    bounded_beta,
    box_qp,
    kkt_residual,
)
from vgtexamples.models import warren

RTOL_VALUE = 1e-10          # the optimal value, relative
RTOL_KKT = 1e-10            # the KKT residual, relative


# -- cases and references ------------------------------------------------------------------

def make_case(rng, u, deficient=False, inf_share=0.2, tight=(0.3, 1.6)):
    """(R, t, A, b, c): bounds from the unbounded minimum-norm forces times U(tight), so
    that some bind and some do not; a share of the entries without a bound."""
    k = u + 3
    if deficient and u > 1:
        r = int(rng.integers(1, u))                        # rank < u
        base = rng.standard_normal((k, r))
        C = rng.standard_normal((r, u))
        C[:, :r] = np.eye(r)
        R = base @ C
        if u > 2 and rng.random() < 0.5:                   # two collinear links in a chain
            R[:, -1] = R[:, 0]
        R = R[:, rng.permutation(u)]
    else:
        R = rng.standard_normal((k, u))
    t = rng.standard_normal(k)
    A, b = R.T @ R, R.T @ t
    f0 = -np.linalg.pinv(A, rcond=1e-12) @ b
    c = np.abs(f0) * rng.uniform(*tight, u)
    c[rng.random(u) < inf_share] = np.inf
    return R, t, A, b, c


def q(A, b, f):
    return 0.5 * f @ A @ f + b @ f


def kkt(A, b, c, f, at=1e-12):
    """(stationarity, infeasibility), both relative, written independently of the module."""
    g = A @ f + b
    scale = max(np.abs(b).max(), (np.abs(A) @ np.abs(f)).max(), 1e-300)
    finite = np.isfinite(c)
    up = finite & (f >= c * (1 - at))
    lo = finite & (f <= -c * (1 - at))
    stat = np.where(up & lo, 0.0, np.where(up, np.maximum(g, 0), np.where(lo, np.maximum(-g, 0),
                                                                            np.abs(g))))
    infeasible = np.maximum(np.abs(f) - c, 0).max() / max(np.abs(f).max(), 1e-300)
    return stat.max() / scale, infeasible


def bvls(R, t, c):
    return lsq_linear(R, -t, bounds=(-c, c), method="bvls", tol=1e-15, max_iter=1000).x


def slsqp(A, b, c):
    bounds = [(None, None) if np.isinf(ci) else (-ci, ci) for ci in c]
    res = minimize(lambda f: q(A, b, f), np.zeros(b.size), jac=lambda f: A @ f + b,
                   method="SLSQP", bounds=bounds, options={"ftol": 1e-16, "maxiter": 2000})
    return res.x


def close_value(v, ref):
    assert abs(v - ref) <= RTOL_VALUE * max(abs(ref), 1e-300), (v, ref)


def enumerate_min_norm(A, b, c):
    """The minimum-norm optimum by brute force: every sign pattern s ∈ {−1, 0, 1}^u, the face
    solution by pinv (minimum norm on the face), the feasible ones, the best value, the
    smallest norm among those (the minimum-norm optimum is the face solution of its own
    active set)."""
    u = b.size
    best = []
    for s in itertools.product((-1, 0, 1), repeat=u):
        s = np.array(s)
        if np.any((s != 0) & np.isinf(c)):
            continue
        F = s == 0
        f = np.where(F, 0.0, s * np.where(np.isfinite(c), c, 0.0))
        if F.any():
            f[F] = -np.linalg.pinv(A[np.ix_(F, F)], rcond=1e-10) @ (b[F] + A[np.ix_(F, ~F)] @ f[~F])
        if np.all(np.abs(f) <= c * (1 + 1e-9) + 1e-13):
            best.append((q(A, b, f), f))
    low = min(v for v, _ in best)
    optimal = [f for v, f in best if v <= low + 1e-11 * abs(low)]
    return low, min(optimal, key=lambda f: f @ f)


def project_min_norm(R, f_opt, c):
    """Independent minimum-norm optimum for any u: min ½|x|² s.t. R x = R f_opt (the optimal
    set of a least-squares problem, by SLSQP on an orthonormal basis of the row space)."""
    _, sv, Vt = np.linalg.svd(R, full_matrices=False)
    V = Vt[sv > 1e-10 * sv[0]]
    h = V @ f_opt
    bounds = [(None, None) if np.isinf(ci) else (-ci, ci) for ci in c]
    res = minimize(lambda x: 0.5 * x @ x, np.clip(f_opt, -c, c), jac=lambda x: x,
                   method="SLSQP", bounds=bounds,
                   constraints=[{"type": "eq", "fun": lambda x: V @ x - h, "jac": lambda x: V}],
                   options={"ftol": 1e-16, "maxiter": 2000})
    return res.x


CASES = [(u, deficient, seed) for u in range(1, 17) for deficient in (False, True)
         for seed in range(6) if not (deficient and u == 1)]


# -- against the references ------------------------------------------------------------------

@pytest.mark.parametrize("u,deficient,seed", CASES)
def test_value_forces_and_kkt_against_bvls_and_slsqp(u, deficient, seed):
    rng = np.random.default_rng(1000 * u + 100 * deficient + seed)
    R, t, A, b, c = make_case(rng, u, deficient)
    res = box_qp(A, b, c)
    f, v = res.forces, float(res.value)
    stat, infeasible = kkt(A, b, c, f)
    assert stat <= RTOL_KKT and infeasible <= 1e-14
    assert res.kkt <= RTOL_KKT
    assert v == pytest.approx(q(A, b, f), rel=1e-12, abs=1e-14)
    f_bvls, f_sqp = bvls(R, t, c), slsqp(A, b, c)
    close_value(v, q(A, b, f_bvls))
    close_value(v, q(A, b, f_sqp))
    assert res.fallback == 0 and res.min_norm_fallback == 0
    assert res.singular == deficient
    if not deficient:                 # a unique optimum: the forces agree as well
        np.testing.assert_allclose(f, f_bvls, rtol=0, atol=1e-8 * np.abs(f_bvls).max())
        np.testing.assert_allclose(f, f_sqp, rtol=0, atol=1e-6 * np.abs(f_bvls).max())
    else:                             # the minimum norm: BVLS's optimum is not shorter
        assert f @ f <= f_bvls @ f_bvls * (1 + 1e-10)
    active = res.active
    np.testing.assert_array_equal(active == 1, np.isfinite(c) & (f == c))
    np.testing.assert_array_equal(active == -1, np.isfinite(c) & (f == -c))


@pytest.mark.parametrize("u", [4, 8, 16])
@pytest.mark.parametrize("deficient", [False, True])
@pytest.mark.parametrize("scaled", [False, True])
def test_kkt_on_large_random_batches(u, deficient, scaled):
    """600 items per batch, bounds from loose to very tight; ``scaled``: link units spread
    over 10^±2.5 (A → D A D, b → D b, c → c / D), as forces and flexibilities of rods of
    very different stiffness do. Every item meets the KKT conditions, none needs the
    fallback; a sample agrees with SLSQP."""
    rng = np.random.default_rng(7 * u + deficient + 2 * scaled)
    items = [make_case(rng, u, deficient, inf_share=0.3, tight=(0.02, 2.0)) for _ in range(600)]
    A0 = A = np.stack([it[2] for it in items])
    b0 = b = np.stack([it[3] for it in items])
    c0 = c = np.stack([it[4] for it in items])
    if scaled:
        D = 10.0 ** rng.uniform(-2.5, 2.5, b.shape)
        A, b, c = A * D[:, :, None] * D[:, None, :], b * D, c / D
    res = box_qp(A, b, c)
    assert res.fallback == 0 and res.inexact == 0 and res.min_norm_fallback == 0
    worst = max(max(kkt(A[k], b[k], c[k], res.forces[k])) for k in range(len(items)))
    assert worst <= RTOL_KKT and res.kkt.max() <= RTOL_KKT
    assert np.all(res.singular == deficient)
    if not deficient:       # every full-rank item ends within the projected-Newton passes
        assert res.passes <= NEWTON_PASSES + u // 2
    for k in range(0, len(items), 60):                # q is the same in either units
        close_value(float(res.value[k]), q(A0[k], b0[k], slsqp(A0[k], b0[k], c0[k])))


def test_the_cases_bind_some_bounds_and_not_others():
    """The suite is not vacuous: most cases have a bound that binds and a finite one that
    does not, and a good share has several binding."""
    mixed = several = 0
    for u, deficient, seed in CASES:
        rng = np.random.default_rng(1000 * u + 100 * deficient + seed)
        _, _, A, b, c = make_case(rng, u, deficient)
        active = box_qp(A, b, c).active
        mixed += bool((active != 0).any() and ((active == 0) & np.isfinite(c)).any())
        several += int((active != 0).sum() >= 2)
    assert mixed >= 0.5 * len(CASES) and several >= 0.4 * len(CASES)


@pytest.mark.parametrize("seed", range(40))
def test_singular_cases_return_the_minimum_norm_optimum_by_enumeration(seed):
    rng = np.random.default_rng(seed)
    u = int(rng.integers(2, 7))
    _, _, A, b, c = make_case(rng, u, deficient=True)
    res = box_qp(A, b, c)
    low, f_min = enumerate_min_norm(A, b, c)
    close_value(float(res.value), low)
    np.testing.assert_allclose(res.forces, f_min, rtol=0, atol=1e-9 * np.abs(f_min).max())


@pytest.mark.parametrize("u", [7, 9, 12, 16])
def test_singular_cases_return_the_minimum_norm_optimum_by_projection(u):
    rng = np.random.default_rng(u)
    moved = 0
    for _ in range(5):
        R, t, A, b, c = make_case(rng, u, deficient=True)
        res = box_qp(A, b, c)
        ref = project_min_norm(R, bvls(R, t, c), c)
        np.testing.assert_allclose(res.forces, ref, rtol=0, atol=1e-7 * np.abs(ref).max())
        plain = box_qp(A, b, c, min_norm=False).forces
        moved += not np.allclose(plain, ref, rtol=0, atol=1e-6 * np.abs(ref).max())
    assert moved                      # the minimum-norm stage changed some of them


def test_the_minimum_norm_stage_meets_bounds():
    """Two collinear links (identical columns) and a third: the minimum-norm split of the
    pair is equal shares, unless one share would break a limit — then that link sits at its
    limit and the other takes the rest (the projection has to meet a bound)."""
    rng = np.random.default_rng(7)
    R = rng.standard_normal((6, 2))
    R = np.column_stack([R[:, 0], R[:, 0], R[:, 1]])
    t = rng.standard_normal(6)
    A, b = R.T @ R, R.T @ t
    total = -np.linalg.pinv(A) @ b
    s = total[0] + total[1]                           # the pair's combined force
    free = box_qp(A, b, np.inf)
    np.testing.assert_allclose(free.forces[:2], [s / 2, s / 2], rtol=1e-10)
    c = np.array([0.3 * abs(s), np.inf, np.inf])
    res = box_qp(A, b, c)
    np.testing.assert_allclose(res.forces[:2], [np.sign(s) * c[0], s - np.sign(s) * c[0]],
                               rtol=1e-10)
    assert res.min_norm_passes >= 2
    np.testing.assert_allclose(res.value, free.value, rtol=1e-12)     # the bound costs nothing


# -- the unbounded solution ------------------------------------------------------------------

@pytest.mark.parametrize("u", [1, 2, 4, 8, 16])
def test_infinite_bounds_give_the_unbounded_solution(u):
    rng = np.random.default_rng(u)
    R, t = rng.standard_normal((3 * u, u)), rng.standard_normal(3 * u)
    A, b = R.T @ R, R.T @ t
    f0 = np.linalg.solve(A, -b)
    for bound in (np.inf, np.full(u, np.inf), 10 * np.abs(f0) + 1.0):   # none binds
        res = box_qp(A, b, bound)
        assert np.linalg.norm(res.forces - f0) <= 1e-12 * np.linalg.norm(f0)
        assert res.value == pytest.approx(-0.5 * b @ np.linalg.solve(A, b), rel=1e-12)
        assert (res.active == 0).all() and res.passes == 1


@pytest.mark.parametrize("seed", range(10))
def test_infinite_bounds_on_singular_A_give_the_pseudo_inverse_solution(seed):
    rng = np.random.default_rng(seed)
    u = int(rng.integers(2, 17))
    _, _, A, b, _ = make_case(rng, u, deficient=True)
    f0 = -np.linalg.pinv(A, rcond=1e-12) @ b
    res = box_qp(A, b, np.inf)
    assert res.singular
    assert np.linalg.norm(res.forces - f0) <= 1e-10 * np.linalg.norm(f0)
    assert res.value == pytest.approx(q(A, b, f0), rel=1e-12)


# -- monotonicity ----------------------------------------------------------------------------

@pytest.mark.parametrize("seed", range(30))
def test_tighter_bounds_never_lower_the_optimum(seed):
    rng = np.random.default_rng(seed)
    u = int(rng.integers(1, 17))
    _, _, A, b, c = make_case(rng, u, deficient=bool(seed % 2) and u > 1)
    values = [float(box_qp(A, b, np.inf).value)]
    for _ in range(4):
        values.append(float(box_qp(A, b, c).value))
        c = c * rng.uniform(0.4, 1.0, u)              # tighter, entry by entry
        c[np.isinf(c) & (rng.random(u) < 0.5)] = 1.0
    values.append(float(box_qp(A, b, 0.0).value))
    assert values[-1] == 0.0
    for looser, tighter in itertools.pairwise(values):
        assert tighter >= looser - 1e-12 * abs(looser)


@pytest.mark.parametrize("seed", range(30))
def test_adding_a_bounded_link_never_raises_the_optimum(seed):
    rng = np.random.default_rng(seed)
    u = int(rng.integers(1, 16))
    R, t, A, b, c = make_case(rng, u, deficient=bool(seed % 2) and u > 1)
    base = float(box_qp(A, b, c).value)
    for kind in ("new", "dependent"):
        new = rng.standard_normal(R.shape[0]) if kind == "new" else R @ rng.standard_normal(u)
        R2 = np.column_stack([R, new])
        A2, b2 = R2.T @ R2, R2.T @ t
        for c_new in (0.0, 0.1, 1.0, np.inf):
            value = float(box_qp(A2, b2, np.append(c, c_new)).value)
            assert value <= base + 1e-12 * abs(base)
            if c_new == 0.0:
                assert value == pytest.approx(base, rel=1e-12)


# -- β, and the real objectives ----------------------------------------------------------------

@pytest.fixture(scope="module")
def statics():
    return Statics(warren(bays=6, components=True))


@pytest.mark.parametrize("objective", ["energy", "points", "component"])
def test_bounded_beta_is_the_unbounded_beta_without_limits_and_never_below(statics, objective):
    form = Influence(statics).form(objective)
    rng = np.random.default_rng(3)
    for _ in range(10):
        u = int(rng.integers(1, 7))
        S = np.sort(rng.choice(statics.model.n_rods, size=u, replace=False))
        A, b = form.Phi[np.ix_(S, S)], form.g[:, S]               # (u, u) with (L, u): broadcast
        beta = bounded_beta(A, b, form.twoV, np.inf)
        np.testing.assert_allclose(beta, form.beta(S), rtol=1e-10, atol=1e-11)
        res = box_qp(A, b, np.inf)
        scale = np.abs(form.forces(S)).max()
        np.testing.assert_allclose(res.forces, form.forces(S), rtol=0, atol=1e-9 * scale)
        c = 0.5 * np.abs(form.forces(S)).max(axis=0)              # half the largest need
        bounded = bounded_beta(A, b, form.twoV, c)
        assert np.all(bounded >= beta - 1e-12) and np.all(bounded <= 1 + 1e-12)
        forces = box_qp(A, b, c).forces
        assert np.all(np.abs(forces) <= c)
        twoV = np.where(form.twoV > 0, form.twoV, 1.0)
        np.testing.assert_allclose(bounded, np.where(form.twoV > 0, 1 + 2 * box_qp(A, b, c).value
                                                     / twoV, 0.0), rtol=1e-14)


def test_a_twin_link_shares_the_force_equally(statics):
    """T1 and a twin on the same nodes (two collinear rods, Φ_SS singular): the minimum-norm
    forces split the pair's force in halves; with a limit each twin carries at most c."""
    data = model_to_dict(statics.model)
    data["rods"].append(dict(next(r for r in data["rods"] if r["id"] == "T1"), id="T1twin"))
    st = Statics(model_from_dict(data))
    form = Influence(st).energy_form
    S = st.model.rod_indices(["T1", "T1twin", "B2"])
    A, b = form.Phi[np.ix_(S, S)], form.g[:, S]
    alone = box_qp(form.Phi[np.ix_(S[[0, 2]], S[[0, 2]])], form.g[:, S[[0, 2]]], np.inf)
    pair = box_qp(A, b, np.inf)
    assert pair.singular.all()
    np.testing.assert_allclose(pair.forces[:, 0], pair.forces[:, 1], rtol=1e-9)
    np.testing.assert_allclose(pair.forces[:, 0] * 2, alone.forces[:, 0], rtol=1e-9)
    np.testing.assert_allclose(pair.value, alone.value, rtol=1e-10)
    c = np.array([0.25, 0.25, np.inf]) * np.abs(alone.forces[:, 0]).max()
    capped = box_qp(A, b, c)
    assert np.all(np.abs(capped.forces[:, :2]) <= c[:2])
    ref = box_qp(form.Phi[np.ix_(S[[0, 2]], S[[0, 2]])], form.g[:, S[[0, 2]]],
                 np.array([2 * c[0], np.inf]))           # one rod of twice the capacity
    np.testing.assert_allclose(capped.value, ref.value, rtol=1e-10)
    assert capped.kkt.max() <= RTOL_KKT


# -- batches, the fallback, inputs --------------------------------------------------------------

def test_a_batch_gives_what_each_item_gives_alone():
    rng = np.random.default_rng(5)
    u = 6
    items = [make_case(rng, u, deficient=bool(i % 3 == 0)) for i in range(24)]
    A = np.stack([it[2] for it in items]).reshape(4, 6, u, u)
    b = np.stack([it[3] for it in items]).reshape(4, 6, u)
    c = np.stack([it[4] for it in items]).reshape(4, 6, u)
    res = box_qp(A, b, c)
    assert res.forces.shape == (4, 6, u) and res.value.shape == (4, 6)
    for k, (_, _, Ak, bk, ck) in enumerate(items):
        one = box_qp(Ak, bk, ck)
        i, j = divmod(k, 6)
        np.testing.assert_allclose(res.forces[i, j], one.forces, rtol=0,
                                   atol=1e-13 * np.abs(one.forces).max())
        assert res.value[i, j] == pytest.approx(float(one.value), rel=1e-13)
    # one scalar bound for every link, one A for many right-hand sides
    res = box_qp(items[1][2], b[0], 0.5)
    for j in range(6):
        assert res.value[j] == pytest.approx(float(box_qp(items[1][2], b[0, j], 0.5).value),
                                             rel=1e-13)


def test_chunks_do_not_change_the_result():
    rng = np.random.default_rng(8)
    n, u = 20_000, 3                                   # more than one chunk of items
    R = rng.standard_normal((n, 5, u))
    A = np.einsum("nki,nkj->nij", R, R)
    b = np.einsum("nki,nk->ni", R, rng.standard_normal((n, 5)))
    res = box_qp(A, b, 1.0)
    part = box_qp(A[-100:], b[-100:], 1.0)
    np.testing.assert_array_equal(res.forces[-100:], part.forces)
    assert res.kkt.max() <= RTOL_KKT and res.fallback == 0


@pytest.mark.parametrize("deficient", [False, True])
def test_the_per_item_fallback_is_exact(deficient):
    """max_passes=1: every item with a binding bound misses the cap and is finished per item
    (the active-set loop, then for singular items the least-distance NNLS)."""
    rng = np.random.default_rng(11)
    u = 8
    items = [make_case(rng, u, deficient) for _ in range(30)]
    A = np.stack([it[2] for it in items])
    b = np.stack([it[3] for it in items])
    c = np.stack([it[4] for it in items])
    fast, forced = box_qp(A, b, c), box_qp(A, b, c, max_passes=1)
    bound = (box_qp(A, b, c, min_norm=False).active != 0).any(axis=1)   # not done in pass 1
    assert forced.fallback == bound.sum() > 10
    if deficient:
        assert forced.min_norm_fallback > 0
    np.testing.assert_allclose(forced.value, fast.value, rtol=1e-11)
    error = np.abs(forced.forces - fast.forces).max(axis=1)
    assert np.all(error <= 1e-8 * np.abs(fast.forces).max(axis=1))
    assert forced.kkt.max() <= RTOL_KKT


def test_pinned_links_are_zero_and_drop_out():
    rng = np.random.default_rng(4)
    _, _, A, b, c = make_case(rng, 6)
    c[[1, 4]] = 0.0
    res = box_qp(A, b, c)
    assert res.forces[1] == 0.0 and res.forces[4] == 0.0
    keep = [0, 2, 3, 5]
    alone = box_qp(A[np.ix_(keep, keep)], b[keep], c[keep])
    np.testing.assert_allclose(res.forces[keep], alone.forces, rtol=1e-12)
    assert res.value == pytest.approx(float(alone.value), rel=1e-12)
    grad = A @ res.forces + b
    assert res.active[1] == -np.sign(grad[1]) and res.active[4] == -np.sign(grad[4])


def test_degenerate_inputs_are_finite():
    u = 4
    zero = box_qp(np.zeros((u, u)), np.zeros(u), np.inf)
    assert np.all(zero.forces == 0) and zero.value == 0
    b = np.array([1.0, -2.0, 0.5, 0.0])
    lp = box_qp(np.zeros((u, u)), b, np.array([1.0, 2.0, 3.0, 4.0]))     # a linear program
    np.testing.assert_allclose(lp.forces[:3], [-1.0, 2.0, -3.0])
    assert lp.forces[3] == 0 and lp.value == pytest.approx(-1 - 4 - 1.5)
    empty = box_qp(np.zeros((0, 3, 3)), np.zeros((0, 3)), 1.0)
    assert empty.forces.shape == (0, 3) and empty.value.shape == (0,)


def test_unbounded_below_raises_and_a_bound_makes_it_finite():
    A = np.ones((2, 2))                               # two collinear links
    b = np.array([1.0, -1.0])                         # outside range(A): q → −∞ along (−1, 1)
    with pytest.raises(BoxQPError, match="unbounded below"):
        box_qp(A, b, np.inf)
    res = box_qp(A, b, np.array([1.0, np.inf]))      # q = ½ s² − s + 2 f_1, s = f_1 + f_2
    low, _ = enumerate_min_norm(A, b, np.array([1.0, 1e6]))
    np.testing.assert_allclose(res.forces, [-1.0, 2.0], atol=1e-12)
    assert res.value == pytest.approx(-2.5, rel=1e-14)
    close_value(float(res.value), low)
    assert res.fallback == 1                          # the inconsistent face goes per item


@pytest.mark.parametrize("A,b,bound,match", [
    (np.eye(2), np.ones(2), [-1.0, 1.0], "bound must be ≥ 0"),
    (np.eye(2), np.ones(2), [np.nan, 1.0], "bound has NaN"),
    (np.array([[1.0, np.nan], [np.nan, 1.0]]), np.ones(2), 1.0, "A has NaN"),
    (np.eye(2), np.array([1.0, np.inf]), 1.0, "b has NaN or infinite"),
    (np.eye(2), np.ones(3), 1.0, "b must be"),
    (np.ones((2, 3)), np.ones(3), 1.0, "A must be"),
    (np.eye(2), np.ones((4, 2)), np.ones((3, 2)), "do not broadcast"),
    (np.array([[1.0, 0.5], [0.0, 1.0]]), np.ones(2), 1.0, "not symmetric"),
    (np.diag([1.0, -1.0]), np.ones(2), 1.0, "not positive semidefinite"),
    (np.array([[1.0, 2.0], [2.0, 1.0]]), np.ones(2), 1.0, "not positive semidefinite"),
])
def test_bad_inputs_raise_a_one_line_value_error(A, b, bound, match):
    with pytest.raises(ValueError, match=match) as info:
        box_qp(A, b, bound)
    assert isinstance(info.value, BoxQPError) and "\n" not in str(info.value)


def test_bounded_beta_checks_twoV_and_kkt_residual_sees_a_wrong_answer():
    A, b = np.eye(2), np.array([1.0, -3.0])
    with pytest.raises(BoxQPError, match="twoV"):
        bounded_beta(A, b, -1.0, 1.0)
    assert bounded_beta(A, b, 0.0, 1.0) == 0.0
    res = box_qp(A, b, 1.0)
    np.testing.assert_allclose(res.forces, [-1.0, 1.0])
    assert kkt_residual(A, b, 1.0, res.forces) <= 1e-15
    assert kkt_residual(A, b, 1.0, [-1.0, 0.9]) > 1e-3          # not at the optimum
    assert kkt_residual(A, b, 1.0, [-1.0, 1.1]) > 1e-3          # infeasible
