"""The band-Cholesky path of the statics (models above SUPERLU_LIMIT free DOFs).

Checked against a dense solve built independently from H diag(EA/L) Hᵀ, for one and for
many right-hand sides (the blocked path), and on mechanisms large enough to take the path.
"""

import numpy as np
import pytest
from trusses import benchmark_module

from vgtcore import SingularStructureError, Statics
from vgtcore.geometry import expanded_rod_vectors
from vgtcore.model import model_from_arrays
from vgtcore.statics import BLOCKED_RHS, SUPERLU_LIMIT

lattice = benchmark_module("lattice")


def _dense_reference(model):
    H = expanded_rod_vectors(model.coords, model.rod_nodes).toarray()
    K = H @ np.diag(model.E * model.A / model.lengths) @ H.T
    free = model.free_dofs
    return K[np.ix_(free, free)], free


@pytest.mark.parametrize("bays, cells", [(30, 1), (6, 3)])
def test_band_path_matches_a_dense_solve(bays, cells):
    model = lattice.mast_model(bays, cells, n_loads=2)
    statics = Statics(model)
    assert statics.method == "band" and model.free_dofs.size > SUPERLU_LIMIT
    K_ff, free = _dense_reference(model)
    for case in model.load_names:
        F = model.load_vector(case)
        ref = np.linalg.solve(K_ff, F[free])
        got = statics.displacements(case)[free]
        assert np.abs(got - ref).max() <= 1e-9 * np.abs(ref).max()  # cond(K_ff) ~ 1e6: both solves carry ~1e-10


def test_many_right_hand_sides_take_the_blocked_path_and_agree():
    model = lattice.mast_model(30, 1)
    statics = Statics(model)
    K_ff, free = _dense_reference(model)
    rng = np.random.default_rng(0)
    B = rng.normal(size=(free.size, 3 * BLOCKED_RHS + 5))
    X = statics.solve_free(B)
    ref = np.linalg.solve(K_ff, B)
    assert np.abs(X - ref).max() <= 1e-9 * np.abs(ref).max()  # cond(K_ff) ~ 1e6: both solves carry ~1e-10
    np.testing.assert_allclose(statics.solve_free(B[:, 7]), X[:, 7], rtol=1e-12, atol=0)


def test_mechanism_on_the_band_path_is_refused_with_its_modes():
    """The mast on rollers (base held in z only) can slide in x, y and turn about z."""
    coords, rods = lattice.mast_arrays(30, 1)
    fixed = np.zeros(coords.shape, dtype=bool)
    fixed[:4, 2] = True
    model = model_from_arrays(coords, rods, E=2.1e11, A=1e-4, fixed=fixed, name="mast-rollers")
    assert model.free_dofs.size > SUPERLU_LIMIT
    with pytest.raises(SingularStructureError, match=r"3 free modes") as err:
        Statics(model).solve(np.zeros(model.n_dofs))
    assert "\n" not in str(err.value)
