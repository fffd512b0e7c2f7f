"""box_qp_values, the placement objective's path to the box QP: the same optimal values as
box_qp and as scipy's BVLS, from any starting working set, whatever the links' scales."""

import numpy as np
import pytest
from scipy.optimize import lsq_linear

from vgtcore.correction.bounded import BoxQPError, box_qp, box_qp_values


def cases(rng, n, u, rank=None, spread=0.0):
    """(R, t, A, b, c) of n least-squares problems ½|R f + t|² (rank ≤ ``rank``), the links'
    columns scaled over 10^±spread, bounds from loose to tight."""
    k = u + 2 if rank is None else rank
    R = rng.standard_normal((n, k, u)) * 10 ** rng.uniform(-spread, spread, (n, 1, u))
    t = rng.standard_normal((n, k))
    A = np.einsum("nki,nkj->nij", R, R)
    b = np.einsum("nki,nk->ni", R, t)
    f = -np.einsum("nij,nj->ni", np.linalg.pinv(A, rcond=1e-12), b)
    c = np.abs(f) * rng.uniform(0.05, 1.5, (n, u))
    c[rng.random((n, u)) < 0.15] = np.inf
    return R, t, A, b, c


def batch_last(A, b, c):
    return (np.ascontiguousarray(A.transpose(1, 2, 0)), np.ascontiguousarray(b.T),
            np.ascontiguousarray(c.T))


@pytest.mark.parametrize("u,rank,spread", [(1, None, 0), (3, None, 0), (6, None, 2.5),
                                           (8, 2, 0), (12, 2, 1.0), (16, 5, 0)])
def test_values_equal_box_qp_and_bvls_from_any_start(u, rank, spread):
    rng = np.random.default_rng(u)
    R, t, A, b, c = cases(rng, 400, u, rank, spread)
    ref = box_qp(A, b, c).value
    for start in (None, rng.integers(-1, 2, (u, 400)).astype(np.int8),
                  (-np.sign(b.T)).astype(np.int8)):
        value = box_qp_values(*batch_last(A, b, c), start)
        scale = np.maximum(np.abs(ref), 0.5 * np.sum(t * t, axis=1))     # q* vs ½|t|²
        assert np.all(np.abs(value - ref) <= 1e-9 * scale)
    for i in range(0, 400, 40):                                       # BVLS, independently
        x = lsq_linear(R[i], -t[i], bounds=(-c[i], c[i]), method="bvls", tol=1e-15).x
        q = 0.5 * np.sum((R[i] @ x + t[i]) ** 2) - 0.5 * t[i] @ t[i]
        assert value[i] == pytest.approx(q, rel=1e-8, abs=1e-10 * abs(t[i] @ t[i]))


def test_a_weak_link_is_a_link_not_round_off():
    """A link whose column is 1e-7 of the others (its A_jj 1e-14 of theirs) still binds at
    its bound: the values are solved Jacobi-scaled, and agree with box_qp's exact answer."""
    rng = np.random.default_rng(9)
    R, t, A, b, c = cases(rng, 50, 4, rank=3)
    R[:, :, 3] *= 1e-7
    A = np.einsum("nki,nkj->nij", R, R)
    b = np.einsum("nki,nk->ni", R, t)
    c[:, 3] = 1e7 * np.abs(c[:, :3]).mean(axis=1)
    np.testing.assert_allclose(box_qp_values(*batch_last(A, b, c)), box_qp(A, b, c).value,
                               rtol=1e-9)


def test_bad_inputs_raise_one_line():
    A = np.eye(2)[:, :, None]
    with pytest.raises(BoxQPError, match="must be \\(u, u, n\\)"):
        box_qp_values(A, np.zeros((3, 1)), 1.0)
    with pytest.raises(BoxQPError, match="bound must be"):
        box_qp_values(A, np.zeros((2, 1)), -1.0)
    with pytest.raises(BoxQPError, match="not symmetric"):
        box_qp_values(np.array([[1.0, 1.0], [0.0, 1.0]])[:, :, None], np.zeros((2, 1)), 1.0)
    with pytest.raises(BoxQPError, match="NaN or infinite"):
        box_qp_values(A, np.full((2, 1), np.nan), 1.0)
