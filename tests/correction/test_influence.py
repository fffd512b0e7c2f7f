"""The fast influence form (docs/fast-form.md) against the direct formulas of eqs 19-30."""

import numpy as np
import pytest

from vgtcore import Influence, ModelError, NothingToCorrect, Statics, model_from_dict, model_to_dict
from vgtcore.correction.direct import correct
from vgtexamples.models import tower3d, warren


@pytest.fixture(scope="module", params=["warren", "tower"])
def statics(request):
    model = warren(bays=6, components=True) if request.param == "warren" else tower3d(levels=3)
    return Statics(model)


@pytest.mark.parametrize("objective", ["energy", "points", "component"])
def test_fast_form_matches_direct_formulas_on_random_link_sets(statics, objective):
    model = statics.model
    influence = Influence(statics)
    form = influence.form(objective)
    rng = np.random.default_rng(11)
    for _ in range(12):
        u = int(rng.integers(1, 6))
        S = np.sort(rng.choice(model.n_rods, size=u, replace=False))
        beta = form.beta(S)
        forces = form.forces(S)
        for l, case in enumerate(model.load_names):
            ref = correct(statics, case, [model.rod_ids[i] for i in S], objective)
            # β = 1 − q/2V cancels when the links correct (nearly) everything (u ≥ n_c for the
            # points objective): there the agreement is absolute, ~1e-12, not relative
            assert beta[l] == pytest.approx(ref.beta, rel=1e-10, abs=1e-11)
            assert form.twoV[l] == pytest.approx(2 * ref.energy_before, rel=1e-10)
            np.testing.assert_allclose(forces[l], ref.forces, rtol=1e-9,
                                       atol=1e-9 * np.abs(ref.forces).max())


def test_candidate_subset_indexes_into_candidates(statics):
    model = statics.model
    cand = np.arange(0, model.n_rods, 2)
    full = Influence(statics).energy_form
    sub = Influence(statics, candidates=cand).energy_form
    np.testing.assert_allclose(sub.Phi, full.Phi[np.ix_(cand, cand)], rtol=1e-12, atol=0)
    np.testing.assert_allclose(sub.beta([1, 3]), full.beta(cand[[1, 3]]), rtol=1e-12)


def test_member_flexibility_is_the_elongation_under_unit_pairs(statics):
    """Φ_ij = elongation of rod i under the unit pair of rod j."""
    influence = Influence(statics)
    j = 2
    pair = statics.H[:, [j]].toarray()[:, 0]
    np.testing.assert_allclose(influence.energy_form.Phi[:, j],
                               statics.elongations(statics.solve(pair)), rtol=1e-9,
                               atol=1e-12 * np.abs(influence.energy_form.Phi).max())


def test_dependent_links_are_finite_and_least_squares():
    base = Statics(warren(bays=4))
    data = model_to_dict(base.model)
    data["rods"].append(dict(next(r for r in data["rods"] if r["id"] == "T1"), id="T1twin"))
    statics = Statics(model_from_dict(data))
    form = Influence(statics).energy_form
    i, j = statics.model.rod_indices(["T1", "T1twin"])
    np.testing.assert_allclose(form.beta([i, j]), form.beta([i]), rtol=1e-10)
    assert np.all(np.isfinite(form.forces([i, j])))


def test_a_load_with_nothing_to_correct_is_refused_by_name_not_beta_zero():
    statics = Statics(warren(bays=4))
    n = statics.model.n_dofs
    with pytest.raises(NothingToCorrect, match="load 'none' puts no force on a free DOF"):
        Influence(statics, loads={"none": np.zeros(n), "F": statics.model.load_vector("F1")})
    beta = Influence(statics, loads={"F": statics.model.load_vector("F1")}).energy_form.beta([0, 3])
    assert 0.0 < beta[0] < 1.0


def test_points_form_needs_precision_points():
    data = model_to_dict(warren(bays=4))
    data["precision_points"] = []
    influence = Influence(Statics(model_from_dict(data)))
    with pytest.raises(ModelError, match="precision points"):
        influence.points_form  # noqa: B018 (the property raises)
