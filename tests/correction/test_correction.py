"""The correction solver (eqs 19-30) against independent minimizations and the paper's identities."""

import numpy as np
import pytest
import scipy.optimize as opt

from vgtcore import ModelError, Statics, model_from_dict, model_to_dict
from vgtcore.correction.components import build_components, local_rod_vectors
from vgtcore.correction.direct import correct, corrected_displacements, influence_matrix
from vgtexamples.models import tower3d, warren

from repo import ROOT


@pytest.fixture(scope="module")
def truss():
    return Statics(warren(bays=4, components=True))


@pytest.fixture(scope="module")
def tower():
    return Statics(tower3d())


def _minimize(fun, u):
    """Independent reference: BFGS from zero on a smooth quadratic."""
    res = opt.minimize(fun, np.zeros(u), method="BFGS", options={"gtol": 1e-14, "maxiter": 10_000})
    return res.x, res.fun


@pytest.mark.parametrize("links", [("D1",), ("D1", "T2"), ("B0", "V3", "X2"), ("T0", "T3", "D0", "V2")])
def test_energy_objective_is_the_minimum_of_residual_energy(truss, links):
    model = truss.model
    res = correct(truss, "F2", links, "energy")
    delta = truss.displacements("F2")
    U = influence_matrix(truss, model.rod_indices(links))
    scale = 1.0 / np.abs(res.forces).max()
    # minimize v(f) = ½ (δ + U f)ᵀ K (δ + U f) with an optimizer, forces scaled to O(1)
    v = lambda x: truss.energy(delta + U @ (x / scale)) / res.energy_before  # noqa: E731
    x, fmin = _minimize(v, len(links))
    assert res.beta == pytest.approx(fmin, rel=1e-7, abs=1e-12)
    np.testing.assert_allclose(res.forces, x / scale, rtol=1e-5)
    assert res.energy_before == pytest.approx(0.5 * delta @ truss.model.load_vector("F2"), rel=1e-12)


@pytest.mark.parametrize("case", ["F1", "F2"])
def test_beta_identity_of_eq27(truss, case):
    """β = 1 − fᵀb / (2V) with b = −Uᵀ K δ (eqs 26-27)."""
    links = ("D1", "T2", "V0")
    res = correct(truss, case, links, "energy")
    U = influence_matrix(truss, truss.model.rod_indices(links))
    b = -U.T @ (truss.K @ res.displacements)
    assert res.beta == pytest.approx(1.0 - res.forces @ b / (2 * res.energy_before), rel=1e-12)


def test_strokes_are_forces_over_link_stiffness(truss):
    res = correct(truss, "F1", ("D1", "B2"), "energy")
    k = truss.model.E * truss.model.A / truss.model.lengths
    np.testing.assert_allclose(res.strokes, res.forces / k[truss.model.rod_indices(("D1", "B2"))])
    # a free length change e_j of link j is the force pair k_j e_j h_j: same corrected field
    S = truss.model.rod_indices(("D1", "B2"))
    np.testing.assert_allclose(res.corrected, res.displacements
                               + truss.solve(truss.H[:, S] @ (k[S] * res.strokes)), atol=1e-18)


@pytest.mark.parametrize("objective", ["energy", "points", "component"])
def test_the_corrected_shape_is_eq_21_from_one_function(tower, objective):
    """δ* = δ + K⁻¹ H_S f: correct()'s, from U = K⁻¹ H_S, and from one solve of H_S f."""
    model = tower.model
    links = ("v00", "d11", "e01")
    res = correct(tower, "L1", links, objective)
    S = model.rod_indices(links)
    U = influence_matrix(tower, S)
    delta = tower.displacements("L1")
    with_U = corrected_displacements(tower, delta, S, res.forces, influence=U)
    assert np.array_equal(with_U, res.corrected)
    one_solve = corrected_displacements(tower, delta, S, res.forces)
    np.testing.assert_allclose(one_solve, res.corrected, rtol=0, atol=1e-12 * np.abs(delta).max())


def test_all_rods_active_in_a_determinate_truss_cancel_everything():
    statics = Statics(warren(bays=3, extra_diagonals=False))
    assert statics.model.n_rods == statics.free.size  # statically determinate
    res = correct(statics, "F2", statics.model.rod_ids, "energy")
    assert res.beta < 1e-12
    assert np.abs(res.corrected).max() < 1e-12 * np.abs(res.displacements).max()


def test_adding_a_link_never_raises_beta(truss):
    rng = np.random.default_rng(3)
    ids = truss.model.rod_ids
    for objective in ("energy", "points", "component"):
        for _ in range(5):
            picks = list(rng.choice(len(ids), size=4, replace=False))
            betas = [correct(truss, "F2", [ids[i] for i in picks[:k]], objective).beta
                     for k in range(1, 5)]
            assert np.all(np.diff(betas) <= 1e-12), (objective, betas)


def test_dependent_links_give_the_least_squares_answer(truss):
    """Two rods on the same pair of nodes have the same h: A is singular (eq 25)."""
    data = model_to_dict(truss.model)
    twin = dict(next(r for r in data["rods"] if r["id"] == "D1"), id="D1twin")
    data["rods"].append(twin)
    statics = Statics(model_from_dict(data))
    for objective in ("energy", "points", "component"):
        both = correct(statics, "F2", ("D1", "D1twin"), objective)
        one = correct(statics, "F2", ("D1",), objective)
        assert np.isfinite(both.beta) and np.all(np.isfinite(both.forces))
        assert both.beta == pytest.approx(one.beta, rel=1e-10)
        # minimum norm: the force is shared in proportion to the stiffnesses' pair direction
        assert both.forces[0] == pytest.approx(both.forces[1], rel=1e-8)


def test_points_objective_against_weighted_least_squares(tower):
    model = tower.model
    links = ("v00", "d11")
    res = correct(tower, "L0", links, "points")
    dofs, w = model.precision_dofs()
    U = influence_matrix(tower, model.rod_indices(links))
    d = res.displacements[dofs]
    scale = 1.0 / np.abs(res.forces).max()
    vm = lambda x: 0.5 * np.sum(w * (d + U[dofs] @ (x / scale)) ** 2) / res.energy_before  # noqa
    _, fmin = _minimize(vm, len(links))
    assert res.beta == pytest.approx(fmin, rel=1e-7, abs=1e-12)
    assert res.energy_before == pytest.approx(0.5 * np.sum(w * d ** 2), rel=1e-14)


def test_points_objective_with_more_links_than_dofs_is_exact_and_minimum_norm(tower):
    model = tower.model
    links = ("v00", "d11", "e01", "r21", "v12")          # 5 links, 4 precision DOFs
    res = correct(tower, "L1", links, "points")
    assert res.beta < 1e-20
    dofs, w = model.precision_dofs()
    W = influence_matrix(tower, model.rod_indices(links))[dofs]
    f_ref = -np.linalg.pinv(np.sqrt(w)[:, None] * W) @ (np.sqrt(w) * res.displacements[dofs])
    np.testing.assert_allclose(res.forces, f_ref, rtol=1e-8)


def test_component_rigid_modes_store_no_energy_and_b_is_the_same_from_delta_or_delta_d(truss, tower):
    for statics, dim in ((truss, 2), (tower, 3)):
        model = statics.model
        delta = statics.displacements(model.load_names[0])
        for comp in build_components(model).values():
            assert comp.n_rigid == (3 if dim == 2 else 6)
            scale = np.abs(comp.k).max()
            assert np.abs(comp.k @ comp.Psi_r).max() < 1e-9 * scale          # eq 4
            d = comp.to_local(delta)
            d_r, d_d = comp.split(d)
            assert comp.energy(d_r) < 1e-12 * comp.energy(d)
            assert comp.energy(d_d) == pytest.approx(comp.energy(d), rel=1e-9)
            v = local_rod_vectors(comp, model, comp.rods[:3])
            np.testing.assert_allclose(comp.Psi_r.T @ v, 0.0, atol=1e-12)  # self-equilibrated
            U = comp.pinv_apply(v)
            np.testing.assert_allclose(comp.k @ U, v, atol=1e-9 * np.abs(v).max())  # eq 20
            np.testing.assert_allclose(-U.T @ comp.k @ d_d, -v.T @ d, rtol=1e-8)    # b^e


def test_component_stiffness_is_independent_of_the_position(tower):
    """Eq 2: k^e in local coordinates does not change when the component moves rigidly."""
    model = tower.model
    theta = 0.7
    Rz = np.array([[np.cos(theta), -np.sin(theta), 0], [np.sin(theta), np.cos(theta), 0], [0, 0, 1]])
    moved = model.with_coords(model.coords @ Rz.T + np.array([0.3, -2.0, 5.0]))
    for name, comp in build_components(model).items():
        other = build_components(moved)[name]
        np.testing.assert_allclose(other.k, comp.k, atol=1e-6 * np.abs(comp.k).max())


def test_component_objective_against_independent_minimization(truss):
    res = correct(truss, "F1", ("D0", "T0", "X3"), "component")
    model = truss.model
    delta = res.displacements
    total_after = 0.0
    for name, comp in build_components(model).items():
        d_d = comp.split(comp.to_local(delta))[1]
        mine = [j for j in ("D0", "T0", "X3") if model.component[model.rod_index(j)] == name]
        if not mine:
            total_after += comp.energy(d_d)
            continue
        v = local_rod_vectors(comp, model, model.rod_indices(mine))
        # independent: the isolated component fixed by a minimal set of supports (3 DOFs)
        def reduced(j):
            return [i for i in range(len(comp.dofs)) if i not in (0, 1, j)]
        j = min(range(2, len(comp.dofs)),
                key=lambda j: np.linalg.cond(comp.k[np.ix_(reduced(j), reduced(j))]))
        free = reduced(j)
        Uf = np.linalg.solve(comp.k[np.ix_(free, free)], v[free])
        U = np.zeros_like(v)
        U[free] = Uf
        scale = 1e-4 / np.abs(U).max()
        fun = lambda x: comp.energy(d_d + U @ (x * scale)) / comp.energy(d_d)  # noqa: E731
        x, fmin = _minimize(fun, len(mine))
        assert res.components[name].beta == pytest.approx(fmin, rel=1e-6, abs=1e-12)
        total_after += fmin * comp.energy(d_d)
    assert res.energy_after == pytest.approx(total_after, rel=1e-6)


def test_bad_requests_are_refused(truss):
    with pytest.raises(ModelError, match="unknown rod 'nope'"):
        correct(truss, "F1", ("nope",))
    with pytest.raises(ModelError, match="named twice"):
        correct(truss, "F1", ("D1", "D1"))
    with pytest.raises(ModelError, match="unknown load case"):
        correct(truss, "F9", ("D1",))
    with pytest.raises(ModelError, match="unknown objective"):
        correct(truss, "F1", ("D1",), "volume")


def test_an_objective_kind_is_one_object_named_as_files_name_it(truss):
    """The name in, the kind out (the kind itself too); an unknown name is one line; a kind
    pickled comes back as the same object; the kind or its name correct alike."""
    import pickle

    from vgtcore.correction.kinds import COMPONENT, OBJECTIVE_KINDS, POINTS, objective_kind
    from vgtcore.model.units import SI

    assert list(OBJECTIVE_KINDS) == ["energy", "points", "component"]
    assert all(objective_kind(name) is kind and objective_kind(kind) is kind
               and pickle.loads(pickle.dumps(kind)) is kind
               for name, kind in OBJECTIVE_KINDS.items())
    with pytest.raises(ModelError, match=r"^unknown objective 'volume' \(use energy, points, "
                                         r"component\)$"):
        objective_kind("volume")
    with pytest.raises(ModelError, match="unknown objective"):
        objective_kind(["points"])
    by_name, by_kind = correct(truss, "F1", ("D1", "T2"), "component"), \
        correct(truss, "F1", ("D1", "T2"), COMPONENT)
    assert by_kind.objective == "component" and by_kind.beta == by_name.beta
    bare = Statics(model_from_dict({**model_to_dict(truss.model), "precision_points": []}))
    assert POINTS.lacks(bare.model) and not POINTS.lacks(truss.model)
    with pytest.raises(ModelError, match=r"the points objective needs precision points$"):
        correct(bare, "F1", ("D1",), POINTS)
    assert (POINTS.form_unit(SI), POINTS.residual_unit(SI), COMPONENT.residual_unit(SI)) == \
        ("m²", "m", "J")


def test_a_link_that_does_not_move_the_points_gets_no_force():
    """warren8 is statically determinate: a stroke of v4 moves T4 only, not B3 or B5."""

    from vgtcore import Influence, load_model

    model = load_model(ROOT / "studies" / "models" / "warren8.toml")
    statics = Statics(model)
    S = model.rod_indices(["v4"])
    dofs, _ = model.precision_dofs()
    U = influence_matrix(statics, S)
    assert np.abs(U[dofs]).max() < 1e-12 * np.abs(U).max()      # round-off only
    res = correct(statics, "F1+F2", ["v4"], "points")
    assert res.beta == 1.0 and np.all(res.forces == 0.0)
    form = Influence(statics).points_form
    assert np.all(form.beta(S) == 1.0) and np.all(form.forces(S) == 0.0)
