"""Mobility, velocities and accelerations of a VGT from its geometric matrix (eqs 31-37).

The geometric matrix ``G = Σ h_i h_iᵀ`` (eq 32) has the same null space as the stiffness
matrix: its dimension over the free DOFs is the number of rigid-body (mechanism) modes.
Velocities solve ``h_iᵀ ẋ = l̇_i`` for every rod (eq 35 with the actuator rates fed in as
kinematic constraints between the two ends of each actuator): ``l̇_i = 0`` for rods and
springs, the given rate for actuators. Differentiating ``h_iᵀ ẋ = l̇_i`` once more gives the
accelerations (eq 36, ``G ẍ = −Ġ ẋ``, with ``Ġ`` of eq 37 written per rod)::

    h_iᵀ ẍ = l̈_i − (|ṙ_i|² − l̇_i²) / l_i ,    ṙ_i = ẋ_b − ẋ_a .

**Actuators that are not given a rate are locked** (``l̇ = 0``, ``l̈ = 0``), which is what the
direct position problem does with an actuator it is not told to move. Both systems are
``b`` equations in the free DOFs, solved in the least-squares sense through one sparse
factorization of ``G_ff = H_f H_fᵀ``; an input set that leaves a free mode (``G_ff``
singular, *redundant*: more modes than inputs) or that cannot be met (a nonzero residual,
*over-constrained*: an actuator braced by rigid rods) is refused with a
:class:`~vgtcore.errors.KinematicsError` that says which.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from .errors import KinematicsError
from .geometry import expanded_rod_vectors, rod_vectors
from .linalg import factorize
from .statics import DENSE_MODE_LIMIT, free_modes

#: relative residual above which a kinematic input set is over-constrained (inconsistent)
CONSISTENCY_TOL = 1e-7


@dataclass(frozen=True)
class Mobility:
    """Mechanism modes of a model over its free DOFs (null space of ``G``, eq 32).

    ``actuators_free``: modes with the actuator rods removed (the Grübler degrees of
    freedom the actuators must drive); ``actuators_locked``: modes with every rod present
    (0 when the locked VGT is rigid); ``n_actuators``; ``message`` says which case it is.
    """

    actuators_free: int
    actuators_locked: int
    n_actuators: int
    message: str

    @property
    def rigid_when_locked(self) -> bool:
        return self.actuators_locked == 0


@dataclass(frozen=True)
class KinematicsResult:
    """Nodal velocities and accelerations (n_nodes, dim), with the rod rates they meet.

    ``rates`` / ``accels`` are ``l̇_i`` / ``l̈_i`` per rod (zero for rods, springs and
    actuators that were not given a value).
    """

    velocities: np.ndarray
    accelerations: np.ndarray
    rates: np.ndarray
    accels: np.ndarray


def count_modes(G_ff: sp.spmatrix) -> int:
    """Dimension of the null space of a PSD matrix such as ``G_ff`` (dense eigen-analysis)."""
    n = G_ff.shape[0]
    if n == 0:
        return 0
    if n > DENSE_MODE_LIMIT:
        raise KinematicsError(f"{n} free DOFs are too many to count the free modes "
                              f"(limit {DENSE_MODE_LIMIT})")
    A = G_ff.toarray() if sp.issparse(G_ff) else np.asarray(G_ff, dtype=float)
    if not np.any(A):
        return n
    return free_modes(A).shape[1]


def free_gram(model, rods: np.ndarray, coords=None) -> sp.csc_matrix:
    """``G_ff`` (eq 32) over the free DOFs of ``model`` for the rod subset ``rods``."""
    coords = model.coords if coords is None else coords
    H = expanded_rod_vectors(coords, model.rod_nodes[rods]).tocsr()[model.free_dofs]
    return (H @ H.T).tocsc()


def mobility(model) -> Mobility:
    """Mechanism modes with the actuators removed and with them locked (eq 32, eq 34).

    Counted from the null space of ``G_ff`` (dense eigen-analysis, up to
    ``statics.DENSE_MODE_LIMIT`` free DOFs; larger models raise KinematicsError).
    """
    try:
        actuators = model.rods_of_kind("actuator")
        others = model.rods_of_kind("rod", "spring")
        n_free = model.free_dofs.size
        g_free = count_modes(free_gram(model, others)) if others.size else n_free
        g_locked = count_modes(free_gram(model, np.arange(model.n_rods)))
    except KinematicsError as exc:
        raise KinematicsError(f"{model.source}: mobility: {exc}") from None
    u = actuators.size
    if g_locked == 0:
        message = (f"rigid with the {u} actuators locked; {g_free} mode(s) "
                   f"without them (the actuators drive {g_free} DOF)")
    else:
        message = (f"a mechanism even with the {u} actuators locked: {g_locked} free "
                   f"mode(s) ({g_free} without the actuators)")
    return Mobility(g_free, g_locked, u, message)


class _RateSystem:
    """The factorized system ``h_iᵀ ẋ = rhs_i`` (all rods) over the free DOFs."""

    def __init__(self, model):
        self.model = model
        self.free = model.free_dofs
        self.H_f = expanded_rod_vectors(model.coords, model.rod_nodes).tocsr()[self.free]
        G_ff = (self.H_f @ self.H_f.T).tocsc()
        self.lu = factorize(G_ff, spd=True)
        if self.lu is None:
            g = count_modes(G_ff) if G_ff.shape[0] <= DENSE_MODE_LIMIT else "some"
            raise KinematicsError(
                f"{model.source}: redundant input set: with every actuator given a rate (or "
                f"locked) the model still has {g} free mode(s); G (eq 32) is singular")

    def solve(self, rhs: np.ndarray, what: str) -> np.ndarray:
        """Full-length solution of ``H_fᵀ x_f = rhs``; refuses an inconsistent ``rhs``."""
        x = np.zeros(self.model.n_dofs)
        if self.free.size:
            x[self.free] = self.lu.solve(self.H_f @ rhs)
        residual = self.H_f.T @ x[self.free] - rhs
        scale = max(float(np.abs(rhs).max(initial=0.0)), 1e-300)
        worst = int(np.argmax(np.abs(residual))) if residual.size else 0
        if residual.size and abs(residual[worst]) > CONSISTENCY_TOL * scale:
            raise KinematicsError(
                f"{self.model.source}: over-constrained input set: the {what} cannot be met "
                f"(rod {self.model.rod_ids[worst]!r} is off by {abs(residual[worst]):.3g}; "
                f"an actuator is braced by rigid rods)")
        return x


def _rod_values(model, values: dict | None, what: str) -> np.ndarray:
    """Per-rod array of actuator ``values`` (zero elsewhere); only actuators accept one."""
    out = np.zeros(model.n_rods)
    for rid, v in (values or {}).items():
        i = model.rod_index(rid)
        if model.kind[i] != "actuator":
            raise KinematicsError(f"{model.source}: rod {rid!r} is of kind {model.kind[i]!r}, "
                                  f"not an actuator: it cannot be given a {what}")
        v = float(v)
        if not np.isfinite(v):
            raise KinematicsError(f"{model.source}: actuator {rid!r}: {what} must be finite")
        out[i] = v
    return out


def _accel_rhs(model, xdot: np.ndarray, ldd: np.ndarray) -> np.ndarray:
    """``l̈_i − (|ṙ_i|² − l̇_i²) / l_i`` per rod, with ``l̇_i = c_i·ṙ_i`` from ``ẋ`` (eq 36-37)."""
    V = np.asarray(xdot, dtype=float).reshape(model.n_nodes, model.dim)
    _, l, c = rod_vectors(model.coords, model.rod_nodes)
    rdot = V[model.rod_nodes[:, 1]] - V[model.rod_nodes[:, 0]]
    ldot = np.einsum("ij,ij->i", c, rdot)
    return ldd - (np.einsum("ij,ij->i", rdot, rdot) - ldot ** 2) / l


def solve_kinematics(model, rates: dict, accels: dict | None = None) -> KinematicsResult:
    """Velocities (eq 35) and accelerations (eq 36) for actuator rates ``l̇`` and ``l̈``.

    ``rates`` / ``accels`` map actuator ids to m/s and m/s²; actuators not given are locked.
    Raises KinematicsError for a redundant or over-constrained input set, or rates so large
    that the motion overflows.
    """
    ldot = _rod_values(model, rates, "rate")
    ldd = _rod_values(model, accels, "acceleration")
    system = _RateSystem(model)
    xdot = system.solve(ldot, "actuator rates")
    xdd = system.solve(_accel_rhs(model, xdot, ldd), "actuator accelerations")
    if not (np.isfinite(xdot).all() and np.isfinite(xdd).all()):
        raise KinematicsError(f"{model.source}: the velocities or accelerations overflow "
                              f"double precision: the actuator rates are too large")
    shape = (model.n_nodes, model.dim)
    return KinematicsResult(xdot.reshape(shape), xdd.reshape(shape), ldot, ldd)


def velocities(model, rates: dict) -> np.ndarray:
    """Nodal velocities ``ẋ`` (length N, zero at supports) for actuator rates (eq 35)."""
    return _RateSystem(model).solve(_rod_values(model, rates, "rate"), "actuator rates")


def accelerations(model, xdot, accels: dict | None = None) -> np.ndarray:
    """Nodal accelerations ``ẍ`` (length N) given velocities ``ẋ`` and actuator ``l̈`` (eq 36)."""
    rhs = _accel_rhs(model, xdot, _rod_values(model, accels, "acceleration"))
    return _RateSystem(model).solve(rhs, "actuator accelerations")
