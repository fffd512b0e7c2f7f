"""The bundled paper models: warren8 (Fig. 4), vgt4 and vgt4_reduced (Figs. 2 and 3)."""

import re

import numpy as np
import pytest

from vgtcore import SingularStructureError, Statics, load_model, model_from_dict, model_to_dict
from vgtcore.geometry import weighted_gram
from vgtcore.reduced import ReducedPair
from vgtcore.statics import free_modes

from repo import MODELS

ACTUATORS = ("a1", "a2", "a3", "a4")


@pytest.fixture(scope="module")
def warren():
    return load_model(MODELS / "warren8.toml")


@pytest.fixture(scope="module")
def vgt4():
    return load_model(MODELS / "vgt4.toml")


@pytest.fixture(scope="module")
def vgt4r():
    return load_model(MODELS / "vgt4_reduced.toml")


def _modes(model, rods):
    """Number of free (mechanism) modes of the rods ``rods`` under the model's supports."""
    K = weighted_gram(model.coords, model.rod_nodes[rods], model.axial_stiffness[rods])
    f = model.free_dofs
    return free_modes(K[f][:, f]).shape[1]


def _without_actuators(model):
    d = model_to_dict(model)
    d["rods"] = [r for r in d["rods"] if r["kind"] != "actuator"]
    return model_from_dict(d, source=model.source)


# -- warren8 (Fig. 4) ----------------------------------------------------------------------

def test_warren8_counts_and_dimensions(warren):
    assert warren.n_nodes == 18 and warren.n_rods == 33 and warren.dim == 2
    families = {p: [r for r in warren.rod_ids if re.fullmatch(p + r"\d", r)] for p in "btvd"}
    assert {p: len(v) for p, v in families.items()} == {"b": 8, "t": 8, "v": 9, "d": 8}
    assert np.ptp(warren.coords, axis=0) == pytest.approx([0.8, 0.1])
    chords = warren.rod_indices(families["b"] + families["t"])
    np.testing.assert_allclose(warren.lengths[chords], 0.1)
    np.testing.assert_allclose(warren.lengths[warren.rod_indices(families["v"])], 0.1)
    np.testing.assert_allclose(warren.lengths[warren.rod_indices(families["d"])],
                               0.1 * np.sqrt(2))
    assert set(warren.kind) == {"rod"}
    assert np.all(warren.E == 2.1e11) and np.all(warren.A == 1e-5)
    assert warren.fixed.sum() == 3 and warren.n_dofs - warren.fixed.sum() == warren.n_rods
    assert len(warren.precision_points) == 2
    assert all(p.dofs == (0, 1) and p.weight == 1.0 for p in warren.precision_points)


def test_warren8_loads(warren):
    F1, F2, both = (warren.load_vector(c).reshape(-1, 2) for c in ("F1", "F2", "F1+F2"))
    assert F1.sum(axis=0) == pytest.approx([0.0, -1e4])
    assert F2.sum(axis=0) == pytest.approx([0.0, -5e4])
    np.testing.assert_array_equal(both, F1 + F2)
    top = [warren.node_index(n) for n in warren.node_ids if n.startswith("T")]
    assert set(np.flatnonzero(np.any(both != 0, axis=1))) <= set(top)


def _equilibrium_matrix(model):
    """Independent assembly of Σ N_i h_i = F: column i holds -c_i at node a, +c_i at node b."""
    x = model.coords
    a, b = model.rod_nodes[:, 0], model.rod_nodes[:, 1]
    c = (x[b] - x[a]) / np.linalg.norm(x[b] - x[a], axis=1)[:, None]
    H = np.zeros((model.n_nodes, model.dim, model.n_rods))
    cols = np.arange(model.n_rods)
    H[a, :, cols] -= c
    H[b, :, cols] += c
    return H.reshape(model.n_dofs, model.n_rods)


@pytest.mark.parametrize("case", ["F1", "F2", "F1+F2"])
def test_warren8_is_determinate_and_statics_matches_equilibrium(warren, case):
    """33 rods = 36 - 3 DOF: the axial forces follow from equilibrium alone (method of joints),
    and the bottom chords from section cuts (N = M / h, moment about the top node cut)."""
    st = Statics(warren)
    N = st.axial_forces(st.displacements(case))
    free = warren.free_dofs
    H = _equilibrium_matrix(warren)[free]
    assert H.shape == (33, 33) and np.linalg.matrix_rank(H) == 33
    F = warren.load_vector(case)
    N_joints = np.linalg.solve(H, F[free])
    assert np.abs(N - N_joints).max() <= 1e-12 * np.abs(N_joints).max()

    # section cuts: simply supported span 0.8 m, height 0.1 m
    Fy = F.reshape(-1, 2)[:, 1]
    xs = warren.coords[:, 0]
    span, h = 0.8, 0.1
    R_A = -np.sum(Fy * (span - xs)) / span
    moment = lambda x: R_A * x + np.sum(Fy * np.clip(x - xs, 0, None))  # noqa: E731
    for i in range(1, 9):
        x_cut = 0.1 * (i - 1) if i <= 4 else 0.1 * i   # top node where t_i and d_i meet
        N_b = N[warren.rod_index(f"b{i}")]
        assert N_b == pytest.approx(moment(x_cut) / h, rel=1e-12, abs=1e-9 * abs(R_A))
    reactions = st.reactions(st.displacements(case), F).reshape(-1, 2)
    assert reactions[warren.node_index("B0"), 1] == pytest.approx(R_A, rel=1e-12)
    assert reactions[warren.node_index("B8"), 1] == pytest.approx(-Fy.sum() - R_A, rel=1e-12)


# -- vgt4 (Fig. 2) -------------------------------------------------------------------------

def test_vgt4_counts(vgt4):
    assert (vgt4.n_nodes, vgt4.n_rods, vgt4.dim) == (48, 97, 2)
    acts = vgt4.rods_of_kind("actuator")
    assert [vgt4.rod_ids[i] for i in acts] == list(ACTUATORS)
    assert all(vgt4.component[i] is None for i in acts)
    rods = vgt4.rods_of_kind("rod")
    assert len(rods) == 93 and len(acts) + len(rods) == vgt4.n_rods
    assert sorted(vgt4.components) == ["c1", "c2", "c3", "c4"]
    assert sum(len(v) for v in vgt4.components.values()) == 93
    assert np.all(vgt4.E == 2.1e11) and np.all(vgt4.density == 7850.0)
    assert np.all(vgt4.A[rods] == 1e-4) and np.all(vgt4.A[acts] == 5e-4)
    active = set(re.findall(r"\bc\d_[a-z]\d+\b", vgt4.description))
    assert len(active) == 12
    assert all(vgt4.kind[vgt4.rod_index(r)] == "rod" for r in active)
    assert {r[:2] for r in active} == {"c1", "c2", "c3", "c4"}
    assert [vgt4.node_ids[p.node] for p in vgt4.precision_points] == ["TIP"]


def test_vgt4_components_are_rigid_trusses_sharing_hinges(vgt4):
    nodes = {}
    for name, rods in vgt4.components.items():
        n = np.unique(vgt4.rod_nodes[rods])
        nodes[name] = set(n)
        sub = vgt4.rod_nodes[rods]
        K = weighted_gram(vgt4.coords, sub, 1.0)
        dofs = (n[:, None] * 2 + np.arange(2)).ravel()
        assert free_modes(K[dofs][:, dofs]).shape[1] == 3, name   # 2D rigid-body modes only
    shared = [nodes[f"c{e}"] & nodes[f"c{e + 1}"] for e in range(1, 4)]
    assert [sorted(vgt4.node_ids[i] for i in s) for s in shared] == [["J1"], ["J2"], ["J3"]]
    assert not nodes["c1"] & nodes["c3"] and not nodes["c2"] & nodes["c4"]


def test_vgt4_is_a_structure_locked_and_a_4_dof_mechanism_free(vgt4):
    st = Statics(vgt4)
    assert free_modes(st.K_ff).shape[1] == 0
    assert _modes(vgt4, vgt4.rods_of_kind("rod")) == 4
    with pytest.raises(SingularStructureError, match="4 free modes"):
        Statics(_without_actuators(vgt4))


def test_vgt4_loads(vgt4):
    down, side = (vgt4.load_vector(c).reshape(-1, 2) for c in ("tip_down", "tip_side"))
    tip = vgt4.node_index("TIP")
    assert np.count_nonzero(down) == 1 and down[tip, 1] < 0
    assert np.count_nonzero(side) == 1 and side[tip, 0] == -down[tip, 1]
    assert 1e3 <= abs(down[tip, 1]) <= 1e4
    weight = vgt4.load_vector("self_weight").reshape(-1, 2).sum(axis=0)
    mass = np.sum(vgt4.density * vgt4.A * vgt4.lengths)
    assert weight == pytest.approx([0.0, -9.81 * mass])
    st = Statics(vgt4)
    for case in vgt4.load_names:          # equilibrium: reactions balance the loads
        F = vgt4.load_vector(case)
        r = st.reactions(st.displacements(case), F)
        assert np.abs((r + F).reshape(-1, 2).sum(axis=0)).max() < 1e-6 * np.abs(F).max()


# -- vgt4_reduced (Fig. 3) -----------------------------------------------------------------

def test_vgt4_reduced_counts_and_agreement_with_the_full_model(vgt4, vgt4r):
    assert (vgt4r.n_nodes, vgt4r.n_dofs, vgt4r.n_rods) == (10, 20, 16)
    assert [vgt4r.rod_ids[i] for i in vgt4r.rods_of_kind("actuator")] == list(ACTUATORS)
    assert {c: len(r) for c, r in vgt4r.components.items()} == {f"c{e}": 3 for e in range(1, 5)}
    idx = [vgt4.node_index(n) for n in vgt4r.node_ids]
    np.testing.assert_array_equal(vgt4r.coords, vgt4.coords[idx])
    np.testing.assert_array_equal(vgt4r.fixed, vgt4.fixed[idx])
    assert vgt4.fixed.sum() == vgt4r.fixed.sum()
    for a in ACTUATORS:
        i, j = vgt4.rod_index(a), vgt4r.rod_index(a)
        assert [vgt4.node_ids[k] for k in vgt4.rod_nodes[i]] == \
               [vgt4r.node_ids[k] for k in vgt4r.rod_nodes[j]]
        assert (vgt4.min_length[i], vgt4.max_length[i]) == \
               (vgt4r.min_length[j], vgt4r.max_length[j])
    ReducedPair(vgt4, vgt4r)                 # the placement accepts the pair


def test_vgt4_reduced_is_a_structure_locked_and_a_4_dof_mechanism_free(vgt4r):
    assert free_modes(Statics(vgt4r).K_ff).shape[1] == 0
    assert _modes(vgt4r, vgt4r.rods_of_kind("rod")) == 4
    with pytest.raises(SingularStructureError, match="4 free modes"):
        Statics(_without_actuators(vgt4r))


# -- actuator strokes ----------------------------------------------------------------------

def _joint(model, actuator):
    """(hinge node, downstream component number) of an actuator: the one node shared by the
    bodies its two ends belong to (the base: supported nodes)."""
    comps = {c: set(np.unique(model.rod_nodes[r]).tolist()) for c, r in model.components.items()}
    comps["base"] = set(np.flatnonzero(model.fixed.all(axis=1)).tolist())
    ends = model.rod_nodes[model.rod_index(actuator)]
    bodies = [[c for c, n in comps.items() if e in n] for e in ends]
    assert all(len(b) == 1 for b in bodies), bodies
    (up,), (down,) = sorted(bodies, key=lambda b: (b[0] != "base", b[0]))
    hinge = comps[up] & comps[down]
    assert len(hinge) == 1, (actuator, up, down)
    assert down == f"c{int(actuator[1:])}" and up in ("base", f"c{int(actuator[1:]) - 1}")
    return hinge.pop(), int(down[1:])


def _set_actuator(model, actuator, length):
    """Reduced coordinates with ``actuator`` at ``length``: components c_e..c4 rotated about
    the joint's hinge by the law-of-cosines angle (no folding: the angle keeps its sign)."""
    hinge, e = _joint(model, actuator)
    i = model.rod_index(actuator)
    J = model.coords[hinge]
    a, b = model.rod_nodes[i]
    down_nodes = np.unique(model.rod_nodes[np.concatenate(
        [model.components[f"c{k}"] for k in range(e, 5)])])
    q_end = b if b in down_nodes else a
    p_end = a if q_end == b else b
    u, w = model.coords[p_end] - J, model.coords[q_end] - J
    r1, r2 = np.linalg.norm(u), np.linalg.norm(w)
    psi0 = np.arctan2(u[0] * w[1] - u[1] * w[0], u @ w)
    cos_psi = (r1 ** 2 + r2 ** 2 - length ** 2) / (2 * r1 * r2)
    psi = np.sign(psi0) * np.arccos(cos_psi)
    t = psi - psi0
    R = np.array([[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]])
    q = model.coords.copy()
    q[down_nodes] = (q[down_nodes] - J) @ R.T + J
    return q, abs(np.sin(psi))


@pytest.mark.parametrize("actuator", ACTUATORS)
def test_vgt4_actuator_strokes_are_reachable_without_singular_positions(vgt4, vgt4r, actuator):
    """Each stroke lies inside the triangle range (|ρ1 − ρ2|, ρ1 + ρ2) of its joint with the
    hinge angle well away from 0 and π; at both ends of the stroke (and on the way) the full
    model, placed from the reduced one, stays a structure with the actuators locked."""
    pair = ReducedPair(vgt4, vgt4r)
    i = vgt4r.rod_index(actuator)
    lo, hi, l0 = vgt4r.min_length[i], vgt4r.max_length[i], vgt4r.lengths[i]
    assert lo == pytest.approx(0.8 * l0, abs=1e-3) and hi == pytest.approx(1.2 * l0, abs=1e-3)
    for length in np.linspace(lo, hi, 5):
        q, sin_psi = _set_actuator(vgt4r, actuator, length)
        assert sin_psi > 0.5
        placed = pair.place(q).model
        assert placed.lengths[placed.rod_index(actuator)] == pytest.approx(length, rel=1e-12)
        rods = vgt4.rods_of_kind("rod")
        np.testing.assert_allclose(placed.lengths[rods], vgt4.lengths[rods], rtol=1e-12)
        assert free_modes(Statics(placed).K_ff).shape[1] == 0
