"""Random rod errors and initial strains in the correction: the closed-form expected β against
the direct formulas column by column, against a seeded Monte Carlo estimate (three standard
errors), against an independent minimization, and identities."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import minimize

from placement.search import Problem, build_scenarios
from vgtcore import Statics, correct, model_from_dict, model_to_dict
from vgtcore.correction.limits import Limits
from vgtcore.correction.random_errors import expected_correction, monte_carlo, random_statics
from vgtcore.initial_strain import equivalent_forces, error_deviations
from vgtexamples.models import error_load_sets, tower3d, warren, with_errors

MODELS = {"warren": lambda: with_errors(warren(bays=4, components=True)),
          "tower": lambda: with_errors(tower3d(levels=2, seed=1), seed=1)}



def _placements(sc, u, n, seed=0):
    rng = np.random.default_rng(seed)
    return np.sort(np.array([rng.choice(sc.n_candidates, u, replace=False) for _ in range(n)]), 1)


@pytest.mark.parametrize("name", list(MODELS))
@pytest.mark.parametrize("objective", ["energy", "points", "component"])
def test_closed_form_equals_the_direct_formulas_column_by_column(name, objective):
    """The search's pooled β of every load set (fast form, compressed columns) equals
    E[v]/E[V] from the direct formulas of eqs 19-30 on every load column; the fixed
    thermal/fabrication case equals correct() on its load."""
    model = MODELS[name]()
    sets = error_load_sets(model)
    sc = build_scenarios(model, loads=sets, objective=objective, n_jobs=1)
    assert sc.random and sc.n_columns > sc.n_loads
    statics = Statics(model)
    for u in (1, 2, 4):
        X = _placements(sc, u, 4, seed=u)
        beta = Problem(sc, u).objective().beta(X)
        for p, S in enumerate(X):
            links = [sc.candidates[j] for j in S]
            for l, spec in enumerate(sets.values()):
                ref = expected_correction(statics, spec, links, objective).beta
                assert beta[p, 0, l] == pytest.approx(ref, rel=1e-9, abs=1e-11)
            direct = correct(statics, "hot", links, objective).beta
            assert beta[p, 0, 2] == pytest.approx(direct, rel=1e-9, abs=1e-11)


@pytest.mark.parametrize("name", list(MODELS))
@pytest.mark.parametrize("objective", ["energy", "points"])
def test_closed_form_is_within_three_standard_errors_of_monte_carlo(name, objective):
    model = MODELS[name]()
    sets = {k: v for k, v in error_load_sets(model).items() if k != "hot"}
    sc = build_scenarios(model, loads=sets, objective=objective, n_jobs=1)
    statics = Statics(model)
    u = 2                                   # fewer links than point DOFs: β stays well above 0
    X = _placements(sc, u, 2, seed=7)
    beta = Problem(sc, u).objective().beta(X)
    assert beta.min() > 1e-3
    for p, S in enumerate(X):
        links = [sc.candidates[j] for j in S]
        for l, spec in enumerate(sets.values()):
            mc = monte_carlo(statics, spec, links, objective, samples=3000, seed=p + 10 * l)
            assert 0 < mc.standard_error < 0.05 * beta[p, 0, l]
            assert abs(mc.beta - beta[p, 0, l]) <= 3 * mc.standard_error
            assert 0 <= mc.beta_quantile and mc.residual_quantile > 0


def test_monte_carlo_is_seeded_and_its_error_shrinks_with_samples():
    model = MODELS["warren"]()
    statics = Statics(model)
    a = monte_carlo(statics, {"fab": 1.0}, ["D1", "T2"], samples=500, seed=4)
    b = monte_carlo(statics, {"fab": 1.0}, ["D1", "T2"], samples=500, seed=4)
    c = monte_carlo(statics, {"fab": 1.0}, ["D1", "T2"], samples=8000, seed=4)
    assert a == b
    assert c.standard_error < 0.5 * a.standard_error


def test_a_link_takes_out_its_own_fabrication_error():
    """Errors on one rod only, that rod as the link: its stroke −ΔL cancels the distortion,
    so β = 0 and the stroke's deviation is the rod's σ; under a fixed ΔL the stroke is −ΔL."""
    d = model_to_dict(warren(bays=4))
    d["loads"] = [{"name": "one", "kind": "random", "length_sigma": {"D1": 2e-4}},
                  {"name": "fixed", "length_errors": {"D1": 5e-4}}]
    model = model_from_dict(d, source="one-rod")
    statics = Statics(model)
    ex = expected_correction(statics, {"one": 1.0}, ["D1"])
    assert ex.energy_before > 0 and ex.beta == pytest.approx(0.0, abs=1e-12)
    assert ex.stroke_std[0] == pytest.approx(2e-4, rel=1e-10)
    res = correct(statics, "fixed", ["D1"])
    assert res.beta == pytest.approx(0.0, abs=1e-12)
    assert res.strokes[0] == pytest.approx(-5e-4, rel=1e-10)
    sc = build_scenarios(model, objective="energy", n_jobs=1)
    assert Problem(sc, 1).objective().beta(sc.positions(["D1"])[None])[0, 0] == \
        pytest.approx([0.0, 0.0], abs=1e-12)


def test_strokes_as_initial_strains_reach_the_minimum_of_eq_22():
    """Independent of the equivalent-force algebra: give the links free length changes e
    (initial strains, like the thermal load), solve the statics, and minimize ½ δ*ᵀ K δ* over
    e with BFGS; the minimum is the fast form's β and the minimizer its strokes."""
    model = MODELS["warren"]()
    statics = Statics(model)
    links = ["D1", "T2", "B3"]
    S = model.rod_indices(links)
    base = model.free_elongations("hot")
    V = statics.energy(statics.displacements("hot"))

    def energy(e):
        e0 = base.copy()
        e0[S] += e
        F = model.load_vector(model.load_names[0]) + equivalent_forces(model, e0)
        return statics.energy(statics.solve(F)) / V

    res = correct(statics, "hot", links)
    opt = minimize(energy, np.zeros(3), method="BFGS", options={"gtol": 1e-12})
    assert opt.fun == pytest.approx(res.beta, rel=1e-6, abs=1e-9)
    np.testing.assert_allclose(opt.x, res.strokes, rtol=1e-4, atol=1e-9)


def test_random_statics_deviations_equal_the_covariance_formula():
    """std δ = √diag(K⁻¹ H D Σ D Hᵀ K⁻¹), std N = √diag of the axial forces' covariance, from
    dense matrices, and a combination's mean is its fixed part."""
    model = MODELS["tower"]()
    statics = Statics(model)
    mean, std, N_mean, N_std = random_statics(statics, {"fab": 2.0, model.load_names[0]: 1.0})
    free = statics.free
    K = statics.K.toarray()[np.ix_(free, free)]
    H = statics.H.toarray()
    k = statics.k
    case = model.load_case("fab")
    L = model.lengths
    s2 = 4.0 * (case.length_sigma ** 2 + (model.alpha * L * case.temperature_sigma) ** 2)
    T = np.zeros((model.n_dofs, model.n_rods))
    T[free] = np.linalg.solve(K, H[free] * k)                      # δ per unit e⁰
    cov = T @ np.diag(s2) @ T.T
    np.testing.assert_allclose(std, np.sqrt(np.diag(cov)), rtol=1e-9, atol=1e-18)
    Nmap = k[:, None] * (H.T @ T - np.eye(model.n_rods))          # N per unit e⁰
    np.testing.assert_allclose(N_std, np.sqrt(np.diag(Nmap @ np.diag(s2) @ Nmap.T)), rtol=1e-9)
    np.testing.assert_allclose(mean, statics.displacements(model.load_names[0]), rtol=1e-12)
    np.testing.assert_allclose(N_mean, statics.axial_forces(mean), rtol=1e-12)


def test_random_sets_agree_across_jobs_and_storage():
    model = MODELS["warren"]()
    sets = error_load_sets(model)
    a = build_scenarios(model, [model.coords, model.coords * 1.01], loads=sets, n_jobs=1)
    b = build_scenarios(model, [model.coords, model.coords * 1.01], loads=sets, n_jobs=2,
                        storage="lazy")
    np.testing.assert_array_equal(a.g, b.g)
    np.testing.assert_array_equal(a.twoV, b.twoV)
    X = _placements(a, 3, 20)
    np.testing.assert_allclose(Problem(a, 3).objective()(X), Problem(b, 3).objective()(X),
                               rtol=1e-12)


def direct_monte_carlo(model, spec: dict, links, objective, limits, n: int, seed: int):
    """(β, standard error): n realizations of the random case of ``spec`` drawn here from
    the model's error deviations (e⁰ = |factor| s ∘ z), each a fixed load case of the
    realized length errors beside the set's fixed cases, each corrected by
    ``vgtcore.correct`` with the limits; the ratio of the means and its delta-method error."""
    data = model_to_dict(model)
    rng = np.random.default_rng(seed)
    fixed = {c: f for c, f in spec.items() if not model.load_case(c).random}
    s = sum(abs(f) * error_deviations(model, model.load_case(c))
            for c, f in spec.items() if model.load_case(c).random)
    rods = np.flatnonzero(s > 0)
    z = rng.standard_normal((n, rods.size))
    for i in range(n):
        data["loads"].append({"name": f"r{i}", "length_errors": {
            model.rod_ids[j]: float(s[j] * z[i, k]) for k, j in enumerate(rods)}})
    statics = Statics(model_from_dict(data, source="realized"))
    V, v = np.empty(n), np.empty(n)
    for i in range(n):
        res = correct(statics, {**fixed, f"r{i}": 1.0}, links, objective, limits=limits)
        V[i], v[i] = res.energy_before, res.energy_after
    beta = v.mean() / V.mean()
    return beta, np.std(v - beta * V, ddof=1) / np.sqrt(n) / V.mean()


@pytest.mark.parametrize("objective,spec,links,force", [
    ("energy", {"F1": 0.5, "fab": 2.0}, ["B2", "D3"], 3e3), ("points", {"fab": 1.0}, ["T1"], 40.0),
    ("component", {"fab": 1.0}, ["B2", "D3", "T1"], 2e3)])
def test_the_bounded_monte_carlo_agrees_with_vgtcore_correct_per_realization(objective, spec,
                                                                             links, force):
    """With limits E[v]/E[V] has no closed form: monte_carlo corrects every realization
    within the limits; an independent sample of realizations built here, each a fixed case
    corrected by vgtcore.correct with the limits, agrees within three standard errors, and
    the limits matter (the unbounded closed form is below both)."""
    model = MODELS["warren"]()
    limits = Limits.of(model, max_force=force)
    statics = Statics(model)
    mc = monte_carlo(statics, spec, links, objective, samples=1500, seed=3, limits=limits)
    ref, ref_se = direct_monte_carlo(model, spec, links, objective, limits, 600, seed=8)
    assert mc.bounds == (force,) * len(links) and 0 < mc.standard_error
    assert abs(mc.beta - ref) <= 3 * np.hypot(mc.standard_error, ref_se)
    unbounded = expected_correction(statics, spec, links, objective).beta
    assert ref > unbounded + 3 * ref_se and mc.beta > unbounded + 3 * mc.standard_error
    assert np.all(np.abs(mc.force_mean) <= force * (1 + 1e-9))
    loose = monte_carlo(statics, spec, links, objective, samples=1500, seed=3,
                        limits=Limits.of(model, max_force=1e30))
    free = monte_carlo(statics, spec, links, objective, samples=1500, seed=3)
    assert loose.beta == pytest.approx(free.beta, rel=1e-9) and free.bounds is None


def test_vgt_correct_with_limits_and_a_random_case_reports_the_estimate(capsys):
    """Instead of the refusal: vgtcore's seeded bounded Monte Carlo, with its standard
    error, beside the unbounded closed form."""
    import json

    from vgtcli import main
    from vgtcore import load_model

    from repo import ROOT
    mast = str(ROOT / "studies" / "models" / "mast12.toml")
    args = ["correct", mast, "--case", "fabrication", "--links", "r7,r47", "--samples", "200",
            "--seed", "4", "--max-force", "50"]
    assert main([*args, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["estimate"] == "monte carlo" and out["monte_carlo"]["bounded"]
    model = load_model(mast)
    mc = monte_carlo(Statics(model), {"fabrication": 1.0}, ["r7", "r47"], samples=200, seed=4,
                     limits=Limits.of(model, max_force=50))
    assert (out["beta"], out["standard_error"]) == (mc.beta, mc.standard_error)
    assert out["beta"] > out["beta_unbounded"] and set(out["bounds"].values()) == {50.0}
    assert main(args) == 0
    text = capsys.readouterr().out
    assert "no closed form" in text and f"± {mc.standard_error:.2g}" in text
