"""Reduced model → full model placement (section 4): rigid transforms per component."""

import copy
import tomllib

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from vgtcore import ModelError, Statics, load_model, model_from_dict
from vgtcore.position import solve_direct_sequence
from vgtcore.reduced import ReducedPair, place_full_model, rigid_rotations

from repo import MODELS

# -- synthetic pairs ------------------------------------------------------------------------

def _bodies(dim, sizes, refs, seed):
    """Disjoint rigid bodies b0, b1, ... (random nodes, each node braced to the dim previous
    ones) plus a supported base node G joined by actuators to every body's first node.

    Returns (full, reduced) dicts; the reduced model keeps the first ``refs[k]`` nodes of
    body k, all joined to each other (a rigid simplex or clique)."""
    rng = np.random.default_rng(seed)
    nodes, rods, red_rods, red_nodes = {"G": [0.0] * dim}, [], [], ["G"]
    for k, (n, r) in enumerate(zip(sizes, refs)):
        centre = rng.uniform(-3, 3, dim)
        ids = [f"b{k}n{j}" for j in range(n)]
        for i in ids:
            nodes[i] = (centre + rng.uniform(-1, 1, dim)).tolist()
        for j in range(1, n):
            for back in range(1, min(j, dim) + 1):
                rods.append({"id": f"b{k}r{j}_{back}", "nodes": [ids[j - back], ids[j]],
                             "component": f"b{k}"})
        for a in range(r):
            for b in range(a + 1, r):
                red_rods.append({"id": f"b{k}q{a}{b}", "nodes": [ids[a], ids[b]],
                                 "component": f"b{k}"})
        red_nodes += ids[:r]
        act = {"id": f"a{k}", "nodes": ["G", ids[0]], "kind": "actuator",
               "min_length": 0.1, "max_length": 20.0}
        rods.append(act)
        red_rods.append(dict(act))
    common = {"dim": dim, "defaults": {"E": 2.1e11, "A": 1e-4},
              "supports": {"G": list("xyz"[:dim])}}
    full = {"name": "bodies", **common, "nodes": nodes, "rods": rods}
    reduced = {"name": "bodies_reduced", **common, "rods": red_rods,
               "nodes": {i: nodes[i] for i in red_nodes}}
    return full, reduced


def _random_rotation(dim, rng):
    if dim == 2:
        a = rng.uniform(-np.pi, np.pi)
        return np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    return Rotation.random(random_state=rng).as_matrix()


def _move_bodies(full, reduced, rng):
    """Random rigid motion per body applied to the reduced nodes; the expected full coords."""
    q = reduced.coords.copy()
    x = full.coords.copy()
    motions = []
    for name in full.components:
        R, t = _random_rotation(full.dim, rng), rng.uniform(-5, 5, full.dim)
        red = np.array([i for i, n in enumerate(reduced.node_ids) if n.startswith(name + "n")])
        fn = np.array([i for i, n in enumerate(full.node_ids) if n.startswith(name + "n")])
        q[red] = q[red] @ R.T + t
        x[fn] = x[fn] @ R.T + t
        motions.append((R, t))
    return q, x, motions


@pytest.mark.parametrize("dim, sizes, refs", [(2, (5, 7, 4), (2, 3, 4)),
                                              (3, (6, 8, 5), (3, 4, 5))])
def test_rigid_motion_per_component_is_followed_exactly(dim, sizes, refs):
    rng = np.random.default_rng(dim)
    f, r = _bodies(dim, sizes, refs, seed=dim)
    full, reduced = model_from_dict(f, "full"), model_from_dict(r, "reduced")
    pair = ReducedPair(full, reduced)
    for _ in range(3):
        q, expected, motions = _move_bodies(full, reduced, rng)
        out = pair.place(q)
        scale = np.ptp(full.coords, axis=0).max()
        assert np.abs(out.x - expected).max() < 1e-12 * scale
        assert out.max_residual < 1e-12 * scale
        for k, (R, t) in enumerate(motions):
            assert np.allclose(out.rotation[k], R, atol=1e-12)
            assert np.allclose(out.translation[k], t, atol=1e-11)
            assert np.linalg.det(out.rotation[k]) == pytest.approx(1.0)
        np.testing.assert_allclose(out.model.lengths[full.rods_of_kind("rod")],
                                   full.lengths[full.rods_of_kind("rod")], rtol=1e-12)


def test_kabsch_matches_least_squares_optimum():
    """The batched fit minimizes Σ|R p − q|² over rotations (checked by a dense angle scan)."""
    rng = np.random.default_rng(7)
    P = rng.normal(size=(6, 2))
    Q = P @ _random_rotation(2, rng).T + 0.05 * rng.normal(size=(6, 2))
    P, Q = P - P.mean(0), Q - Q.mean(0)
    R = rigid_rotations(P, Q, np.zeros(6, dtype=int), 1)[0]
    a = np.linspace(-np.pi, np.pi, 200001)
    c, s = np.cos(a), np.sin(a)
    err = (((c[:, None] * P[:, 0] - s[:, None] * P[:, 1]) - Q[:, 0]) ** 2
           + ((s[:, None] * P[:, 0] + c[:, None] * P[:, 1]) - Q[:, 1]) ** 2).sum(1)
    fit = ((P @ R.T - Q) ** 2).sum()
    assert fit <= err.min() + 1e-12
    assert fit == pytest.approx(err.min(), rel=1e-6)


def test_a_mirrored_body_is_refused():
    """Mirroring a tetrahedron keeps its rod lengths but is no rigid motion (Kabsch sign fix)."""
    f, r = _bodies(3, (6,), (4,), seed=3)
    full, reduced = model_from_dict(f, "full"), model_from_dict(r, "reduced")
    q = reduced.coords.copy()
    q[1:, 2] *= -1.0                      # body nodes only; G stays
    with pytest.raises(ModelError, match=r"deforms or mirrors component 'b0'") as err:
        place_full_model(full, reduced, q)
    assert "\n" not in str(err.value)


# -- the bundled four-component arm --------------------------------------------------------

@pytest.fixture(scope="module")
def vgt4():
    full = load_model(MODELS / "vgt4.toml")
    reduced = load_model(MODELS / "vgt4_reduced.toml")
    return full, reduced, ReducedPair(full, reduced)


def _rotate_about(coords, nodes, centre, angle):
    c, s = np.cos(angle), np.sin(angle)
    out = coords.copy()
    out[nodes] = (coords[nodes] - centre) @ np.array([[c, s], [-s, c]]) + centre
    return out


def _downstream(model, first_component):
    """Indices of the nodes of components c_first .. c4."""
    comps = [f"c{e}" for e in range(first_component, 5)]
    rods = np.concatenate([model.components[c] for c in comps])
    return np.unique(model.rod_nodes[rods])


def test_reference_configuration_places_the_full_model_where_it_is(vgt4):
    full, reduced, pair = vgt4
    out = pair.place(reduced.coords)
    assert np.abs(out.x - full.coords).max() < 1e-12
    assert out.gap < 1e-12 and out.max_residual < 1e-12


@pytest.mark.parametrize("joint, hinge", [(1, "A0"), (2, "J1"), (3, "J2"), (4, "J3")])
def test_joint_rotation_moves_downstream_components_rigidly(vgt4, joint, hinge):
    """Rotating c_joint..c4 about their hinge is an exact mechanism motion of both models."""
    full, reduced, pair = vgt4
    angle = 0.3
    centre = reduced.coords[reduced.node_index(hinge)]
    q = _rotate_about(reduced.coords, _downstream(reduced, joint), centre, angle)
    expected = _rotate_about(full.coords, _downstream(full, joint), centre, angle)
    out = pair.place(q)
    assert np.abs(out.x - expected).max() < 1e-12 * pair.scale
    assert out.max_residual < 1e-12 * pair.scale
    rods = full.rods_of_kind("rod")
    np.testing.assert_allclose(out.model.lengths[rods], full.lengths[rods], rtol=1e-12)
    moved = reduced.with_coords(q)
    for rid in ("a1", "a2", "a3", "a4"):
        assert out.model.lengths[full.rod_index(rid)] == pytest.approx(
            moved.lengths[moved.rod_index(rid)], rel=1e-12)
    changed = [rid for rid in ("a1", "a2", "a3", "a4")
               if abs(moved.lengths[moved.rod_index(rid)]
                      - reduced.lengths[reduced.rod_index(rid)]) > 1e-9]
    assert changed == [f"a{joint}"]


def test_actuator_sweep_with_the_direct_solver_keeps_every_rigid_rod(vgt4):
    """Sweep a1..a4 together through their whole strokes on the reduced model (nominal -> max
    -> min -> nominal in steps of a tenth of the half-stroke, solve_direct_sequence) and place
    the full model at each position: its rigid rods keep their lengths, its actuators have the
    lengths set, and it stays a structure (K nonsingular with the actuators locked)."""
    full, reduced, pair = vgt4
    acts = ["a1", "a2", "a3", "a4"]
    idx = reduced.rod_indices(acts)
    lo, hi, l0 = reduced.min_length[idx], reduced.max_length[idx], reduced.lengths[idx]
    s = np.concatenate([np.linspace(0, 1, 11)[1:], np.linspace(1, -1, 21)[1:],
                        np.linspace(-1, 0, 11)[1:]])
    targets = l0 + np.outer(np.maximum(s, 0), hi - l0) + np.outer(np.minimum(s, 0), l0 - lo)
    seq = solve_direct_sequence(reduced, [dict(zip(acts, t)) for t in targets])
    rods = full.rods_of_kind("rod")
    for step, target in zip(seq.steps, targets):
        out = pair.place(step.x)
        np.testing.assert_allclose(out.model.lengths[rods], full.lengths[rods], rtol=1e-9)
        np.testing.assert_allclose(out.model.lengths[full.rod_indices(acts)], target, rtol=1e-9)
        assert out.max_residual < 1e-9 * pair.scale
        Statics(out.model)                     # raises SingularStructureError if singular
    assert np.abs(seq.steps[-1].x - reduced.coords).max() < 1e-8


# -- errors ---------------------------------------------------------------------------------

def _hinged_pair():
    """Two bodies sharing hinge node H; the reduced model omits H (2 other points per body)."""
    nodes = {"P0": [0.0, 0.0], "P1": [0.0, 1.0], "H": [1.0, 0.5],
             "Q0": [2.0, 0.0], "Q1": [2.0, 1.0], "G": [1.0, -1.0]}
    body = lambda c, a, b: [{"id": f"{c}{a}{b}", "nodes": [a, b], "component": c}]  # noqa: E731
    rods = (body("c1", "P0", "P1") + body("c1", "P0", "H") + body("c1", "P1", "H")
            + body("c2", "Q0", "Q1") + body("c2", "Q0", "H") + body("c2", "Q1", "H"))
    red_rods = body("c1", "P0", "P1") + body("c2", "Q0", "Q1")
    acts = [{"id": "a1", "nodes": ["G", "P0"], "kind": "actuator"},
            {"id": "a2", "nodes": ["G", "Q0"], "kind": "actuator"}]
    common = {"dim": 2, "defaults": {"E": 1.0, "A": 1.0}, "supports": {"G": ["x", "y"]}}
    full = model_from_dict({**common, "nodes": nodes, "rods": rods + acts}, "hinged.toml")
    red = model_from_dict({**common, "nodes": {k: v for k, v in nodes.items() if k != "H"},
                           "rods": red_rods + acts}, "hinged_reduced.toml")
    return full, red


def test_shared_node_placed_apart_by_two_components_raises():
    full, red = _hinged_pair()
    pair = ReducedPair(full, red)
    ids = list(red.node_ids)
    q2 = [ids.index("Q0"), ids.index("Q1")]
    about_hinge = _rotate_about(red.coords, q2, full.coords[full.node_index("H")], 0.2)
    assert pair.place(about_hinge).gap < 1e-12                 # a true mechanism motion
    elsewhere = _rotate_about(red.coords, q2, red.coords[ids.index("Q0")], 0.2)
    with pytest.raises(ModelError, match=r"node 'H', shared by components c1, c2, is placed "
                                         r"0\.\d+ m apart") as err:
        pair.place(elsewhere)
    assert "\n" not in str(err.value) and "hinged_reduced.toml" in str(err.value)


def test_deformed_reduced_solution_raises(vgt4):
    full, reduced, pair = vgt4
    q = reduced.coords.copy()
    q[reduced.node_index("S3")] += [1e-3, 0.0]
    with pytest.raises(ModelError, match=r"deforms or mirrors component 'c3'"):
        pair.place(q)
    with pytest.raises(ModelError, match=r"shape \(10, 2\)"):
        pair.place(q[:-1])


def _vgt4_dicts():
    full = tomllib.loads((MODELS / "vgt4.toml").read_text())
    red = tomllib.loads((MODELS / "vgt4_reduced.toml").read_text())
    return full, red


def _rod(d, rid):
    return next(r for r in d["rods"] if r["id"] == rid)


def _without_g_support(f, r):
    del r["supports"]["G"]


def _drop_reference_point(f, r):           # J1 becomes invisible to c2: c2 keeps J2, S2
    r["rods"] = [x for x in r["rods"] if x["id"] not in ("c2_LR", "c2_LS")]


def _loose_full_node(f, r):                 # a brace in no component reaches a new node
    f["nodes"]["M"] = [0.5, -0.5]
    f["rods"].append({"id": "brace", "nodes": ["G", "M"]})


def _no_c4(f, r):
    r["rods"] = [x for x in r["rods"] if x.get("component") != "c4"]


def _wrong_component(f, r):
    _rod(r, "c1_LS")["nodes"] = ["A0", "S2"]


def _moved_node(f, r):
    r["nodes"]["S2"][0] += 0.01


def _actuator_ends(f, r):
    _rod(r, "a3")["nodes"] = ["S2", "J3"]


def _actuator_stroke(f, r):
    _rod(r, "a2")["max_length"] = 4.0


def _extra_actuator(f, r):
    r["rods"].append({"id": "a5", "nodes": ["G", "J1"], "kind": "actuator"})


def _extra_component(f, r):
    _rod(r, "c4_LR")["component"] = "c5"


@pytest.mark.parametrize("mutate, message", [
    (_without_g_support, r"node 'G' is supported differently"),
    (_drop_reference_point, r"node 'J1' belongs to component 'c2' in the full model but to "
                            r"none of its rods here"),
    (_loose_full_node, r"node 'M' of the full model is in no component and not in the reduced"),
    (_no_c4, r"node 'TIP' is not a node of|component 'c4' has no rods"),
    (_wrong_component, r"reference point 'S2' of component 'c1' is not a node of that component"),
    (_moved_node, r"node 'S2' is 0\.01 m away"),
    (_actuator_ends, r"actuator 'a3' joins"),
    (_actuator_stroke, r"actuator 'a2': min_length/max_length differ"),
    (_extra_actuator, r"actuator 'a5' is only in the reduced model"),
    (_extra_component, r"component 'c5' is not a component of the full model"),
])
def test_inconsistent_pairs_raise_one_line_model_errors(mutate, message):
    f, r = _vgt4_dicts()
    f, r = copy.deepcopy(f), copy.deepcopy(r)
    mutate(f, r)
    full, red = model_from_dict(f, "vgt4.toml"), model_from_dict(r, "vgt4_reduced.toml")
    with pytest.raises(ModelError, match=message) as err:
        ReducedPair(full, red)
    assert "\n" not in str(err.value)
    assert str(err.value).startswith("vgt4_reduced.toml (reduced model of vgt4.toml): ")


def test_too_few_reference_points_raise():
    f, r = _bodies(3, (6,), (3,), seed=5)
    ids = list(r["nodes"])                  # G, b0n0, b0n1, b0n2: make the three collinear
    a, b = np.array(r["nodes"][ids[1]]), np.array(r["nodes"][ids[2]])
    f["nodes"][ids[3]] = r["nodes"][ids[3]] = (2 * b - a).tolist()
    with pytest.raises(ModelError, match=r"component 'b0' has too few reference points .*"
                                         r"3 non-collinear"):
        ReducedPair(model_from_dict(f, "full"), model_from_dict(r, "reduced"))
    f3, r3 = _bodies(3, (6,), (2,), seed=5)   # one rod: a line cannot fix a 3D body
    with pytest.raises(ModelError, match=r"component 'b0' has too few reference points to fix its "
                                         r"position \(needs 3 non-collinear, has 2\)"):
        ReducedPair(model_from_dict(f3, "full"), model_from_dict(r3, "reduced"))
    f2, r2 = _bodies(2, (4,), (2,), seed=6)
    r2["rods"] = [x for x in r2["rods"] if x.get("component") != "b0"]
    r2["rods"].append({"id": "one", "nodes": ["b0n0", "G"], "component": "b0"})
    with pytest.raises(ModelError, match=r"reference point 'G' of component 'b0'"):
        ReducedPair(model_from_dict(f2, "full"), model_from_dict(r2, "reduced"))


def test_a_full_model_without_components_is_refused():
    warren = load_model(MODELS / "warren8.toml")
    with pytest.raises(ModelError, match=r"the full model has no components"):
        ReducedPair(warren, warren)
