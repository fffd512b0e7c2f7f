"""Mobility, velocities and accelerations (eqs 31-37) against finite differences of the direct
position solution, in 2D and 3D, on the small mechanisms of vgtexamples.models."""

import numpy as np
import pytest

from vgtcore import KinematicsError, load_model, model_from_dict, model_to_dict
from vgtcore.kinematics import accelerations, mobility, solve_kinematics, velocities
from vgtcore.position import solve_direct
from vgtexamples.models import fourbar, platform

from repo import MODELS


def fd_motion(model, rates, accels, h=1e-3):
    """Central differences of direct solutions along l(t) = l0 + l̇ t + ½ l̈ t², with one
    Richardson extrapolation (steps h and h/2) so that truncation is O(h⁴)."""
    L0 = {r: model.lengths[model.rod_index(r)] for r in rates}

    def x(t):
        return solve_direct(model, {r: L0[r] + rates[r] * t + 0.5 * accels.get(r, 0.0) * t ** 2
                                    for r in rates}, tol=1e-14).x

    x0 = x(0.0)
    xs = {k: (x(-k), x(k)) for k in (h, h / 2)}
    v = {k: (xs[k][1] - xs[k][0]) / (2 * k) for k in xs}
    a = {k: (xs[k][1] - 2 * x0 + xs[k][0]) / k ** 2 for k in xs}
    return (4 * v[h / 2] - v[h]) / 3, (4 * a[h / 2] - a[h]) / 3


def rel_err(a, b):
    return np.linalg.norm(a - b) / np.linalg.norm(b)


@pytest.mark.parametrize("build, rates, accels", [
    (fourbar, {"act": 0.3}, {"act": -0.7}),
    (lambda: load_model(f"{MODELS}/fig7.toml"), {"a1": 0.2, "a2": -0.1, "a3": 0.15},
     {"a1": 0.5, "a3": -0.4}),
    (platform, {"a0": 0.1, "a1": -0.2, "a2": 0.05}, {"a0": 0.3, "a2": 0.2}),
])
def test_velocities_and_accelerations_match_finite_differences(build, rates, accels):
    model = build()
    res = solve_kinematics(model, rates, accels)
    v_fd, a_fd = fd_motion(model, rates, accels)
    assert rel_err(res.velocities, v_fd) < 1e-6
    assert rel_err(res.accelerations, a_fd) < 1e-6
    # the same from the two single-purpose functions, and eq 35 holds rod by rod
    xdot = velocities(model, rates)
    np.testing.assert_allclose(xdot.reshape(res.velocities.shape), res.velocities, atol=1e-14)
    np.testing.assert_allclose(accelerations(model, xdot, accels).reshape(model.coords.shape),
                               res.accelerations, atol=1e-12)
    assert np.all(res.velocities[model.fixed] == 0) and np.all(res.accelerations[model.fixed] == 0)


def test_unspecified_actuators_are_locked():
    model = load_model(f"{MODELS}/fig7.toml")
    res = solve_kinematics(model, {"a2": 0.1})
    V = res.velocities
    r = model.rod_nodes
    c = (model.coords[r[:, 1]] - model.coords[r[:, 0]]) / model.lengths[:, None]
    ldot = np.einsum("ij,ij->i", c, V[r[:, 1]] - V[r[:, 0]])
    expected = np.where(np.array(model.rod_ids) == "a2", 0.1, 0.0)
    np.testing.assert_allclose(ldot, expected, atol=1e-12)


def test_mobility_counts():
    m = mobility(fourbar())
    assert (m.actuators_free, m.actuators_locked, m.rigid_when_locked) == (1, 0, True)
    fig7 = mobility(load_model(f"{MODELS}/fig7.toml"))
    assert (fig7.actuators_free, fig7.actuators_locked) == (3, 0)     # Grübler: 16 - 13
    p = mobility(platform(drop_actuator=True))
    assert (p.actuators_free, p.actuators_locked) == (3, 1)
    assert "mechanism" in p.message and "rigid" in m.message


def test_redundant_input_set_is_refused():
    with pytest.raises(KinematicsError, match="redundant"):
        velocities(platform(drop_actuator=True), {"a0": 0.1})


def test_over_constrained_input_set_is_refused():
    braced = fourbar(extra_rods=[{"id": "act2", "nodes": ["A", "C"], "kind": "actuator"}])
    with pytest.raises(KinematicsError, match="over-constrained"):
        velocities(braced, {"act": 0.1, "act2": 0.2})
    # a braced actuator held at rate 0 is consistent: the linkage cannot move at all
    assert np.allclose(velocities(braced, {"act2": 0.0}), 0.0)


def test_rates_only_for_actuators():
    with pytest.raises(KinematicsError, match="not an actuator"):
        velocities(fourbar(), {"AB": 0.1})


def test_kinematics_does_not_depend_on_stiffness():
    """Eq 32: G uses unit stiffness, so E, A and s do not change the motion."""
    d = model_to_dict(fourbar())
    for rod in d["rods"]:
        rod["E"] *= 7.0
        rod["stiffness"] = 3.0
    a = solve_kinematics(fourbar(), {"act": 0.2}, {"act": 0.1})
    b = solve_kinematics(model_from_dict(d), {"act": 0.2}, {"act": 0.1})
    np.testing.assert_allclose(a.accelerations, b.accelerations, rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("sparse", [False, True])
def test_factorize_solves_and_refuses_singular_or_indefinite(sparse):
    """Dense (LAPACK) and sparse (SuperLU) factors: solutions against numpy, ``None`` for a
    singular matrix, and with ``spd=True`` also for an indefinite one."""
    from scipy import sparse as sps

    from vgtcore.linalg import factorize

    rng = np.random.default_rng(0)
    Q = np.linalg.qr(rng.standard_normal((8, 8)))[0]
    spd = Q @ np.diag(np.linspace(1.0, 5.0, 8)) @ Q.T
    indefinite = Q @ np.diag(np.linspace(-1.0, 5.0, 8)) @ Q.T
    singular = Q @ np.diag([0.0, *np.linspace(1.0, 5.0, 7)]) @ Q.T
    wrap = sps.csc_matrix if sparse else np.array
    b = rng.standard_normal(8)
    for A, is_spd in ((spd, True), (indefinite, False)):
        for flag in (True, False):
            f = factorize(wrap(A), spd=flag)
            if flag and not is_spd:
                assert f is None
            else:
                np.testing.assert_allclose(f.solve(b), np.linalg.solve(A, b), atol=1e-12)
    assert factorize(wrap(singular), spd=True) is None and factorize(wrap(singular)) is None
