"""Scenario precompute and the batched objective against the direct formulas (eqs 19-30)."""

import pickle

import numpy as np
import pytest

from placement.errors import PlacementError
from placement.search.objective.batched import Objective, semidefinite_reduction
from placement.search.scenarios import ScenarioSet, build_scenarios
from vgtcore import Influence, QuadraticForm, Statics, load_model, model_from_dict
from vgtcore.correction.direct import correct
from vgtcore.errors import ModelError, SingularStructureError
from vgtexamples.models import warren

from repo import MODELS


def shaken(model, n, scale=0.01, seed=0):
    """n configurations of ``model``: its nodes moved randomly by up to ``scale`` (m)."""
    rng = np.random.default_rng(seed)
    return {f"c{k}": model.coords + scale * rng.uniform(-1, 1, model.coords.shape)
            for k in range(n)}


def random_sets(c, u, n, seed):
    rng = np.random.default_rng(seed)
    return np.array([rng.choice(c, u, replace=False) for _ in range(n)])


def direct_beta(sc, configs, model, X, objective):
    """β (P, M, L) by the direct formulas: assemble U, A, b and solve, per scenario."""
    out = np.empty((len(X), sc.n_configurations, sc.n_loads))
    for m, name in enumerate(sc.configurations):
        statics = Statics(model.with_coords(configs[name]))
        for p, S in enumerate(X):
            links = [sc.candidates[i] for i in S]
            for l, case in enumerate(sc.loads):
                out[p, m, l] = correct(statics, case, links, objective).beta
    return out


@pytest.mark.parametrize("objective", ["energy", "points", "component"])
def test_batched_objective_matches_direct_formulas(objective):
    model = warren(bays=4, components=True)          # cross-braced: statically indeterminate
    configs = shaken(model, 2)
    sc = build_scenarios(model, configs, objective=objective, n_jobs=1)
    obj = Objective(sc)
    for Xu in [random_sets(sc.n_candidates, u, 4, seed=u) for u in (1, 3, 5)]:
        beta = obj.beta(Xu)
        ref = direct_beta(sc, configs, model, Xu, objective)
        # β is O(1); where the links correct everything β is round-off, hence the atol
        np.testing.assert_allclose(beta, ref, rtol=1e-10, atol=1e-13)


def test_warren8_energy_and_points_match_direct_formulas():
    model = load_model(MODELS / "warren8.toml")
    configs = {"m0": model.coords}
    for objective in ("energy", "points"):
        sc = build_scenarios(model, configs, objective=objective, n_jobs=1)
        # rods with no influence on the precision points (v4, b8 ...) make Φ^c columns of
        # pure round-off: the direct formula's lstsq on such a lone column is noise, so
        # compare on sets of two or more links, where the rank decision is unambiguous
        X = random_sets(sc.n_candidates, 3, 12, seed=3)
        np.testing.assert_allclose(Objective(sc).beta(X), direct_beta(sc, configs, model, X, objective),
                                   rtol=1e-10, atol=1e-13)


def test_rods_without_influence_leave_beta_at_one():
    """Warren8's v4 carries no force under any load and moves no precision point: exactly β = 1."""
    model = load_model(MODELS / "warren8.toml")
    sc = build_scenarios(model, objective="points", n_jobs=1)
    assert np.all(Objective(sc).beta(sc.positions(["v4"])[None, :]) == 1.0)


def test_collinear_links_between_supports_give_the_least_squares_value():
    """Rods a-b and b-c on a line between two supports: Φ_SS is singular (rank 1)."""
    model = model_from_dict({
        "dim": 2, "defaults": {"E": 2e11, "A": 1e-4},
        "nodes": {"a": [0, 0], "b": [1, 0], "c": [2, 0], "d": [1, 1], "e": [2, 1]},
        "rods": [{"id": "ab", "nodes": ["a", "b"]}, {"id": "bc", "nodes": ["b", "c"]},
                 {"id": "bd", "nodes": ["b", "d"]}, {"id": "be", "nodes": ["b", "e"]}],
        "supports": {"a": ["x", "y"], "c": ["x", "y"], "d": ["x", "y"], "e": ["x", "y"]},
        "loads": [{"name": "P", "forces": {"b": [3e3, -2e3]}}],
    })
    sc = build_scenarios(model, n_jobs=1)
    S = sc.positions(["ab", "bc"])
    form = sc.form(0)
    assert np.linalg.matrix_rank(form.Phi[np.ix_(S, S)], tol=1e-8 * form.Phi.max()) == 1
    beta = Objective(sc).beta(S[None, :])[0, 0]
    assert np.all(np.isfinite(beta))
    np.testing.assert_allclose(beta, form.beta(S), rtol=1e-10)
    np.testing.assert_allclose(beta, correct(Statics(model), "P", ["ab", "bc"]).beta, rtol=1e-10)
    np.testing.assert_allclose(beta, form.beta(S[:1]), rtol=1e-10)   # the second adds nothing


def test_duplicated_and_empty_columns_are_dropped_not_nan():
    model = warren(bays=4)
    form = Influence(Statics(model)).energy_form
    c = form.Phi.shape[0]
    idx = np.r_[np.arange(c), 3, 7]                     # rods 3 and 7 a second time
    Phi = np.zeros((c + 3, c + 3))
    Phi[:c + 2, :c + 2] = form.Phi[np.ix_(idx, idx)]    # ... and one column of zeros
    g = np.zeros((form.g.shape[0], c + 3))
    g[:, :c + 2] = form.g[:, idx]
    sc = ScenarioSet("energy", Phi[None], g[None], form.twoV[None], ("m0",), ("F1", "F2"),
                     tuple(f"r{i}" for i in range(c + 3)), np.arange(c + 3),
                     (None,) * (c + 3))
    obj = Objective(sc)
    X = np.array([[3, c, 7], [3, 7, c + 1], [3, 7, c + 2], [1, 2, 5]])
    beta = obj.beta(X)
    assert np.all(np.isfinite(beta))
    single = Objective(sc).beta(np.array([[3, 7], [3, 7], [3, 7]]))
    np.testing.assert_allclose(beta[:3], single, rtol=1e-12)
    ref = QuadraticForm(Phi, g, form.twoV)
    for p, S in enumerate(X):
        np.testing.assert_allclose(beta[p, 0], ref.beta(S), rtol=1e-10)


def test_points_objective_with_more_links_than_point_dofs():
    """Warren test truss: 3 precision DOFs, 5 links: Φ^c has rank 3, every point corrected."""
    model = warren(bays=4)
    sc = build_scenarios(model, objective="points", n_jobs=1)
    X = random_sets(sc.n_candidates, 5, 6, seed=4)
    beta = Objective(sc).beta(X)
    ref = np.array([[sc.form(0).beta(S)] for S in X])
    assert np.all(np.isfinite(beta))
    np.testing.assert_allclose(beta, ref, atol=1e-12)


def test_semidefinite_reduction_against_pseudoinverse():
    rng = np.random.default_rng(1)
    u, B, L, r = 6, 50, 2, 4
    W = rng.normal(size=(B, r, u))
    A = np.einsum("bru,brv->uvb", W, W)                 # rank 4 PSD blocks
    G = np.einsum("bru,brl->ubl", W, rng.normal(size=(B, r, L)))   # in range(A)
    ref = np.array([G[:, b].T @ np.linalg.pinv(A[:, :, b]) @ G[:, b] for b in range(B)])
    diag = A[np.arange(u), np.arange(u)].copy()
    W = np.concatenate([A, G.transpose(0, 2, 1)], axis=1)          # [A | Gᵀ] (u, u + L, B)
    q = semidefinite_reduction(W, u, 1e-10 * diag)
    np.testing.assert_allclose(q.T, np.diagonal(ref, axis1=1, axis2=2), rtol=1e-9)


def test_adding_a_link_never_raises_any_beta():
    model = warren(bays=4, components=True)
    for objective in ("energy", "points", "component"):
        sc = build_scenarios(model, shaken(model, 2, seed=5), objective=objective, n_jobs=1)
        X = random_sets(sc.n_candidates, 4, 30, seed=6)
        obj = Objective(sc)
        assert np.all(obj.beta(X) <= obj.beta(X[:, :3]) + 1e-12)
        assert np.all(obj.beta(X[:, :3]) <= obj.beta(X[:, :2]) + 1e-12)


def test_aggregates_counters_and_chunking():
    model = warren(bays=4)
    sc = build_scenarios(model, shaken(model, 3, seed=2), n_jobs=1)
    X = random_sets(sc.n_candidates, 3, 40, seed=7)
    obj = Objective(sc)
    ev = obj.evaluate(X, per_scenario=True)
    flat = ev.beta.reshape(40, -1)
    assert np.array_equal(ev.values, flat.max(axis=1))
    assert np.array_equal(ev.worst, flat.argmax(axis=1))
    assert obj.evaluations == 40 and obj.scenario_evaluations == 40 * 3 * 2
    mean = Objective(sc, "mean")(X)
    np.testing.assert_allclose(mean, flat.mean(axis=1), rtol=1e-15)
    # results do not depend on how the batch is cut (bitwise)
    tiny = Objective(sc, chunk_bytes=1)
    assert tiny.chunk_size(3) == 1
    assert np.array_equal(tiny.beta(X), ev.beta)
    assert np.array_equal(np.array([obj.value(S) for S in X]), ev.values)
    with pytest.raises(PlacementError, match="candidate positions"):
        obj(np.array([[0, sc.n_candidates]]))
    with pytest.raises(PlacementError, match="aggregate"):
        Objective(sc, "median")


def test_scenario_set_labels_memory_and_pickling():
    model = warren(bays=4)
    loads = {"F1": "F1", "both": ["F1", "F2"], "push": np.ones(model.n_dofs)}
    sc = build_scenarios(model, shaken(model, 2), loads=loads, n_jobs=1)
    assert sc.Phi.shape == (2, sc.n_candidates, sc.n_candidates)
    assert sc.g.shape == (2, 3, sc.n_candidates) and sc.twoV.shape == (2, 3)
    assert sc.labels[:3] == [("c0", "F1"), ("c0", "both"), ("c0", "push")]
    assert sc.nbytes == sc.Phi.nbytes + sc.g.nbytes + sc.twoV.nbytes + sc.rod_indices.nbytes
    assert sc.memory.endswith("kB")
    # the "both" set is the sum of the two cases: g is linear in the force
    F1 = build_scenarios(model, shaken(model, 2), loads=["F1", "F2"], n_jobs=1)
    np.testing.assert_allclose(sc.g[:, 1], F1.g[:, 0] + F1.g[:, 1], rtol=1e-12)
    back = pickle.loads(pickle.dumps(sc))
    assert np.array_equal(back.Phi, sc.Phi) and back.labels == sc.labels
    # default candidates are the rods of kind "rod", in model order
    assert sc.candidates == model.rod_ids
    only = build_scenarios(model, loads=["F1"], candidates=["V0", "B1"], n_jobs=1)
    assert only.candidates == ("B1", "V0")
    assert "B1" not in build_scenarios(model, exclude=["B1"], n_jobs=1).candidates


def test_self_weight_is_recomputed_per_configuration():
    model = load_model(MODELS / "vgt4.toml")
    moved = model.coords.copy()
    moved[:, 1] *= 1.3                                    # longer rods: more weight
    sc = build_scenarios(model, {"a": model.coords, "b": moved}, loads=["self_weight"], n_jobs=1)
    for g, coords in zip(sc.g, (model.coords, moved)):
        at = model.with_coords(coords)
        ref = Influence(Statics(at), sc.rod_indices,
                        {"w": at.load_vector("self_weight")}).elongations
        np.testing.assert_allclose(g, ref, rtol=1e-12)
    assert not np.allclose(sc.g[0], sc.g[1], rtol=0.05)


def test_bad_scenario_requests():
    model = warren(bays=4)
    flat = model.coords.copy()
    flat[1::2, 0] += 0.05                                 # top nodes moved onto the bottom
    flat[:, 1] = 0.0                                      # line: every rod horizontal
    with pytest.raises(SingularStructureError, match="configuration 'flat'"):
        build_scenarios(model, {"ok": model.coords, "flat": flat}, n_jobs=1)
    with pytest.raises(ModelError, match="unknown rod 'nope'"):
        build_scenarios(model, candidates=["B0", "nope"], n_jobs=1)
    with pytest.raises(ModelError, match="named twice"):
        build_scenarios(model, candidates=["B0", "B0"], n_jobs=1)
    with pytest.raises(PlacementError, match="no load cases"):
        build_scenarios(model, loads=[], n_jobs=1)
    with pytest.raises(ModelError, match="unknown load case"):
        build_scenarios(model, loads=["F9"], n_jobs=1)
    with pytest.raises(ModelError, match="unknown objective"):
        build_scenarios(model, objective="stress", n_jobs=1)
    with pytest.raises(ModelError, match="configuration 'm0'"):
        build_scenarios(model, [np.zeros((2, 2))], n_jobs=1)


def test_load_combinations_are_the_weighted_sums_of_their_cases():
    from placement.search.scenarios import build_scenarios
    from vgtexamples.models import warren

    model = warren(bays=4)
    combo = build_scenarios(model, loads={"mix": {"F1": 2.0, "F2": -0.5}}, n_jobs=1)
    vector = build_scenarios(model, loads={"mix": 2.0 * model.load_vector("F1")
                                           - 0.5 * model.load_vector("F2")}, n_jobs=1)
    np.testing.assert_array_equal(combo.g, vector.g)
    np.testing.assert_array_equal(combo.twoV, vector.twoV)
    with pytest.raises(ModelError, match="unknown load case 'F7'"):
        build_scenarios(model, loads={"bad": {"F7": 1.0}}, n_jobs=1)


def test_a_dense_scenario_set_too_large_for_memory_is_refused_before_any_work(monkeypatch):
    from placement.errors import PlacementError
    from placement.search import scenarios
    from placement.search.scenarios import build_scenarios
    from vgtexamples.models import warren

    model = warren(bays=4)
    c = model.n_rods
    need = 8 * (c * c + 2 * c + 2)            # one configuration, two load cases
    monkeypatch.setattr(scenarios, "available_memory", lambda: 2 * need - 16)
    monkeypatch.setattr(scenarios, "_configuration_forms",
                        lambda *a: pytest.fail("precompute started"))
    with pytest.raises(PlacementError, match=r"more than half of the .* free"):
        build_scenarios(model, candidates=list(model.rod_ids), n_jobs=1, storage="dense")
    monkeypatch.undo()
    assert build_scenarios(model, candidates=list(model.rod_ids), n_jobs=1).Phi.shape == (1, c, c)


def test_drop_one_equals_evaluating_each_smaller_set():
    """The Schur-complement shortcut against the batched evaluation of every S without one
    link; dependent links (a singular Φ_SS) fall back to that evaluation."""
    from placement.search.methods.local import without_each
    from placement.search.scenarios import build_scenarios
    from vgtexamples.models import tower3d, warren

    model = tower3d(levels=5)
    rng = np.random.default_rng(2)
    confs = [model.coords + 0.02 * rng.standard_normal(model.coords.shape) for _ in range(3)]
    for storage in ("dense", "lazy"):
        sc = build_scenarios(model, confs, n_jobs=1, storage=storage)
        for aggregate in ("max", "mean"):
            objective = Objective(sc, aggregate)
            for n in (2, 5, 11):
                S = np.sort(rng.choice(sc.n_candidates, size=n, replace=False))
                before = objective.evaluations
                fast = objective.drop_one(S)
                assert objective.evaluations == before + n
                np.testing.assert_allclose(fast, objective(without_each(S)), rtol=0, atol=1e-12)
    # more links than the two-DOF precision point can use: Φ_SS is singular
    sc = build_scenarios(warren(bays=4), objective="points", n_jobs=1)
    objective = Objective(sc)
    S = np.arange(4)
    np.testing.assert_array_equal(objective.drop_one(S), objective(without_each(S)))
    with pytest.raises(PlacementError, match="at least two links"):
        objective.drop_one([3])
