"""Linear statics K δ = F (eq 1) against closed forms, the method of joints, the unit-load
method, an independent dense solve and energy identities; mechanisms are refused.

Every test runs on both factorizations: the dense Cholesky these small models take by
themselves (their node order is no narrow band), and the band Cholesky in a computed band
order (forced with ORDER_LIMIT = 0).
"""

import re

import numpy as np
import pytest
from scipy.linalg import lapack

from vgtcore import SingularStructureError, Statics, model_from_dict
from vgtcore import statics as statics_module
from vgtcore.statics import free_modes

E_STEEL = 2.1e11


@pytest.fixture(params=["dense", "band"], autouse=True)
def path(request, monkeypatch):
    """The factorization under test; ``"band"`` forces the band path on these small models."""
    if request.param == "band":
        monkeypatch.setattr(statics_module, "ORDER_LIMIT", 0)
    return request.param


def assert_rel(actual, expected, tol=1e-12):
    """max |actual - expected| <= tol * max |expected| (relative to the whole array)."""
    actual, expected = np.asarray(actual, float), np.asarray(expected, float)
    assert actual.shape == expected.shape
    err, size = np.max(np.abs(actual - expected)), np.max(np.abs(expected))
    assert err <= tol * size, f"relative error {err / size:.3e} > {tol:g}"


def make_model(dim, nodes, rods, supports, E=E_STEEL, A=1e-3, loads=(), source="<test>"):
    """A model from {id: xyz}, [(id, a, b, A_i or None)], {node: "xy"}."""
    return model_from_dict({
        "dim": dim, "defaults": {"E": E, "A": A},
        "nodes": {n: list(map(float, x)) for n, x in nodes.items()},
        "rods": [{"id": r, "nodes": [a, b], **({"A": float(area)} if area else {})}
                 for r, a, b, area in rods],
        "supports": {n: list(d) for n, d in supports.items()},
        "loads": list(loads)}, source=source)


def load(model, forces):
    """Full force vector from {node: vector}."""
    F = np.zeros((model.n_nodes, model.dim))
    for n, f in forces.items():
        F[model.node_index(n)] = f
    return F.ravel()


def equilibrium_matrix(model):
    """B (N, b): B N + F + R = 0 at every DOF, for tension-positive rod forces N.

    Built joint by joint: a rod in tension pulls node a towards node b (+c) and b towards a.
    """
    B = np.zeros((model.n_dofs, model.n_rods))
    dim = model.dim
    for i, (a, b) in enumerate(model.rod_nodes):
        r = model.coords[b] - model.coords[a]
        c = r / np.sqrt(r @ r)
        B[a * dim:(a + 1) * dim, i] = c
        B[b * dim:(b + 1) * dim, i] = -c
    return B


def dense_stiffness(model):
    """K assembled rod by rod from k_i c cᵀ blocks (independent of vgtcore.geometry)."""
    dim = model.dim
    K = np.zeros((model.n_dofs,) * 2)
    for i, (a, b) in enumerate(model.rod_nodes):
        r = model.coords[b] - model.coords[a]
        L = np.sqrt(r @ r)
        kc = model.E[i] * model.A[i] / L * np.outer(r, r) / (L * L)
        sa, sb = slice(a * dim, (a + 1) * dim), slice(b * dim, (b + 1) * dim)
        K[sa, sa] += kc
        K[sb, sb] += kc
        K[sa, sb] -= kc
        K[sb, sa] -= kc
    return K


# -- two-bar truss --------------------------------------------------------------------------------

def test_two_bar_truss_closed_form(path):
    """Bars from pins (∓a, 0) to a hanging joint (0, -h) under (Q, -P)."""
    a, h, P, Q, EA_A = 1.2, 0.9, 3.0e4, 1.1e4, 2.0e-4
    m = make_model(2, {"A": (-a, 0), "B": (a, 0), "C": (0, -h)},
                   [("AC", "A", "C", None), ("BC", "B", "C", None)],
                   {"A": "xy", "B": "xy"}, A=EA_A)
    L = np.hypot(a, h)
    sin, cos = h / L, a / L
    EA = E_STEEL * EA_A
    st = Statics(m)
    assert st.method == path
    delta = st.solve(load(m, {"C": (Q, -P)}))
    dx, dy = Q * L / (2 * EA * cos ** 2), -P * L / (2 * EA * sin ** 2)
    assert_rel(delta, [0, 0, 0, 0, dx, dy])
    N_AC, N_BC = (P * L / h + Q * L / a) / 2, (P * L / h - Q * L / a) / 2
    assert_rel(st.axial_forces(delta), [N_AC, N_BC])
    # symmetric load: equal tension P / (2 sin θ)
    assert_rel(st.axial_forces(st.solve(load(m, {"C": (0, -P)}))), [P / (2 * sin)] * 2)
    # a rod between the two pins (listed first, so its nodes come before C) changes nothing
    tied = make_model(2, {"A": (-a, 0), "B": (a, 0), "C": (0, -h)},
                      [("AB", "A", "B", None), ("AC", "A", "C", None), ("BC", "B", "C", None)],
                      {"A": "xy", "B": "xy"}, A=EA_A)
    st = Statics(tied)
    delta = st.solve(load(tied, {"C": (Q, -P)}))
    assert_rel(delta, [0, 0, 0, 0, dx, dy])
    assert_rel(st.axial_forces(delta), [0, N_AC, N_BC])


# -- statically determinate Warren truss ----------------------------------------------------------

def warren(bays=4, a=2.0, h=1.5, seed=0):
    """Bottom joints B0..B<bays>, top joints T0..; pin at B0, roller (y) at the last bottom joint.

    Areas are random: in a determinate truss the forces must not depend on them.
    """
    rng = np.random.default_rng(seed)
    nodes = {f"B{i}": (i * a, 0.0) for i in range(bays + 1)}
    nodes.update({f"T{i}": ((i + 0.5) * a, h) for i in range(bays)})
    pairs = ([(f"B{i}", f"B{i + 1}") for i in range(bays)]
             + [(f"T{i}", f"T{i + 1}") for i in range(bays - 1)]
             + [(f"B{i}", f"T{i}") for i in range(bays)]
             + [(f"T{i}", f"B{i + 1}") for i in range(bays)])
    rods = [(f"{p}-{q}", p, q, rng.uniform(5e-4, 2e-3)) for p, q in pairs]
    return make_model(2, nodes, rods, {"B0": "xy", f"B{bays}": "y"}, source="warren.toml")


def joints_solution(model, F):
    """Rod forces and reactions by the method of joints: the square system B_f N = -F_f."""
    B = equilibrium_matrix(model)
    free, fixed = model.free_dofs, np.flatnonzero(model.fixed.ravel())
    assert B[free].shape == (model.n_rods, model.n_rods)        # statically determinate
    N = np.linalg.solve(B[free], -F[free])
    R = np.zeros(model.n_dofs)
    R[fixed] = -(B[fixed] @ N + F[fixed])
    return N, R, B


def test_warren_forces_by_the_method_of_joints():
    m = warren()
    rng = np.random.default_rng(11)
    F = load(m, {f"B{i}": rng.normal(0, 1e4, 2) for i in range(1, 4)}
             | {f"T{i}": rng.normal(0, 1e4, 2) for i in range(4)})
    st = Statics(m)
    delta = st.solve(F)
    N, R, _ = joints_solution(m, F)
    assert_rel(st.axial_forces(delta), N)
    assert_rel(st.reactions(delta, F), R)


def test_warren_chord_forces_closed_form():
    """Loads P at B1, B2, B3: reactions 3P/2; sections through bay 2 give the chord forces."""
    a, h, P = 2.0, 1.5, 1.0e4
    m = warren(a=a, h=h)
    F = load(m, {"B1": (0, -P), "B2": (0, -P), "B3": (0, -P)})
    st = Statics(m)
    delta = st.solve(F)
    N = dict(zip(m.rod_ids, st.axial_forces(delta)))
    R = st.reactions(delta, F).reshape(-1, 2)
    assert_rel(R[[m.node_index("B0"), m.node_index("B4")]], [[0, 1.5 * P], [0, 1.5 * P]])
    # moments about T1 (x = 1.5a) and B2 (x = 2a) of the forces left of the section
    assert_rel(N["B1-B2"], (1.5 * P * 1.5 * a - P * 0.5 * a) / h)
    assert_rel(N["T1-T2"], -(1.5 * P * 2 * a - P * a) / h)
    # shear in bay 0 is carried by the diagonal B0-T0 alone: vertical component = -R_B0
    sin = h / np.hypot(a / 2, h)
    assert_rel(N["B0-T0"], -1.5 * P / sin)


def test_warren_displacements_by_the_unit_load_method():
    """δ_k = Σ N_i n_i^(k) L_i / (E A)_i, n^(k) the rod forces of a unit load at DOF k."""
    m = warren(seed=4)
    rng = np.random.default_rng(5)
    F = rng.normal(0, 1e4, m.n_dofs)
    N, _, B = joints_solution(m, F)
    free = m.free_dofs
    n_unit = np.linalg.solve(B[free], -np.eye(free.size))      # column k: unit load at DOF k
    flex = m.lengths / (m.E * m.A)
    expected = np.zeros(m.n_dofs)
    expected[free] = n_unit.T @ (N * flex)
    delta = Statics(m).solve(F)
    assert_rel(delta, expected)
    assert np.all(delta[np.flatnonzero(m.fixed.ravel())] == 0.0)


def test_determinate_forces_do_not_depend_on_the_areas():
    F_nodes = {"T1": (3e3, -2e4), "B2": (0, -1e4)}
    forces = []
    for seed in (0, 1):
        m = warren(seed=seed)
        st = Statics(m)
        forces.append(st.axial_forces(st.solve(load(m, F_nodes))))
    assert_rel(forces[0], forces[1])


# -- 3D -------------------------------------------------------------------------------------------

def pyramid():
    """Apex on four legs to a pinned square base: once statically indeterminate."""
    nodes = {"P1": (0, 0, 0), "P2": (2, 0, 0), "P3": (2.2, 1.8, 0), "P4": (-0.1, 2, 0),
             "AP": (0.9, 1.1, 2.5)}
    rods = [(f"L{i}", f"P{i}", "AP", 1e-3 * i) for i in range(1, 5)]
    supports = {f"P{i}": "xyz" for i in range(1, 5)}
    return make_model(3, nodes, rods, supports), {"AP": (2e3, -1e3, -5e4)}


def tetrahedron():
    """Tetrahedron with 3-2-1 supports (statically determinate, 6 rods, 6 supports)."""
    nodes = {"P1": (0, 0, 0), "P2": (2, 0.1, 0), "P3": (0.7, 1.8, -0.2), "AP": (0.8, 0.6, 1.5)}
    names = list(nodes)
    rods = [(f"{p}{q}", p, q, 1e-3 * (1 + k)) for k, (p, q) in
            enumerate((names[i], names[j]) for i in range(4) for j in range(i + 1, 4))]
    supports = {"P1": "xyz", "P2": "yz", "P3": "z"}
    return make_model(3, nodes, rods, supports), {"AP": (1e3, 2e3, -3e4), "P2": (4e3, 0, 0),
                                                   "P3": (-1e3, 5e2, 7e3), "P1": (1, 2, 3)}


@pytest.mark.parametrize("build", [pyramid, tetrahedron])
def test_3d_against_dense_solve_and_energy(build, path):
    m, forces = build()
    F = load(m, forces)
    st = Statics(m)
    assert st.method == path
    delta = st.solve(F)
    K = dense_stiffness(m)
    assert_rel(st.K.toarray(), K, tol=1e-14)
    free = m.free_dofs
    expected = np.zeros(m.n_dofs)
    expected[free] = np.linalg.solve(K[np.ix_(free, free)], F[free])
    assert_rel(delta, expected)
    N = st.axial_forces(delta)
    U_rods = np.sum(N ** 2 * m.lengths / (2 * m.E * m.A))
    U_K = 0.5 * delta @ K @ delta
    U_F = 0.5 * F @ delta
    assert_rel(st.energy(delta), U_K)
    assert_rel(U_F, U_K)
    assert_rel(U_rods, U_K)
    # reactions: force and moment balance about the origin
    R = st.reactions(delta, F)
    total = (F + R).reshape(-1, 3)
    scale = np.abs(F).max()
    assert np.abs(total.sum(axis=0)).max() <= 1e-10 * scale
    moment = np.cross(m.coords, total).sum(axis=0)
    assert np.abs(moment).max() <= 1e-10 * scale * np.abs(m.coords).max()


# -- one factorization, many right-hand sides -----------------------------------------------------

FACTORIZATIONS = {"dense": "dpotrf", "band": "dpbtrf"}


def test_one_factorization_for_many_right_hand_sides(monkeypatch, path):
    calls = []
    real = getattr(lapack, FACTORIZATIONS[path])

    def counting(*args, **kwargs):
        calls.append(1)
        return real(*args, **kwargs)

    monkeypatch.setattr(lapack, FACTORIZATIONS[path], counting)
    m = warren(bays=6, seed=2)
    st = Statics(m)
    assert st.method == path
    rng = np.random.default_rng(8)
    F = rng.normal(0, 1e4, (m.n_dofs, 7))
    block = st.solve(F)
    columns = np.column_stack([st.solve(F[:, j]) for j in range(F.shape[1])])
    assert block.shape == F.shape
    assert_rel(block, columns, tol=1e-14)
    assert_rel(st.solve_free(F[m.free_dofs]), block[m.free_dofs], tol=1e-14)
    assert len(calls) == 1
    # residual of eq 1 on the free DOFs
    r = st.K_ff @ block[m.free_dofs] - F[m.free_dofs]
    assert np.abs(r).max() <= 1e-9 * np.abs(F).max()


@pytest.mark.parametrize("build", [warren, lambda: tetrahedron()[0], lambda: pyramid()[0]])
def test_dense_and_band_factorizations_agree(build, monkeypatch):
    """The same displacements from both paths, with partly supported nodes (rollers) held
    as unknowns of their own and fully supported ones dropped."""
    m = build()
    F = np.random.default_rng(3).normal(0, 1e4, (m.n_dofs, 3))
    monkeypatch.setattr(statics_module, "ORDER_LIMIT", m.n_dofs)
    dense = Statics(m)
    monkeypatch.setattr(statics_module, "ORDER_LIMIT", 0)
    band = Statics(m)
    assert (dense.method, band.method) == ("dense", "band")
    assert_rel(band.solve(F), dense.solve(F), tol=1e-12)
    assert np.all(band.solve(F)[np.flatnonzero(m.fixed.ravel())] == 0.0)


def test_named_load_case():
    m = model_from_dict({
        "dim": 2, "defaults": {"E": 1e9, "A": 1e-4, "density": 1000.0},
        "nodes": {"A": [0, 0], "B": [1, 0], "C": [0.5, 1]},
        "rods": [{"id": "AB", "nodes": ["A", "B"]}, {"id": "BC", "nodes": ["B", "C"]},
                 {"id": "AC", "nodes": ["A", "C"]}],
        "supports": {"A": ["x", "y"], "B": ["y"]},
        "loads": [{"name": "top", "forces": {"C": [10.0, -20.0]}, "gravity": [0, -9.81]}]})
    st = Statics(m)
    assert_rel(st.displacements("top"), st.solve(m.load_vector("top")), tol=0)


# -- soft and stiff rods together are not a mechanism ---------------------------------------------

@pytest.mark.parametrize("ratio", [1e-3, 1e-9, 1e-11, 1e-13])
def test_soft_rods_are_not_mistaken_for_a_mechanism(ratio):
    """Node S hangs on two rods `ratio` times softer than the triangle: K is ill-conditioned
    only by scaling; the solve must match the dense one and S must not be called free."""
    m = make_model(2, {"P": (0, 0), "Q": (2, 0), "R": (1, 1.5), "S": (1.2, -1)},
                   [("PQ", "P", "Q", None), ("QR", "Q", "R", None), ("PR", "P", "R", None),
                    ("PS", "P", "S", 1e-3 * ratio), ("QS", "Q", "S", 1e-3 * ratio)],
                   {"P": "xy", "Q": "y"})
    F = load(m, {"S": (1.0, -2.0), "R": (5e3, 0)})
    delta = Statics(m).solve(F)
    K, free = dense_stiffness(m), m.free_dofs
    expected = np.zeros(m.n_dofs)
    expected[free] = np.linalg.solve(K[np.ix_(free, free)], F[free])
    assert_rel(delta, expected, tol=1e-9)


# -- mechanisms -----------------------------------------------------------------------------------

TRIANGLE = {"P": (0, 0), "Q": (2, 0), "R": (1, 1.5)}
TRIANGLE_RODS = [("PQ", "P", "Q", None), ("QR", "Q", "R", None), ("PR", "P", "R", None)]
TETRA = {"P1": (0, 0, 0), "P2": (2, 0, 0), "P3": (0.7, 1.8, 0), "AP": (0.8, 0.6, 1.5)}
TETRA_RODS = [(f"{p}{q}", p, q, None) for k, p in enumerate(TETRA) for q in list(TETRA)[k + 1:]]


MECHANISMS = [
    # dim, nodes, rods, supports, number of free modes, moving nodes
    pytest.param(2, {"BL": (0, 0), "BR": (1, 0), "TL": (0, 1), "TR": (1, 1)},
                 [("b", "BL", "BR", None), ("l", "BL", "TL", None), ("r", "BR", "TR", None),
                  ("t", "TL", "TR", None)],
                 {"BL": "xy", "BR": "xy"}, 1, {"TL", "TR"}, id="four-bar-without-diagonal"),
    pytest.param(2, TRIANGLE, TRIANGLE_RODS, {"P": "xy"}, 1, {"Q", "R"}, id="pin-only"),
    pytest.param(2, TRIANGLE, TRIANGLE_RODS, {"P": "y", "Q": "y"}, 1, {"P", "Q", "R"},
                 id="held-in-y-only"),
    pytest.param(2, TRIANGLE, TRIANGLE_RODS, {"P": "y"}, 2, {"P", "Q", "R"}, id="one-roller"),
    pytest.param(2, {"L": (0, 0), "M": (1, 0), "Rt": (2.5, 0)},
                 [("LM", "L", "M", None), ("MR", "M", "Rt", None)], {"L": "xy", "Rt": "xy"},
                 1, {"M"}, id="collinear-pair"),
    pytest.param(2, TRIANGLE | {"X": (3, 3)}, TRIANGLE_RODS, {"P": "xy", "Q": "y"}, 2, {"X"},
                 id="node-without-rods"),
    pytest.param(2, {"P": (0, 0), "Q": (2, 0), "R": (1, 1.5), "S": (3, 1.5)},
                 TRIANGLE_RODS + [("QS", "Q", "S", None)], {"P": "xy", "Q": "y"}, 1, {"S"},
                 id="dangling-rod"),
    pytest.param(3, TETRA, TETRA_RODS, {"P1": "z", "P2": "z", "P3": "z"}, 3,
                 {"P1", "P2", "P3", "AP"}, id="tetrahedron-on-z-rollers"),
    pytest.param(3, {"F1": (0, 0, 0), "F2": (2, 0, 0), "AP": (1, 0.5, 1.5)},
                 [("L1", "F1", "AP", None), ("L2", "F2", "AP", None)],
                 {"F1": "xyz", "F2": "xyz"}, 1, {"AP"}, id="bipod"),
]


@pytest.mark.parametrize("dim, nodes, rods, supports, n_modes, moving", MECHANISMS)
def test_mechanism_is_refused(dim, nodes, rods, supports, n_modes, moving):
    m = make_model(dim, nodes, rods, supports, source="mech.toml")
    with pytest.raises(SingularStructureError) as info:
        Statics(m)
    message = str(info.value)
    assert "\n" not in message and message.startswith("mech.toml: ")
    assert re.search(rf"\b{n_modes} free modes?\b", message), message
    words = set(re.findall(r"\w+", message.removeprefix("mech.toml: ")))
    assert moving <= words, message
    assert not (set(nodes) - moving) & words, message
    # the analytic count against an independent rank and against free_modes
    free = m.free_dofs
    K = dense_stiffness(m)[np.ix_(free, free)]
    assert free.size - np.linalg.matrix_rank(K) == n_modes
    modes = free_modes(K)
    assert modes.shape == (free.size, n_modes)
    assert_rel(modes.T @ modes, np.eye(n_modes), tol=1e-12)
    assert np.abs(K @ modes).max() <= 1e-9 * np.abs(K).max()


def test_warren_without_its_roller_rotates_about_the_pin():
    m0 = warren()
    m = make_model(2, dict(zip(m0.node_ids, m0.coords)),
                   [(r, m0.node_ids[a], m0.node_ids[b], None)
                    for r, (a, b) in zip(m0.rod_ids, m0.rod_nodes)],
                   {"B0": "xy"}, source="w.json")
    with pytest.raises(SingularStructureError) as info:
        Statics(m)
    message = str(info.value)
    assert "\n" not in message and " 1 free mode " in message
    words = set(re.findall(r"\w+", message.removeprefix("w.json: ")))
    assert set(m.node_ids) - {"B0"} <= words and "B0" not in words


def test_fully_supported_structure_is_refused():
    m = make_model(2, {"A": (0, 0), "B": (1, 0)}, [("AB", "A", "B", None)],
                   {"A": "xy", "B": "xy"}, source="all.toml")
    with pytest.raises(SingularStructureError, match=r"^all\.toml: every DOF is supported"):
        Statics(m)


# -- reactions ------------------------------------------------------------------------------------

def test_reactions_balance_the_loads_2d():
    m = warren(bays=5, seed=9)
    rng = np.random.default_rng(12)
    F = rng.normal(0, 1e4, m.n_dofs)            # loads at the supports too
    st = Statics(m)
    delta = st.solve(F)
    R = st.reactions(delta, F)
    assert np.all(R[m.free_dofs] == 0.0)
    total = (F + R).reshape(-1, 2)
    scale = np.abs(F).max()
    assert np.abs(total.sum(axis=0)).max() <= 1e-10 * scale               # ΣF + ΣR = 0
    x, y = m.coords.T
    moment = np.sum(x * total[:, 1] - y * total[:, 0])
    assert abs(moment) <= 1e-10 * scale * np.abs(m.coords).max()         # ΣM = 0
    # against the method of joints
    _, R_joints, _ = joints_solution(m, F)
    assert_rel(R, R_joints)
