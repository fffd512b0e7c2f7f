"""The band-Cholesky paths of the statics: in a computed band order (models above
ORDER_LIMIT unknowns) and in the nodes' own order (smaller models numbered as a narrow band).

Checked against a dense solve built independently from H diag(EA/L) Hᵀ, for one and for
many right-hand sides (the blocked path), with rollers (partly supported nodes), and on
mechanisms large enough to take the path.
"""

import numpy as np
import pytest

from vgtcore import SingularStructureError, Statics
from vgtcore import statics as statics_module
from vgtcore.geometry import expanded_rod_vectors
from vgtcore.linalg import BLOCKED_RHS
from vgtcore.model import model_from_arrays
from vgtcore.statics import ORDER_LIMIT
from vgtexamples.models import mast_arrays, mast_model, mast_supports_and_loads


def _dense_reference(model):
    H = expanded_rod_vectors(model.coords, model.rod_nodes).toarray()
    K = H @ np.diag(model.E * model.A / model.lengths) @ H.T
    free = model.free_dofs
    return K[np.ix_(free, free)], free


@pytest.mark.parametrize("bays, cells", [(30, 1), (6, 3)])
def test_band_path_matches_a_dense_solve(bays, cells):
    model = mast_model(bays, cells, n_loads=2)
    statics = Statics(model)
    assert statics.method == "band" and model.free_dofs.size > ORDER_LIMIT
    K_ff, free = _dense_reference(model)
    for case in model.load_names:
        F = model.load_vector(case)
        ref = np.linalg.solve(K_ff, F[free])
        got = statics.displacements(case)[free]
        # cond(K_ff) ~ 1e6: both solves carry ~1e-10
        assert np.abs(got - ref).max() <= 1e-9 * np.abs(ref).max()


def test_many_right_hand_sides_take_the_blocked_path_and_agree():
    model = mast_model(30, 1)
    statics = Statics(model)
    K_ff, free = _dense_reference(model)
    rng = np.random.default_rng(0)
    B = rng.normal(size=(free.size, 3 * BLOCKED_RHS + 5))
    X = statics.solve_free(B)
    ref = np.linalg.solve(K_ff, B)
    # cond(K_ff) ~ 1e6: both solves carry ~1e-10
    assert np.abs(X - ref).max() <= 1e-9 * np.abs(ref).max()
    np.testing.assert_allclose(statics.solve_free(B[:, 7]), X[:, 7], rtol=1e-12, atol=0)


def test_rollers_on_the_band_path_match_a_dense_solve():
    """Base nodes on rollers in x and z plus one pinned: partly supported nodes are unknowns
    whose held directions solve to zero, for one and for many right-hand sides."""
    coords, rods = mast_arrays(30, 1)
    fixed = np.zeros(coords.shape, dtype=bool)
    fixed[:4, [0, 2]] = True
    fixed[0] = True
    fixed[7, 1] = True                                   # a held direction above the base
    model = model_from_arrays(coords, rods, E=2.1e11, A=1e-4, fixed=fixed, name="mast-rollers")
    statics = Statics(model)
    assert statics.method == "band"
    K_ff, free = _dense_reference(model)
    rng = np.random.default_rng(1)
    for k in (1, 2 * BLOCKED_RHS):
        F = rng.normal(size=(model.n_dofs, k))
        ref = np.linalg.solve(K_ff, F[free])
        got = statics.solve(F)
        assert np.abs(got[free] - ref).max() <= 1e-9 * np.abs(ref).max()
        assert np.all(got[np.flatnonzero(fixed.ravel())] == 0.0)


@pytest.mark.parametrize("rollers", [False, True])
def test_small_mast_takes_the_band_in_its_own_order(rollers, monkeypatch):
    """A mast numbered level by level below ORDER_LIMIT: the band in the nodes' own order
    (nothing to reorder, and with rollers held unknowns among them), against the dense
    reference and against the band in a computed order."""
    coords, rods = mast_arrays(8, 1)
    fixed, _ = mast_supports_and_loads(coords, 1)
    if rollers:
        fixed[0, :2] = False                                 # a base node on a z roller
        fixed[5, 0] = True                                   # a held direction above the base
    model = model_from_arrays(coords, rods, E=2.1e11, A=1e-4, fixed=fixed)
    assert model.free_dofs.size <= ORDER_LIMIT
    statics = Statics(model)
    assert statics.method == "band"
    K_ff, free = _dense_reference(model)
    F = np.random.default_rng(2).normal(size=(model.n_dofs, 3))
    ref = np.linalg.solve(K_ff, F[free])
    got = statics.solve(F)
    assert np.abs(got[free] - ref).max() <= 1e-9 * np.abs(ref).max()
    assert np.all(got[np.flatnonzero(fixed.ravel())] == 0.0)
    monkeypatch.setattr(statics_module, "ORDER_LIMIT", 0)
    np.testing.assert_allclose(Statics(model).solve(F), got, rtol=0, atol=1e-12 * np.abs(got).max())


@pytest.mark.parametrize("bays", [30, 8])
def test_mechanism_on_the_band_path_is_refused_with_its_modes(bays):
    """The mast on rollers (base held in z only) can slide in x, y and turn about z: on the
    band in a computed order (30 bays) and in the nodes' own order (8 bays)."""
    coords, rods = mast_arrays(bays, 1)
    fixed = np.zeros(coords.shape, dtype=bool)
    fixed[:4, 2] = True
    model = model_from_arrays(coords, rods, E=2.1e11, A=1e-4, fixed=fixed, name="mast-rollers")
    assert (model.free_dofs.size > ORDER_LIMIT) == (bays == 30)
    with pytest.raises(SingularStructureError, match=r"^mast-rollers: .* 3 free modes") as err:
        Statics(model).solve(np.zeros(model.n_dofs))
    assert "\n" not in str(err.value)
