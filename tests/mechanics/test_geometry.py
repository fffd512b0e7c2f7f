"""Rod geometry (eqs 31-32, 42-44, 57-58) against dense constructions and finite differences."""

import numpy as np
import pytest
import scipy.sparse as sp

from vgtcore import model_from_dict
from vgtcore.geometry import (
    expanded_rod_vectors,
    geometric_matrix,
    rod_dofs,
    rod_lengths,
    rod_vectors,
    stiffness_matrix,
    weighted_gram,
    weighted_t,
)


def random_truss(dim, n=7, b=15, seed=0):
    """Random coordinates and b distinct rods (random end order) on n nodes."""
    rng = np.random.default_rng(seed + 10 * dim)
    coords = rng.uniform(-3.0, 3.0, (n, dim))
    pairs = np.array([(i, j) for i in range(n) for j in range(i + 1, n)])
    rods = pairs[rng.choice(len(pairs), b, replace=False)]
    flip = rng.random(b) < 0.5
    rods[flip] = rods[flip, ::-1]
    return coords, rods


def lengths_by_hand(coords, rods):
    return np.array([np.linalg.norm(coords[b] - coords[a]) for a, b in rods])


def h_by_hand(coords, rods):
    """Dense H (N, b): column i holds -c at node a's DOFs and +c at node b's (eq 42)."""
    n, dim = coords.shape
    H = np.zeros((n * dim, len(rods)))
    for i, (a, b) in enumerate(rods):
        c = (coords[b] - coords[a]) / np.linalg.norm(coords[b] - coords[a])
        H[a * dim:(a + 1) * dim, i] = -c
        H[b * dim:(b + 1) * dim, i] = c
    return H


def t_by_hand(rods, n, dim, w):
    """Σ w_i t̄_i with t̄_i the matrix of eq 58 placed at rod i's DOFs, entry by entry."""
    T = np.zeros((n * dim, n * dim))
    for (a, b), wi in zip(rods, w):
        for d in range(dim):
            p, q = a * dim + d, b * dim + d
            T[p, p] += wi
            T[q, q] += wi
            T[p, q] -= wi
            T[q, p] -= wi
    return T


DIMS = pytest.mark.parametrize("dim", [2, 3])


@DIMS
def test_rod_vectors_and_dofs(dim):
    coords, rods = random_truss(dim)
    r, l, c = rod_vectors(coords, rods)
    np.testing.assert_allclose(r, coords[rods[:, 1]] - coords[rods[:, 0]], rtol=0, atol=0)
    np.testing.assert_allclose(l, lengths_by_hand(coords, rods), rtol=1e-15)
    np.testing.assert_allclose(np.linalg.norm(c, axis=1), 1.0, rtol=1e-15)
    r2, l2 = rod_lengths(coords, rods)
    np.testing.assert_array_equal(r2, r)
    np.testing.assert_array_equal(l2, l)
    dofs = rod_dofs(rods, dim)
    expected = [[a * dim + d for d in range(dim)] + [b * dim + d for d in range(dim)]
                for a, b in rods]
    np.testing.assert_array_equal(dofs, expected)


@DIMS
def test_expanded_rod_vectors_eq_42_and_44(dim):
    coords, rods = random_truss(dim)
    x = coords.ravel()
    H = expanded_rod_vectors(coords, rods)
    assert sp.issparse(H) and H.shape == (x.size, len(rods)) and H.nnz == 2 * dim * len(rods)
    np.testing.assert_allclose(H.toarray(), h_by_hand(coords, rods), rtol=1e-14, atol=1e-15)
    # eq 44: h_iᵀ x = l_i
    np.testing.assert_allclose(H.T @ x, lengths_by_hand(coords, rods), rtol=1e-13)
    scale = np.linspace(0.5, 3.0, len(rods))
    np.testing.assert_allclose(expanded_rod_vectors(coords, rods, scale).toarray(),
                               H.toarray() * scale, rtol=1e-15)


@DIMS
def test_single_rod_gram_eq_43(dim):
    """ḡ_i = h_i h_iᵀ (eq 44) and ḡ_i x = l_i h_i (eq 43), one rod at a time."""
    coords, rods = random_truss(dim)
    x = coords.ravel()
    Hd = h_by_hand(coords, rods)
    l = lengths_by_hand(coords, rods)
    for i in range(len(rods)):
        onehot = np.zeros(len(rods))
        onehot[i] = 1.0
        g = weighted_gram(coords, rods, onehot).toarray()
        np.testing.assert_allclose(g, np.outer(Hd[:, i], Hd[:, i]), rtol=1e-14, atol=1e-15)
        np.testing.assert_allclose(g @ x, l[i] * Hd[:, i], rtol=1e-12, atol=1e-13 * l[i])
        # eq 47: xᵀ ḡ_i x = l_i²
        np.testing.assert_allclose(x @ g @ x, l[i] ** 2, rtol=1e-12)


@DIMS
def test_weighted_gram_is_H_diag_w_Ht(dim):
    coords, rods = random_truss(dim, n=9, b=24)
    w = np.random.default_rng(1).uniform(0.1, 10.0, len(rods))
    Hd = h_by_hand(coords, rods)
    expected = np.zeros((Hd.shape[0],) * 2)
    for i in range(len(rods)):                      # column by column
        expected += w[i] * np.outer(Hd[:, i], Hd[:, i])
    M = weighted_gram(coords, rods, w)
    assert sp.issparse(M)
    np.testing.assert_allclose(M.toarray(), expected, rtol=1e-13, atol=1e-13 * w.max())
    np.testing.assert_allclose(geometric_matrix(coords, rods).toarray(), Hd @ Hd.T,
                               rtol=1e-13, atol=1e-14)
    # a scalar weight broadcasts to every rod
    np.testing.assert_allclose(weighted_gram(coords, rods, 2.5).toarray(), 2.5 * Hd @ Hd.T,
                               rtol=1e-13, atol=1e-13)


@DIMS
def test_rigid_motions_are_in_the_null_space_of_G(dim):
    """eq 34: G δ_r = 0 for every (infinitesimal) rigid-body motion δ_r."""
    coords, rods = random_truss(dim)
    G = geometric_matrix(coords, rods)
    rng = np.random.default_rng(5)
    shift = rng.normal(size=dim)
    W = rng.normal(size=(dim, dim))
    W = W - W.T                                       # skew: infinitesimal rotation
    delta = (shift + coords @ W.T).ravel()
    assert np.linalg.norm(G @ delta) < 1e-13 * np.linalg.norm(delta)


def test_weighted_t_matches_eq_58_literally():
    t2 = np.array([[1, 0, -1, 0], [0, 1, 0, -1], [-1, 0, 1, 0], [0, -1, 0, 1]], float)
    t3 = np.array([[1, 0, 0, -1, 0, 0], [0, 1, 0, 0, -1, 0], [0, 0, 1, 0, 0, -1],
                   [-1, 0, 0, 1, 0, 0], [0, -1, 0, 0, 1, 0], [0, 0, -1, 0, 0, 1]], float)
    for dim, t in ((2, t2), (3, t3)):
        for rod in ([0, 1], [1, 0]):
            np.testing.assert_array_equal(weighted_t(np.array([rod]), 2, dim, 1.0).toarray(), t)


@DIMS
def test_weighted_t_expanded_by_hand(dim):
    rods = np.array([[0, 3], [2, 1], [3, 2], [4, 0], [1, 4]])
    w = np.array([1.0, 2.0, 0.5, 3.0, 7.0])
    T = weighted_t(rods, 5, dim, w)
    assert sp.issparse(T) and T.shape == (5 * dim, 5 * dim)
    np.testing.assert_array_equal(T.toarray(), t_by_hand(rods, 5, dim, w))


@DIMS
def test_length_hessian_eq_57_by_finite_differences(dim):
    """∂l_i/∂x = h_i (eqs 43, 53) and ∂²l_i/∂x² = l_i⁻¹ (t̄_i − ḡ_i) (eq 57)."""
    coords, rods = random_truss(dim, n=5, b=7, seed=3)
    x0 = coords.ravel()
    N, b = x0.size, len(rods)
    ell = lambda x: lengths_by_hand(x.reshape(coords.shape), rods)  # noqa: E731
    l0 = ell(x0)
    h = 1e-4
    E = np.eye(N) * h
    grad = np.array([(ell(x0 + E[p]) - ell(x0 - E[p])) / (2 * h) for p in range(N)])  # (N, b)
    hess = np.empty((N, N, b))
    for p in range(N):
        for q in range(p, N):
            pp, pm = ell(x0 + E[p] + E[q]), ell(x0 + E[p] - E[q])
            mp, mm = ell(x0 - E[p] + E[q]), ell(x0 - E[p] - E[q])
            hess[p, q] = hess[q, p] = (pp - pm - mp + mm) / (4 * h * h)
    H = expanded_rod_vectors(coords, rods).toarray()
    np.testing.assert_allclose(grad, H, atol=1e-7)
    for i in range(b):
        onehot = np.eye(b)[i]
        t = weighted_t(rods, len(coords), dim, onehot).toarray()
        g = weighted_gram(coords, rods, onehot).toarray()
        np.testing.assert_allclose(hess[:, :, i], (t - g) / l0[i], atol=2e-6 / l0[i])


@DIMS
def test_stiffness_matrix_of_a_model(dim):
    coords, rods = random_truss(dim)
    rng = np.random.default_rng(2)
    E, A = rng.uniform(1e9, 2e11, len(rods)), rng.uniform(1e-4, 1e-3, len(rods))
    data = {"dim": dim, "nodes": {f"n{k}": p.tolist() for k, p in enumerate(coords)},
            "rods": [{"id": f"r{i}", "nodes": [f"n{a}", f"n{b}"], "E": E[i], "A": A[i]}
                     for i, (a, b) in enumerate(rods)]}
    K = stiffness_matrix(model_from_dict(data))
    Hd = h_by_hand(coords, rods)
    k = E * A / lengths_by_hand(coords, rods)
    np.testing.assert_allclose(K.toarray(), Hd @ np.diag(k) @ Hd.T, rtol=1e-12,
                               atol=1e-13 * k.max())
    assert abs(K - K.T).max() <= 1e-15 * k.max()
