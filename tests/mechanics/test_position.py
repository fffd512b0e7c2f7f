"""Direct (eqs 40-59) and inverse (eqs 60-79) position problems: closed forms, quadratic
convergence, the safeguarded direct step, dense and sparse assembly, SciPy's SLSQP on the
same constrained minimum, the paper's Figs. 6 and 7."""

import os
from unittest import mock

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.optimize import minimize

from vgtcore import (
    ConvergenceError,
    ModelError,
    SingularStructureError,
    load_model,
    model_from_dict,
    model_to_dict,
)
from vgtcore.geometry import expanded_rod_vectors
from vgtcore.linalg import factorize
from vgtcore.position import (
    assembly,
    direct,
    inverse,
    mirrored_components,
    solve_direct,
    solve_direct_sequence,
    solve_inverse,
    solve_inverse_sequence,
)
from vgtcore.position.assembly import Assembly, local_terms, newton_terms, rod_weights
from vgtcore.position.direct import NEWTON_RANGE, STEP_CAP
from vgtcore.position.lean import Rods
from vgtexamples.models import FOURBAR, STEEL, circle_intersection, fourbar, platform, side_of

from repo import MODELS


def fig6():
    return load_model(f"{MODELS}/fig6.toml")


def fig7():
    return load_model(f"{MODELS}/fig7.toml")


def edit(model, **rods):
    """A copy of ``model`` with rod fields changed: edit(m, a1={"stiffness": 5.0})."""
    d = model_to_dict(model)
    for rod in d["rods"]:
        rod.update(rods.get(rod["id"], {}))
    return model_from_dict(d, source=model.source)


def rod_errors(model, X, kinds=("rod",)):
    idx = model.rods_of_kind(*kinds)
    l = np.linalg.norm(X[model.rod_nodes[idx, 1]] - X[model.rod_nodes[idx, 0]], axis=1)
    return np.abs(l - model.lengths[idx])


def triangle_chain(bays):
    """A 2D arm of rigid triangles b(j-1)-b(j)-t(j) (component c<j>) hinged at b(j-1); the
    top chords t(j-1)-t(j) are actuators; b0 and t0 pinned. 4·bays free DOFs."""
    nodes = {f"{row}{j}": [float(j), y] for j in range(bays + 1) for row, y in (("b", 0.0),
                                                                            ("t", 0.5))}
    rods = []
    for j in range(1, bays + 1):
        rods += [{"id": f"r{j}{a}{b}", "nodes": [a, b], "component": f"c{j}"}
                 for a, b in ((f"b{j - 1}", f"b{j}"), (f"b{j - 1}", f"t{j}"), (f"b{j}", f"t{j}"))]
        rods.append({"id": f"a{j}", "nodes": [f"t{j - 1}", f"t{j}"], "kind": "actuator"})
    return model_from_dict({"dim": 2, "defaults": STEEL, "nodes": nodes, "rods": rods,
                            "supports": {"b0": ["x", "y"], "t0": ["x", "y"]}}, source="chain")


def lagrangian_terms(m, x, springs, s, D, cons, lam, free=None, border=None):
    """Gradient and Newton matrix of Λ (eqs 63, 77; bordered as eq 74 with ``border``)."""
    X = x.reshape(m.coords.shape)
    local = local_terms(X, m.rod_nodes)
    asm = Assembly(m, np.arange(X.size) if free is None else free, border)
    return newton_terms(asm, local, rod_weights(local[0], springs, s, D, cons, lam))


@pytest.mark.parametrize("build", [fig7, platform])
def test_gradient_and_hessian_of_eqs_59_77_match_finite_differences(build, monkeypatch):
    """Λ = ½ Σ s (d − D)² + Σ λ (l − L) at a distorted configuration (δD ≠ 0, λ ≠ 0); the
    sparse assembly equals the dense one, and the border of eq 74 holds the h_i."""
    m = build()
    rng = np.random.default_rng(3)
    X = m.coords + 0.05 * rng.standard_normal(m.coords.shape)
    springs, cons = m.rods_of_kind("actuator", "spring"), m.rods_of_kind("rod")
    s = rng.uniform(0.5, 2.0, springs.size)
    D, L = m.lengths[springs], m.lengths[cons]
    lam = rng.standard_normal(cons.size)
    args = (springs, s, D, cons, lam)

    def Lagrangian(x):
        Xk = x.reshape(X.shape)
        l = np.linalg.norm(Xk[m.rod_nodes[:, 1]] - Xk[m.rod_nodes[:, 0]], axis=1)
        return 0.5 * np.sum(s * (l[springs] - D) ** 2) + lam @ (l[cons] - L)

    x = X.ravel()
    grad, hess = lagrangian_terms(m, x, *args)
    assert isinstance(hess, np.ndarray)
    h = 1e-6
    E = np.eye(X.size)
    fd_grad = np.array([(Lagrangian(x + h * e) - Lagrangian(x - h * e)) / (2 * h) for e in E])
    fd_hess = np.array([(lagrangian_terms(m, x + h * e, *args)[0]
                         - lagrangian_terms(m, x - h * e, *args)[0]) / (2 * h) for e in E])
    np.testing.assert_allclose(grad, fd_grad, atol=1e-8)
    np.testing.assert_allclose(hess, fd_hess, atol=1e-7)
    np.testing.assert_allclose(hess, hess.T, atol=1e-14)
    free = m.free_dofs
    C_T = expanded_rod_vectors(X, m.rod_nodes[cons]).toarray()[free]
    B = lagrangian_terms(m, x, *args, free=free, border=cons)[1]
    np.testing.assert_allclose(B, np.block([[hess[np.ix_(free, free)], C_T],
                                            [C_T.T, np.zeros((cons.size, cons.size))]]),
                               atol=1e-14)
    monkeypatch.setattr(assembly, "DENSE_LIMIT", 0)
    grad_s, B_s = lagrangian_terms(m, x, *args, free=free, border=cons)
    assert sp.issparse(B_s)
    np.testing.assert_allclose(B_s.toarray(), B, atol=1e-14)
    np.testing.assert_allclose(grad_s, grad[free], atol=1e-14)


def run_both_assemblies(monkeypatch, solve, n_free):
    """``solve()`` with dense (DENSE_LIMIT = n_free) then sparse (n_free − 1) assembly; checks
    that every factorized matrix is of the expected kind."""
    results = []
    monkeypatch.setattr("vgtcore.position.lean.LEAN_LIMIT", 0)          # the general path
    for limit, dense in ((n_free, True), (n_free - 1, False)):
        monkeypatch.setattr(assembly, "DENSE_LIMIT", limit)
        with (mock.patch.object(direct, "factorize", wraps=factorize) as spy,
              mock.patch.object(inverse, "factorize", spy)):
            results.append(solve())
        assert spy.call_count > 0
        assert all(isinstance(c.args[0], np.ndarray) == dense for c in spy.call_args_list)
    return results


def test_dense_and_sparse_paths_give_the_same_direct_iterates(monkeypatch):
    m = triangle_chain(6)
    acts = m.rods_of_kind("actuator")
    wave = np.sin(np.arange(acts.size))
    settings = [{m.rod_ids[i]: m.lengths[i] * (1 + f * w) for i, w in zip(acts, wave)}
                for f in (0.04, 0.08, 0.03)]
    dense, sparse = run_both_assemblies(
        monkeypatch, lambda: solve_direct_sequence(m, settings, tol=1e-13), m.free_dofs.size)
    assert dense.nit == sparse.nit
    for a, b in zip(dense.steps, sparse.steps):
        for key in ("phi", "max_length_error", "step_norm"):
            np.testing.assert_allclose(a.history[key], b.history[key], rtol=1e-9, atol=1e-12)
        assert a.history["safeguarded"] == b.history["safeguarded"]
        np.testing.assert_allclose(a.x, b.x, atol=1e-12)
    kinds = dense.steps[0].history["safeguarded"]
    assert any(kinds) and not all(kinds)            # Gauss–Newton and eq-59 steps both taken


def test_dense_and_sparse_paths_give_the_same_inverse_iterates(monkeypatch):
    m = triangle_chain(6)
    tip = m.coords[m.node_index("t6")]
    targets = [{"t6": tip + [-0.02 * k, 0.05 * k]} for k in (1, 2, 3)]
    dense, sparse = run_both_assemblies(
        monkeypatch, lambda: solve_inverse_sequence(m, targets), m.free_dofs.size - 2)
    assert dense.nit == sparse.nit
    for a, b in zip(dense.steps, sparse.steps):
        for key in ("phi", "constraint_sq", "step_norm"):
            np.testing.assert_allclose(a.history[key], b.history[key], rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(a.x, b.x, atol=1e-12)
        np.testing.assert_allclose(list(a.multipliers.values()), list(b.multipliers.values()),
                                   rtol=1e-9, atol=1e-9)


# ---------------------------------------------------------------------------------------
# direct problem
# ---------------------------------------------------------------------------------------

@pytest.mark.parametrize("stroke", [0.8, 0.95, 1.1, 1.25])
def test_fourbar_output_angle_matches_closed_form(stroke):
    m = fourbar()
    f = FOURBAR
    s0 = m.lengths[m.rod_index("act")]
    res = solve_direct(m, {"act": stroke * s0}, tol=1e-13)
    B0, C0 = m.coords[m.node_index("B")], m.coords[m.node_index("C")]
    B = circle_intersection(f["A"], f["a"], f["E"], stroke * s0, side_of(f["A"], f["E"], B0))
    C = circle_intersection(B, f["b"], f["D"], f["c"], side_of(B0, f["D"], C0))
    psi = np.arctan2(C[1] - f["D"][1], C[0] - f["D"][0])
    Cx = res.x[m.node_index("C")]
    assert abs(np.arctan2(Cx[1] - f["D"][1], Cx[0] - f["D"][0]) - psi) < 1e-10
    np.testing.assert_allclose(res.x[m.node_index("B")], B, atol=1e-10)
    assert res.max_length_error < 1e-10 * m.lengths.mean()


def test_two_link_arm_matches_closed_form():
    """Links O-E and E-T; actuators G-E (moves the elbow) and O-T (the reach)."""
    l1, l2 = 1.0, 0.8
    E0 = l1 * np.array([np.cos(1.0), np.sin(1.0)])
    T0 = E0 + l2 * np.array([np.cos(-0.3), np.sin(-0.3)])
    m = model_from_dict({
        "dim": 2, "defaults": STEEL,
        "nodes": {"O": [0, 0], "G": [1.0, 0], "E": E0.tolist(), "T": T0.tolist()},
        "rods": [{"id": "OE", "nodes": ["O", "E"]}, {"id": "ET", "nodes": ["E", "T"]},
                 {"id": "aE", "nodes": ["G", "E"], "kind": "actuator"},
                 {"id": "aT", "nodes": ["O", "T"], "kind": "actuator"}],
        "supports": {"O": ["x", "y"], "G": ["x", "y"]}}, source="arm")
    sE, sT = 0.9 * m.lengths[2], 1.1 * m.lengths[3]
    res = solve_direct(m, {"aE": sE, "aT": sT}, tol=1e-13)
    E = circle_intersection([0, 0], l1, [1.0, 0], sE, side_of([0, 0], [1, 0], E0))
    T = circle_intersection([0, 0], sT, E, l2, side_of([0, 0], E0, T0))
    np.testing.assert_allclose(res.x[2:], [E, T], atol=1e-10)


def test_3d_tripod_matches_trilateration():
    """A node on three actuator legs from fixed ground points: closed-form trilateration."""
    g = np.array([[0, 0, 0], [1.2, 0, 0], [0.3, 1.0, 0]], dtype=float)
    P0 = np.array([0.5, 0.4, 1.0])
    m = model_from_dict({
        "dim": 3, "defaults": STEEL,
        "nodes": {"g0": g[0].tolist(), "g1": g[1].tolist(), "g2": g[2].tolist(), "P": P0.tolist()},
        "rods": [{"id": f"a{i}", "nodes": [f"g{i}", "P"], "kind": "actuator"} for i in range(3)],
        "supports": {f"g{i}": ["x", "y", "z"] for i in range(3)}}, source="tripod")
    r = m.lengths * np.array([1.1, 0.95, 1.05])
    res = solve_direct(m, {f"a{i}": r[i] for i in range(3)}, tol=1e-13)
    # trilateration in the plane z = 0 of the ground points
    x = (r[0] ** 2 - r[1] ** 2 + 1.2 ** 2) / (2 * 1.2)
    y = (r[0] ** 2 - r[2] ** 2 + 0.3 ** 2 + 1.0 ** 2 - 2 * 0.3 * x) / (2 * 1.0)
    z = np.sqrt(r[0] ** 2 - x ** 2 - y ** 2)
    np.testing.assert_allclose(res.x[3], [x, y, z], atol=1e-10)


def test_3d_platform_reaches_the_lengths():
    m = platform()
    target = {f"a{i}": m.lengths[m.rod_index(f"a{i}")] * (1 + 0.1 * (i - 1)) for i in range(3)}
    res = solve_direct(m, target)
    L = m.lengths.copy()
    for k, v in target.items():
        L[m.rod_index(k)] = v
    l = np.linalg.norm(res.x[m.rod_nodes[:, 1]] - res.x[m.rod_nodes[:, 0]], axis=1)
    np.testing.assert_allclose(l, L, atol=1e-10)
    np.testing.assert_array_equal(res.x[:3], m.coords[:3])       # supports do not move


@pytest.mark.parametrize("build, setting", [
    (fourbar, {"act": 1.3}),
    (platform, {"a0": 1.25, "a1": 0.95}),
])
def test_direct_newton_converges_quadratically(build, setting, monkeypatch):
    monkeypatch.setattr("vgtcore.position.lean.LEAN_LIMIT", 0)          # the general path (eq 59)
    m = build()
    res = solve_direct(m, {k: v * m.lengths[m.rod_index(k)] for k, v in setting.items()},
                       tol=1e-14)
    e = np.array(res.history["max_length_error"])
    assert res.nit >= 3
    pairs = [(e[k], e[k + 1]) for k in range(len(e) - 1) if e[k] > 1e-6]
    assert pairs and max(b / a ** 2 for a, b in pairs) < 5.0     # e_{k+1} <= C e_k², C in 1/m
    assert not any(res.history["safeguarded"][-2:])             # the last steps: eq-59 Newton
    assert len(res.history["step_norm"]) == res.nit and len(res.history["phi"]) == res.nit + 1


def test_direct_refuses_a_mechanism():
    with pytest.raises(SingularStructureError, match="mechanism"):
        solve_direct(platform(drop_actuator=True), {"a0": 1.3})


def test_direct_unreachable_length_raises_with_progress():
    """Out of reach: the error says so, with the closest length reached — the crank fully
    extended, |AE| + a in closed form — and how the one Newton run ended."""
    m = fourbar()
    reach = np.linalg.norm(FOURBAR["E"]) + FOURBAR["a"]
    with pytest.raises(ConvergenceError, match=r"phi = .*max length error = .*iterations") as e:
        solve_direct(m, {"act": 1.2 * reach})
    text = str(e.value)
    assert f"act = {1.2 * reach:.10g} is out of reach: the assembly stops at act = " in text
    stop = float(text.split("stops at act = ")[1].split()[0])
    assert reach - 1e-5 * reach < stop <= reach * (1 + 1e-12)


def test_inverse_target_out_of_reach_names_the_closest_point():
    """Targets along a line out of the workspace: the point where the assembly stops is at the
    edge of it — there the three actuators' reachable set ends (checked by solving just
    short of it, and failing just beyond)."""
    m = fig7()
    with pytest.raises(ConvergenceError, match=r"target P = \(6, 2\) is out of reach: along "
                                               r"the straight line from \(2\.8, 2\)") as e:
        solve_inverse(m, {"P": [6.0, 2.0]})
    x = float(str(e.value).split("stops at P = (")[1].split(",")[0])
    assert 2.8 < x < 6.0
    solve_inverse(m, {"P": [x - 1e-3, 2.0]})                   # reachable just short of it
    with pytest.raises(ConvergenceError):
        solve_inverse(m, {"P": [x + 0.05, 2.0]})


def test_direct_just_out_of_reach_stalls_on_the_eq59_path(monkeypatch):
    """A length a hair beyond full extension: Newton on eq 40 settles at the nearest
    geometry with its steps shrinking below tol · ℓ, and says it stalled."""
    m = fourbar()
    reach = np.linalg.norm(FOURBAR["E"]) + FOURBAR["a"]
    monkeypatch.setattr("vgtcore.position.lean.LEAN_LIMIT", 0)
    with pytest.raises(ConvergenceError, match="stalled: the lengths cannot be reached"):
        solve_direct(m, {"act": (1 + 1e-7) * reach})


def test_direct_length_validation():
    m = edit(fourbar(), act={"max_length": 2.5})
    with pytest.raises(ModelError, match="not an actuator"):
        solve_direct(m, {"AB": 1.0})
    with pytest.raises(ModelError, match="outside its bounds"):
        solve_direct(m, {"act": 2.6})


def test_direct_sequence_is_warm_started_and_names_a_failing_step():
    m = fourbar()
    s0 = m.lengths[m.rod_index("act")]
    settings = [{"act": s0 * f} for f in (1.02, 1.04, 1.06, 1.08)]
    seq = solve_direct_sequence(m, settings)
    assert len(seq.nit) == 4 and seq.total_nit == sum(seq.nit)
    np.testing.assert_allclose(seq.steps[-1].x, solve_direct(m, settings[-1]).x, atol=1e-9)
    assert max(seq.nit) < solve_direct(m, settings[-1]).nit + 1
    bad = settings[:2] + [{"act": 10.0}] + settings[2:]
    with pytest.raises(ConvergenceError, match="step 3 of 5"):
        solve_direct_sequence(m, bad)


# ---------------------------------------------------------------------------------------
# inverse problem
# ---------------------------------------------------------------------------------------

def slsqp_inverse(model, targets, bounds=None):
    """The same constrained minimum (eqs 38-39) by SciPy's SLSQP, from the same start."""
    X0 = model.coords.copy()
    fixed = model.fixed.copy()
    for node, xy in targets.items():
        X0[model.node_index(node)] = xy
        fixed[model.node_index(node)] = True
    free = np.flatnonzero(~fixed.ravel())
    spr, rods = model.rods_of_kind("actuator", "spring"), model.rods_of_kind("rod")
    rods = rods[~fixed[model.rod_nodes[rods]].all(axis=(1, 2))]   # constant ones left out
    D, L, s = model.lengths[spr], model.lengths[rods], model.stiffness[spr]

    def lengths(z):
        x = X0.ravel().copy()
        x[free] = z
        X = x.reshape(X0.shape)
        return np.linalg.norm(X[model.rod_nodes[:, 1]] - X[model.rod_nodes[:, 0]], axis=1)

    cons = [{"type": "eq", "fun": lambda z: lengths(z)[rods] - L}]
    for rid, (kind, value) in (bounds or {}).items():
        i = model.rod_index(rid)
        sign = 1.0 if kind == "min" else -1.0
        cons.append({"type": "ineq", "fun": lambda z, i=i, v=value, g=sign: g * (lengths(z)[i] - v)})
    out = minimize(lambda z: 0.5 * np.sum(s * (lengths(z)[spr] - D) ** 2), X0.ravel()[free],
                   method="SLSQP", constraints=cons, options={"ftol": 1e-15, "maxiter": 500})
    x = X0.ravel().copy()
    x[free] = out.x
    return x.reshape(X0.shape), out


def kkt_residual(model, res, targets):
    """|∇φ + Σ λ h| over the DOFs that are neither supported nor prescribed (eq 63)."""
    fixed = model.fixed.copy()
    for node in targets:
        fixed[model.node_index(node)] = True
    l = res.lengths
    force = np.zeros(model.n_rods)
    spr = model.rods_of_kind("actuator", "spring")
    force[spr] = model.stiffness[spr] * (l[spr] - model.lengths[spr])
    for rid, lam in res.multipliers.items():
        force[model.rod_index(rid)] += lam
    for rid, lam in res.bound_multipliers.items():
        force[model.rod_index(rid)] += lam
    g = expanded_rod_vectors(res.x, model.rod_nodes) @ force
    return np.abs(g[~fixed.ravel()]).max()


FIG7_TARGET = {"P": [2.6, 2.25]}


def test_inverse_meets_constraints_and_kkt():
    m = fig7()
    res = solve_inverse(m, FIG7_TARGET)
    assert not res.redundant_rods and not res.active_bounds
    assert rod_errors(m, res.x).max() < 1e-10
    np.testing.assert_array_equal(res.x[m.node_index("P")], FIG7_TARGET["P"])
    assert kkt_residual(m, res, FIG7_TARGET) < 1e-10
    assert all(res.criteria[k] < res.tolerances[k] for k in res.criteria)
    assert set(res.actuator_lengths) == {"a1", "a2", "a3"} and len(res.multipliers) == 13


def test_inverse_is_the_slsqp_constrained_minimum():
    m = edit(fig7(), a1={"stiffness": 2.0}, a3={"stiffness": 0.5})
    res = solve_inverse(m, FIG7_TARGET)
    X, out = slsqp_inverse(m, FIG7_TARGET)
    assert out.success
    np.testing.assert_allclose(res.x, X, atol=1e-6)
    assert res.phi <= out.fun * (1 + 1e-9) + 1e-15


def test_inverse_3d_platform_matches_slsqp():
    m = platform()
    # t0 hangs on the fixed leg t0-g1: move it on that sphere (a rotation about g1)
    g1, t0 = m.coords[m.node_index("g1")], m.coords[m.node_index("t0")]
    c, s = np.cos(0.08), np.sin(0.08)
    t0 = g1 + np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]) @ (t0 - g1)
    res = solve_inverse(m, {"t0": t0})
    X, out = slsqp_inverse(m, {"t0": t0})
    assert rod_errors(m, res.x).max() < 1e-10
    np.testing.assert_allclose(res.x, X, atol=1e-6)


def test_stiffer_springs_move_less():
    """Section 4: the stiffnesses s_i decide which actuators take the movement."""
    base = fig7()
    L0 = {r: base.lengths[base.rod_index(r)] for r in ("a1", "a2", "a3")}
    moves = {}
    for stiff in ("a1", "a2", "a3"):
        m = edit(base, **{stiff: {"stiffness": 100.0}})
        res = solve_inverse(m, FIG7_TARGET)
        moves[stiff] = {r: abs(res.actuator_lengths[r] - L0[r]) for r in L0}
    equal = solve_inverse(base, FIG7_TARGET)
    for stiff in L0:
        assert moves[stiff][stiff] < abs(equal.actuator_lengths[stiff] - L0[stiff])
        assert moves[stiff][stiff] < min(moves[other][stiff] for other in L0 if other != stiff)


def test_fig6_reaches_p1_in_four_iterations():
    """Paper, Fig. 6: one of the two solutions after four iterations. P0 -> P1 is a 0.10 m
    step (7 % of the 1.4 m reach of P), tolerance tol = 1e-8 in the three eq-79 criteria."""
    m = fig6()
    P1 = m.coords[m.node_index("P")] + [0.10, 0.0]
    res = solve_inverse(m, {"P": P1}, tol=1e-8)
    assert res.nit <= 4
    assert rod_errors(m, res.x).max() < 1e-10
    # two DOF, two prescribed coordinates: an initial-position problem, so s_i do not matter
    other = solve_inverse(edit(m, a1={"stiffness": 50.0}), {"P": P1}, tol=1e-8)
    np.testing.assert_allclose(other.x, res.x, atol=1e-10)


def test_redundant_rods_are_handled():
    m = fig7()
    d = model_to_dict(m)
    d["rods"].append({**d["rods"][0], "id": "c1_x", "nodes": ["N1", "N3"]})   # over-braced c1
    braced = model_from_dict(d, source="braced")
    res = solve_inverse(braced, FIG7_TARGET)
    assert len(res.redundant_rods) == 1
    assert rod_errors(braced, res.x).max() < 1e-10
    np.testing.assert_allclose(res.x, solve_inverse(m, FIG7_TARGET).x, atol=1e-10)
    assert res.multipliers[res.redundant_rods[0]] == 0.0


def test_actuator_bound_becomes_active_and_matches_slsqp():
    free = solve_inverse(fig7(), FIG7_TARGET)
    cap = free.actuator_lengths["a2"] - 0.03
    m = edit(fig7(), a2={"max_length": cap})
    res = solve_inverse(m, FIG7_TARGET)
    assert res.active_bounds == {"a2": "max"} and res.bound_multipliers["a2"] > 0
    assert abs(res.actuator_lengths["a2"] - cap) < 1e-10
    X, out = slsqp_inverse(m, FIG7_TARGET, bounds={"a2": ("max", cap)})
    np.testing.assert_allclose(res.x, X, atol=1e-6)
    assert kkt_residual(m, res, FIG7_TARGET) < 1e-9


def test_target_out_of_reach_raises_with_progress():
    with pytest.raises(ConvergenceError, match="sum of squared rod length errors"):
        solve_inverse(fig7(), {"P": [6.0, 2.0]})


def test_inverse_refuses_a_free_mode():
    m = fig7()
    d = model_to_dict(m)
    d["rods"] = [r for r in d["rods"] if r["id"] != "a3"]          # c3 swings freely
    with pytest.raises(SingularStructureError, match="free mode"):
        solve_inverse(model_from_dict(d, source="no-a3"), {"N5": [1.55, 2.45]})


def test_inverse_sequence_fig7_and_failing_step():
    m = fig7()
    P0 = m.coords[m.node_index("P")]
    ang = 2 * np.pi * np.arange(1, 5) / 12
    targets = [{"P": P0 + 0.3 * np.array([np.cos(a) - 1, np.sin(a)])} for a in ang]
    seq = solve_inverse_sequence(m, targets)
    assert len(seq.steps) == 4 and seq.total_nit == sum(seq.nit) and max(seq.nit) <= 6
    for step in seq.steps:
        assert rod_errors(m, step.x).max() < 1e-10
    with pytest.raises(ConvergenceError, match="step 3 of 4"):
        solve_inverse_sequence(m, targets[:2] + [{"P": [6.0, 2.0]}] + targets[3:])


def test_target_breaking_a_held_rod_is_refused_at_once():
    m = platform()          # t0 hangs on the rigid leg t0-g1 whose other end is supported
    with pytest.raises(ConvergenceError, match="'leg0' joins two held nodes"):
        solve_inverse(m, {"t0": m.coords[m.node_index("t0")] + [0.05, 0.0, 0.0]})


def flap():
    """A flat rigid triangle P-R-S (component "c", S 1.5 % of |PS| off the line P→R) pinned at
    P and turned about it by the actuator G-R: nearly singular for its inner assembly."""
    return model_from_dict({
        "dim": 2, "defaults": STEEL,
        "nodes": {"P": [0.0, 0.0], "G": [-0.36, 1.81], "R": [-0.86, -0.14], "S": [-1.12, -0.18]},
        "rods": [{"id": "PR", "nodes": ["P", "R"], "component": "c"},
                 {"id": "PS", "nodes": ["P", "S"], "component": "c"},
                 {"id": "RS", "nodes": ["R", "S"], "component": "c"},
                 {"id": "act", "nodes": ["G", "R"], "kind": "actuator"}],
        "supports": {"P": ["x", "y"], "G": ["x", "y"]}}, source="flap")


def test_a_jump_to_the_mirrored_branch_is_refused_and_substeps_avoid_it(monkeypatch):
    """Lengths alone cannot tell a component from its mirror image: the solver must. The
    general path's eq-59 Newton jumps in one run and is refused; the lean path stays on the
    branch, and so do the sub-steps of a sequence and solve_direct's continuation."""
    model = flap()
    length = 0.78 * model.lengths[model.rod_index("act")]
    lean = solve_direct(model, {"act": length}, tol=1e-13)
    monkeypatch.setattr("vgtcore.position.lean.LEAN_LIMIT", 0)
    target = model.lengths.copy()
    target[model.rod_index("act")] = length
    what = "direct position problem"
    with pytest.raises(ConvergenceError, match="mirror-image assembly of component 'c'"):
        direct._Direct(model, what).newton(model.coords, target, 1e-10, 50, what)
    continued = solve_direct(model, {"act": length})
    assert "continuation steps" in continued.message
    np.testing.assert_allclose(lean.x, continued.x, atol=1e-9)
    step = solve_direct_sequence(model, [{"act": length}]).steps[0]
    assert "sub-steps" in step.message
    np.testing.assert_allclose(lean.x, step.x, atol=1e-9)
    # closed form: R on its two circles on the side of P→G it started on, S turned with it
    c = model.coords
    P, G, R0, S0 = (c[model.node_index(k)] for k in ("P", "G", "R", "S"))
    R = circle_intersection(P, np.linalg.norm(R0 - P), G, length, side_of(P, G, R0))
    turn = np.arctan2(*(R - P)[::-1]) - np.arctan2(*(R0 - P)[::-1])
    rot = np.array([[np.cos(turn), -np.sin(turn)], [np.sin(turn), np.cos(turn)]])
    np.testing.assert_allclose(step.x[model.node_index("R")], R, atol=1e-9)
    np.testing.assert_allclose(step.x[model.node_index("S")], P + rot @ (S0 - P), atol=1e-9)
    assert mirrored_components(model, c, step.x) == []
    # a reflected component is reported, a rotated one is not
    vgt4 = load_model(os.path.join(MODELS, "vgt4_reduced.toml"))
    c = vgt4.coords
    mirrored = c * np.array([1.0, -1.0])
    rotated = c @ np.array([[0.0, -1.0], [1.0, 0.0]]).T
    assert set(mirrored_components(vgt4, c, mirrored)) == set(vgt4.components)
    assert mirrored_components(vgt4, c, rotated) == []


def toggle(theta):
    """Crank A-B (rod, length 1) turned by the actuator E-B, at an angle ``theta`` from the
    line A→E: near the toggle (A, B, E collinear) G is nearly singular."""
    return model_from_dict({
        "dim": 2, "defaults": STEEL,
        "nodes": {"A": [0.0, 0.0], "E": [2.0, 0.0], "B": [np.cos(theta), np.sin(theta)]},
        "rods": [{"id": "AB", "nodes": ["A", "B"]},
                 {"id": "act", "nodes": ["E", "B"], "kind": "actuator"}],
        "supports": {"A": ["x", "y"], "E": ["x", "y"]}}, source="toggle")


def toggle_phi_terms(L):
    """Gradient of φ (eq 40) over B and its Hessian by central differences (no vgtcore)."""
    A, E = np.zeros(2), np.array([2.0, 0.0])

    def grad(z):
        r1, r2 = z - A, z - E
        l1, l2 = np.linalg.norm(r1), np.linalg.norm(r2)
        return (l1 - 1.0) * r1 / l1 + (l2 - L) * r2 / l2

    def hess(z, h=1e-6):
        H = np.array([(grad(z + h * e) - grad(z - h * e)) / (2 * h) for e in np.eye(2)])
        return 0.5 * (H + H.T)
    return grad, hess


def test_safeguarded_step_when_eq59_is_indefinite_keeps_the_nearest_branch(monkeypatch):
    lean = solve_direct(toggle(0.05), {"act": 1.009 * toggle(0.05).lengths[1]}, tol=1e-13)
    monkeypatch.setattr("vgtcore.position.lean.LEAN_LIMIT", 0)          # the general path (eq 59)
    m = toggle(0.05)
    B0 = m.coords[m.node_index("B")]
    l = m.lengths[m.rod_index("act")]
    L = 1.009 * l
    grad, hess = toggle_phi_terms(L)
    # eq 59 is indefinite at the start although the length error is within NEWTON_RANGE
    assert np.linalg.eigvalsh(hess(B0)).min() < 0 and abs(l - L) / l < NEWTON_RANGE
    # plain Newton with α = 1 on eq 59 lands on the mirrored crank (below the line A→E)
    z = B0.copy()
    for _ in range(30):
        z = z - np.linalg.solve(hess(z), grad(z))
    assert np.abs(grad(z)).max() < 1e-12 and z[1] < 0
    res = solve_direct(m, {"act": L}, tol=1e-13)
    assert res.history["safeguarded"][0] and not res.history["safeguarded"][-1]
    B = circle_intersection([0, 0], 1.0, [2, 0], L, side_of([0, 0], [2, 0], B0))
    np.testing.assert_allclose(res.x[m.node_index("B")], B, atol=1e-10)
    np.testing.assert_allclose(lean.x[m.node_index("B")], B, atol=1e-10)
    assert B[1] > 0


def test_a_runaway_step_is_capped_and_the_nearest_branch_kept():
    m = toggle(0.01)
    B0 = m.coords[m.node_index("B")]
    L = 1.05 * m.lengths[m.rod_index("act")]
    A, E = np.zeros(2), np.array([2.0, 0.0])
    J = np.array([(B0 - A) / np.linalg.norm(B0 - A), (B0 - E) / np.linalg.norm(B0 - E)])
    r = np.array([np.linalg.norm(B0 - A) - 1.0, np.linalg.norm(B0 - E) - L])
    gauss_newton = np.linalg.solve(J, -r)                  # the linearized lengths met
    cap = STEP_CAP * 2.0                                     # extent of the model: |AE| = 2
    assert np.abs(gauss_newton).max() > 2 * cap
    res = solve_direct(m, {"act": L}, tol=1e-13)
    assert res.history["step_norm"][0] == pytest.approx(cap, rel=1e-12)
    assert max(res.history["step_norm"]) <= cap * (1 + 1e-12)
    B = circle_intersection(A, 1.0, E, L, side_of(A, E, B0))
    np.testing.assert_allclose(res.x[m.node_index("B")], B, atol=1e-10)


def test_sequence_set_up_and_checks_run_once_per_sequence():
    m = fig7()
    P0 = m.coords[m.node_index("P")]
    targets = [{"P": P0 + [0.02 * k, 0.01 * k]} for k in range(1, 5)]
    with mock.patch.object(inverse, "_independent_rods",
                           wraps=inverse._independent_rods) as spy:
        solve_inverse_sequence(m, targets)
        assert spy.call_count == 1
        N5 = m.coords[m.node_index("N5")]
        solve_inverse_sequence(m, targets[:2] + [{"N5": N5 + [0.01, 0.0]}] + targets[2:])
        assert spy.call_count == 3                        # one more per set of target nodes
    s0 = m.lengths[m.rod_index("a1")]
    with mock.patch.object(direct._Direct, "__init__", autospec=True,
                           side_effect=direct._Direct.__init__) as spy:
        solve_direct_sequence(m, [{"a1": s0 * (1 + 0.01 * k)} for k in range(1, 5)])
        assert spy.call_count == 1


# ---------------------------------------------------------------------------------------
# the lean path of small models (LEAN_LIMIT)
# ---------------------------------------------------------------------------------------

def test_lean_rod_terms_match_finite_differences():
    """``Rods``: lengths, Jacobian (eq 42) and the second derivative of eq 36 along v."""
    m = platform()
    rng = np.random.default_rng(5)
    X = m.coords + 0.05 * rng.standard_normal(m.coords.shape)
    rods = Rods(m, m.free_dofs)
    rods.fix(X)
    z = X.reshape(-1)[m.free_dofs]
    r, l = rods.lengths(z)
    np.testing.assert_allclose(l, np.linalg.norm(X[m.rod_nodes[:, 1]] - X[m.rod_nodes[:, 0]],
                                                 axis=1), rtol=1e-14)
    c, J = rods.jacobian(r, l)
    v = rng.standard_normal(z.size)
    h = 1e-4
    lp, lm_ = rods.lengths(z + h * v)[1], rods.lengths(z - h * v)[1]
    np.testing.assert_allclose(J @ v, (lp - lm_) / (2 * h), atol=1e-8)
    np.testing.assert_allclose(rods.curvature(c, l, v), (lp - 2 * l + lm_) / h ** 2, atol=1e-6)
    np.testing.assert_allclose(J, expanded_rod_vectors(X, m.rod_nodes).toarray()[m.free_dofs].T,
                               atol=1e-15)


@pytest.mark.parametrize("build, setting", [
    (fourbar, {"act": 1.3}),
    (platform, {"a0": 1.25, "a1": 0.95}),
])
def test_lean_direct_matches_the_general_path_and_converges_cubically(build, setting,
                                                                       monkeypatch):
    m = build()
    lengths = {k: v * m.lengths[m.rod_index(k)] for k, v in setting.items()}
    lean = solve_direct(m, lengths, tol=1e-14)
    e = np.array(lean.history["max_length_error"])
    pairs = [(e[k], e[k + 1]) for k in range(len(e) - 1) if 1e-6 < e[k] < 0.1]
    assert pairs and max(b / a ** 3 for a, b in pairs) < 50.0    # e_{k+1} <= C e_k³
    assert lean.history["accelerated"][-1]
    monkeypatch.setattr("vgtcore.position.lean.LEAN_LIMIT", 0)
    general = solve_direct(m, lengths, tol=1e-14)
    assert lean.nit < general.nit
    np.testing.assert_allclose(lean.x, general.x, atol=1e-12)


def test_lean_sequences_match_the_general_path(monkeypatch):
    """vgt4_reduced sweep (direct) and Fig. 7 trajectory (inverse): same solutions; the
    inverse iterates are Newton's of eq 78 on either path, so the iterations agree too."""
    m = load_model(os.path.join(MODELS, "vgt4_reduced.toml"))
    acts = m.rods_of_kind("actuator")
    settings = [{m.rod_ids[i]: m.lengths[i] * (1 - 0.02 * k) for i in acts} for k in range(1, 6)]
    f7 = fig7()
    P0 = f7.coords[f7.node_index("P")]
    targets = [{"P": P0 + [0.03 * k, -0.02 * k]} for k in range(1, 5)]
    lean_d = solve_direct_sequence(m, settings)
    lean_i = solve_inverse_sequence(f7, targets)
    monkeypatch.setattr("vgtcore.position.lean.LEAN_LIMIT", 0)
    general_d = solve_direct_sequence(m, settings)
    general_i = solve_inverse_sequence(f7, targets)
    for a, b in zip(lean_d.steps, general_d.steps):
        np.testing.assert_allclose(a.x, b.x, atol=1e-9)
    assert lean_d.total_nit < general_d.total_nit
    assert lean_i.nit == general_i.nit
    for a, b in zip(lean_i.steps, general_i.steps):
        np.testing.assert_allclose(a.x, b.x, atol=1e-12)
        np.testing.assert_allclose(list(a.multipliers.values()), list(b.multipliers.values()),
                                   atol=1e-9)

