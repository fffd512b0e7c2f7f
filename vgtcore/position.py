"""Direct and inverse position problems of a VGT (eqs 38-79), solved by Newton's method.

**Direct problem** (eqs 40-59). Given lengths for some actuators, find the configuration in
which every rod has its length ``L_i``: the given one for the set actuators, the current
length for every other rod (rigid rods, springs, actuators not set). Newton (eqs 50-51) on
``φ = ½ Σ (l_i − L_i)²`` (eq 40), gradient ``Σ δL_i h_i`` (eq 53) and Hessian
``Σ l_i⁻¹ (L_i ḡ_i + δL_i t̄_i)`` (eq 59), supports eliminated, started from the model's
current geometry (so it finds the assembly branch nearest to it). Converged when
``max |l_i − L_i| ≤ tol · ℓ`` (ℓ: mean rod length; never below the round-off of lengths
computed from the coordinates, :data:`ROUND_OFF` · max |x|); this implies the paper's criterion for
the direct problem, ``|φ_k − φ_{k−1}| < ε3`` (eq 79).

*Safeguarded step.* The paper takes α = 1 in eq 51 and solves eq 50 with the Hessian of
eq 59. We do too near the solution, and safeguard the step away from it. Eq 59 is
``G + Σ (δL_i / l_i)(t̄_i − ḡ_i)`` with ``G = Σ ḡ_i`` (eq 32): far from the solution the
second term (of either sign) makes it indefinite, and its steps wander off, sometimes to
another assembly branch. So the step is taken with eq 59 only when ``max |δL_i| / l_i ≤``
:data:`NEWTON_RANGE` and its Cholesky factorization over the free DOFs succeeds (positive
definite); otherwise with ``G`` (Gauss–Newton: the least-squares solution of the linearized
lengths ``h_iᵀ δ = −δL_i``, a descent direction of φ; ``G_ff`` is positive definite when the
model with its lengths set is rigid). Both matrices agree as ``δL → 0``, and the last steps
are eq-59 Newton steps: convergence stays quadratic. A step longer (max-norm) than
:data:`STEP_CAP` times the model's extent is shortened to that length (α < 1 only then: a
linearized rotation that overshoots by more than half the model). ``history["safeguarded"]``
marks the Gauss–Newton steps. Measured on the 30-step sweep of vgt4_reduced: 120 Newton
steps and no sub-step retry, against 281 steps (393 evaluations with retries) with plain
eq-59 Newton.

**Inverse problem** (eqs 60-79). Prescribe the coordinates of some nodes (targets); the
actuators and springs become springs of stiffness ``s_i`` (``model.stiffness``) and nominal
length ``D_i`` = their current length; the rigid rods (kind "rod") keep ``l_i = L_i`` as
constraints with multipliers ``λ_i`` (eq 39, 60). The target nodes are moved to their
targets at once and eliminated like supports. Newton (eq 78) on the bordered symmetric
system ``B`` of eq 74 with the Hessian of eq 77, factorized by LU. Stiffnesses are scaled
by ``σ = max s_i`` inside so that ``B`` is well balanced; ``λ_i`` is reported in the units
of ``s·m`` (N for s in N/m): the tension that rod i carries to hold the springs at the
targets. Converged when all three criteria of eq 79 hold after a step, with ℓ the mean
rigid-rod length::

    max |λ_k − λ_{k−1}| < tol · σ ℓ         (ε1)
    Σ (l_i − L_i)²       < (tol · ℓ)²       (ε2, over every rigid rod)
    |φ_k − φ_{k−1}|      < tol · σ ℓ²       (ε3)

*Redundant rod constraints* (an over-braced component, or a rod whose ends are both
supported or prescribed) make ``B`` singular. They are found once, before iterating, by a
rank-revealing (column-pivoted) QR of the constraint Jacobian ``∂c/∂x`` (eq 71) over the
free DOFs; only an independent subset enters ``B`` and the rest are reported in
``redundant_rods`` with multiplier 0 (a self-stress is not determined by the problem). Their
lengths are still checked by criterion ε2, so targets that are incompatible with them are
reported as out of reach.

*Actuator bounds* (``min_length`` / ``max_length``) are honoured by an active set: after a
solve, every actuator outside its bounds gets the constraint ``l_i = bound`` (a multiplier of
its own) and the problem is solved again from there; a bound whose multiplier has the wrong
sign (it pulls instead of pushing) is released. ``active_bounds`` lists those that hold.

**Lean path** (models up to :data:`LEAN_LIMIT` free DOFs, e.g. the 16-DOF VGTs of the paper).
Per-call overhead, not arithmetic, is the cost at this size, so the rod geometry is kept as
dense arrays over the free DOFs (:class:`_Rods`: ``r = A z + r0``, Jacobian rows ``h_iᵀ``) and
each iteration is a handful of whole-array products and one LAPACK call. The inverse problem
takes the same Newton iterates of eq 78 there (``B`` filled in place, LU by ``gesv``). The
direct problem steps by Gauss–Newton with the second-order term of the lengths
(:meth:`_Direct.accelerated`, eq 36 along the step): cubic convergence, about two iterations
per warm-started step of a sequence instead of four, the same solutions as eq-59 Newton; far
from the solution the Gauss–Newton part is the safeguard, as above.

**Assembly.** Gradients and Newton matrices are summed from per-rod local terms (``h_i``,
``ḡ_i``, ``t̄_i`` over the rod's 2·dim DOFs) straight onto the free DOFs through index maps
fixed once per model, set of eliminated DOFs and set of constraints (:class:`_Assembly`):
into a dense array, factorized by LAPACK, up to :data:`DENSE_LIMIT` free DOFs, and into a
sparse matrix with a fixed pattern, factorized by SuperLU, above.

Failures are never silent: a model that is a mechanism with its inputs set raises
:class:`~vgtcore.errors.SingularStructureError`; a setting or target that cannot be reached
(Newton stalls, diverges, meets a singular matrix or runs out of iterations) raises
:class:`~vgtcore.errors.ConvergenceError` saying how far it got. Sequences (eq 78 applied
position after position) warm-start each step from the previous solution; the structural
checks (mechanism, redundant rods) and the index maps are done once per sequence, and a
position that is singular shows as a singular Newton matrix at that step.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
import scipy.linalg as la
import scipy.sparse as sp
from scipy.linalg import lapack

from .errors import ConvergenceError, ModelError, SingularStructureError
from .geometry import expanded_rod_vectors, rod_dofs, rod_vectors
from .linalg import cholesky, factorize, lu_solve
from .statics import DENSE_MODE_LIMIT

#: relative pivot below which a constraint row is dependent in the rank-revealing QR
RANK_TOL = 1e-10
#: a step longer than this many model extents is divergence
DIVERGENCE_STEPS = 10.0
#: longest step of the direct problem, as a fraction of the model's extent (max-norm)
STEP_CAP = 0.5
#: largest relative length error ``|δL_i| / l_i`` at which the direct problem steps with eq 59
NEWTON_RANGE = 1e-2
#: lengths are met to no better than this many ulps of the largest coordinate (round-off)
ROUND_OFF = 2 * np.finfo(float).eps
#: free DOFs up to which the Newton matrices are dense (LAPACK); sparse (SuperLU) above
DENSE_LIMIT = 100
#: free DOFs up to which the direct problem takes the lean dense path (:class:`_Rods`)
LEAN_LIMIT = 32
#: entries up to which the orientation map of _Mirror is a dense array (sparse above)
MIRROR_DENSE = 10 ** 6
#: largest ratio of the second-order to the first-order part of an accelerated step
ACCEL_LIMIT = 0.75


@dataclass(frozen=True)
class PositionResult:
    """Solution of the direct position problem (eqs 40-59).

    ``x`` (n_nodes, dim) coordinates; ``lengths`` (b,) rod lengths there; ``phi`` (eq 40) and
    ``max_length_error`` at ``x``; ``nit`` Newton steps; ``history``: per iterate ``phi``,
    ``max_length_error`` and per step ``step_norm`` (max-norm of δ, eq 51) and
    ``safeguarded`` (True: Gauss–Newton step, eq 59 was not positive definite).
    """

    x: np.ndarray
    lengths: np.ndarray
    converged: bool
    nit: int
    phi: float
    max_length_error: float
    history: dict = field(repr=False)
    message: str = ""

    @property
    def success(self) -> bool:
        return self.converged


@dataclass(frozen=True)
class InverseResult:
    """Solution of the inverse position problem (eqs 60-79).

    ``x`` (n_nodes, dim); ``lengths`` (b,); ``actuator_lengths`` {actuator id: m};
    ``multipliers`` {rigid rod id: λ_i} (0 for ``redundant_rods``); ``bound_multipliers``
    {actuator id: λ} of the ``active_bounds`` {actuator id: "min" | "max"}; ``phi`` (eq 38);
    ``criteria`` the three eq-79 quantities at the end (``d_lambda``, ``constraint_sq``,
    ``d_phi``) and ``tolerances`` (ε1, ε2, ε3); ``nit`` Newton steps (all active-set rounds);
    ``history`` per step: ``phi``, ``constraint_sq``, ``d_lambda``, ``step_norm``.
    """

    x: np.ndarray
    lengths: np.ndarray
    actuator_lengths: dict
    multipliers: dict
    converged: bool
    nit: int
    phi: float
    criteria: dict
    tolerances: dict
    redundant_rods: tuple = ()
    active_bounds: dict = field(default_factory=dict)
    bound_multipliers: dict = field(default_factory=dict)
    history: dict = field(default_factory=dict, repr=False)
    message: str = ""

    @property
    def success(self) -> bool:
        return self.converged


@dataclass(frozen=True)
class SequenceResult:
    """A succession of position problems: one result per step, ``nit`` per step, total."""

    steps: tuple
    nit: tuple
    total_nit: int


# ---------------------------------------------------------------------------------------
# assembly of the Newton terms over the free DOFs
# ---------------------------------------------------------------------------------------

class _Assembly:
    """Index maps that sum per-rod local terms onto the free DOFs (eqs 53, 59, 63, 74, 77).

    Rod i's local DOFs (:func:`~vgtcore.geometry.rod_dofs`: a's, then b's) map to their
    positions among ``free`` (eliminated DOFs are dropped). Matrices have ``n_free + m`` rows:
    the free DOFs, then one border row and column per rod of ``border`` (the constraint
    Jacobian ``C`` of eq 71 and ``Cᵀ``, eq 74). The pattern is fixed here, so that every
    assembly is one ``bincount``: into a dense array up to :data:`DENSE_LIMIT` free DOFs,
    into the data of a CSC matrix above.
    """

    def __init__(self, model, free: np.ndarray, border: np.ndarray = None):
        dim = model.dim
        pos = np.full(model.n_dofs, -1, dtype=np.intp)
        pos[free] = np.arange(free.size)
        loc = pos[rod_dofs(model.rod_nodes, dim)]                      # (b, 2·dim)
        m = loc.shape[1]
        border = np.zeros(0, dtype=np.intp) if border is None else border
        self.n_free, self.border = free.size, border
        self.size = size = free.size + border.size
        self.dense = free.size <= DENSE_LIMIT
        self.t = np.kron([[1.0, -1.0], [-1.0, 1.0]], np.eye(dim))      # t̄ of eq 58
        self._vec_take = np.flatnonzero(loc.ravel() >= 0)
        self._vec_rows = loc.ravel()[self._vec_take]
        rows, cols = np.repeat(loc, m, axis=1).ravel(), np.tile(loc, (1, m)).ravel()
        self._mat_take = np.flatnonzero((rows >= 0) & (cols >= 0))
        rows, cols = rows[self._mat_take], cols[self._mat_take]
        bloc = loc[border].ravel()
        self._border_take = np.flatnonzero(bloc >= 0)
        brows = bloc[self._border_take]
        bcols = np.repeat(free.size + np.arange(border.size), m)[self._border_take]
        key = np.concatenate([rows, brows, bcols]) * size + np.concatenate([cols, bcols, brows])
        if self.dense:
            self._key = key
        else:
            flat, self._key = np.unique(key, return_inverse=True)
            self._indices = flat % size
            self._indptr = np.searchsorted(flat // size, np.arange(size + 1))

    def vector(self, local: np.ndarray) -> np.ndarray:
        """``Σ`` of per-rod local vectors (b, 2·dim) over the free DOFs."""
        return np.bincount(self._vec_rows, local.ravel()[self._vec_take], minlength=self.n_free)

    def matrix(self, blocks: np.ndarray, h: np.ndarray = None):
        """``[[Σ blocks_i, Cᵀ], [C, 0]]``: blocks (b, 2·dim, 2·dim); ``C`` from the local
        ``h`` (b, 2·dim) of the border rods (omit ``h`` without a border)."""
        values = blocks.ravel()[self._mat_take]
        if self.border.size:
            hb = h[self.border].ravel()[self._border_take]
            values = np.concatenate([values, hb, hb])
        if self.dense:
            return np.bincount(self._key, values, minlength=self.size ** 2).reshape(
                self.size, self.size)
        data = np.bincount(self._key, values, minlength=self._indices.size)
        # the matrix is symmetric: its CSR arrays are also its CSC arrays
        return sp.csc_matrix((data, self._indices, self._indptr), shape=(self.size, self.size))


def _local_terms(X: np.ndarray, rod_nodes: np.ndarray):
    """Per rod: length ``l_i``, local ``h_i = (−c_i, c_i)`` (b, 2·dim; eq 42) and local
    ``ḡ_i = h_i h_iᵀ`` (b, 2·dim, 2·dim; eq 44)."""
    _, l, c = rod_vectors(X, rod_nodes)
    h = np.concatenate([-c, c], axis=1)
    return l, h, h[:, :, None] * h[:, None, :]


def _weights(l, springs, s, D, cons=np.zeros(0, dtype=np.intp), lam=np.zeros(0)):
    """Per rod (force, w_g, w_t) of ``Λ = ½ Σ s (d − D)² + Σ λ (l − L)`` (d = l at springs):
    gradient ``Σ force_i h_i`` (eqs 53, 63), Hessian ``Σ w_g ḡ_i + w_t t̄_i`` (eqs 59, 77).

    ``springs`` and ``cons`` are rod sets without repeats; they share the actuators held at a
    bound (a spring and a constraint at once). The direct problem's φ (eq 40) is Λ with
    every rod a unit spring of rest length ``L``: force δL, w_g = L/l, w_t = δL/l (eq 59).
    """
    force, wg, wt = np.zeros(l.size), np.zeros(l.size), np.zeros(l.size)
    d = l[springs]
    dD = d - D
    force[springs], wg[springs], wt[springs] = s * dD, s * D / d, s * dD / d
    if len(cons):
        lc = l[cons]
        force[cons] += lam
        wg[cons] -= lam / lc
        wt[cons] += lam / lc
    return force, wg, wt


def _newton_terms(asm: _Assembly, local, weights):
    """Gradient over the free DOFs and the Newton matrix (Hessian, bordered by the
    constraint rows of ``asm``) from ``_local_terms`` and ``_weights`` (eqs 53-77)."""
    _, h, gbar = local
    force, wg, wt = weights
    blocks = wg[:, None, None] * gbar + wt[:, None, None] * asm.t
    return asm.vector(force[:, None] * h), asm.matrix(blocks, h)


class _Rods:
    """Rod geometry over the free DOFs as dense arrays, for the lean path of small models.

    ``r_i = x_b − x_a`` is affine in the free coordinates ``z``: ``r = A z + r0`` with ``A``
    (b, dim, n) of ±1 and ``r0`` the part of the eliminated DOFs (set by :meth:`fix`). The
    Jacobian ``∂l/∂z`` has the rows ``h_iᵀ`` over the free DOFs (eq 42), ``c_iᵀ A_i``; the
    second derivative of ``l_i`` along a step ``v`` is ``(|ṙ_i|² − (c_i·ṙ_i)²) / l_i`` with
    ``ṙ_i = A_i v`` (the term of eq 36). Everything is one product or reduction over all rods.
    """

    def __init__(self, model, free: np.ndarray):
        dim, b = model.dim, model.n_rods
        pos = np.full(model.n_dofs, -1, dtype=np.intp)
        pos[free] = np.arange(free.size)
        loc = pos[rod_dofs(model.rod_nodes, dim)].reshape(b, 2, dim)
        A = np.zeros((b, dim, free.size))
        for end, sign in ((0, -1.0), (1, 1.0)):
            i, d = np.nonzero(loc[:, end] >= 0)
            A[i, d, loc[i, end, d]] = sign
        self.A, self.A2 = A, A.reshape(b * dim, free.size)
        self.free, self.rod_nodes, self.shape = free, model.rod_nodes, (b, dim)
        self.r0 = np.zeros(b * dim)

    def fix(self, X: np.ndarray):
        """Take the eliminated coordinates (supports, prescribed nodes) from ``X``."""
        x = np.array(X, dtype=float).reshape(-1)
        x[self.free] = 0.0
        x = x.reshape(X.shape)
        self.r0 = (x[self.rod_nodes[:, 1]] - x[self.rod_nodes[:, 0]]).reshape(-1)

    def lengths(self, z: np.ndarray):
        """Rod vectors ``r`` (b, dim) and lengths ``l`` at free coordinates ``z``."""
        r = (self.A2 @ z + self.r0).reshape(self.shape)
        return r, np.sqrt(np.einsum("ij,ij->i", r, r))

    def jacobian(self, r: np.ndarray, l: np.ndarray):
        """Unit vectors ``c`` (b, dim) and ``J = ∂l/∂z`` (b, n; eq 42)."""
        c = r / l[:, None]
        return c, np.matmul(c[:, None, :], self.A)[:, 0]

    def curvature(self, c: np.ndarray, l: np.ndarray, v: np.ndarray) -> np.ndarray:
        """``vᵀ (∂²l_i/∂z²) v`` per rod: ``(|ṙ|² − (c·ṙ)²) / l`` with ``ṙ = A v`` (eq 36)."""
        rdot = (self.A2 @ v).reshape(self.shape)
        return (np.einsum("ij,ij->i", rdot, rdot) - np.einsum("ij,ij->i", c, rdot) ** 2) / l


def _extent(model) -> float:
    return max(float(np.ptp(model.coords, axis=0).max()), float(model.lengths.max()))


def _reporter(hist: dict):
    """``report()``: the state of a direct-problem iteration, for error messages."""
    def report():
        return (f"phi = {hist['phi'][-1]:.3g}, max length error = "
                f"{hist['max_length_error'][-1]:.3g} m after {len(hist['step_norm'])} iterations")
    return report


def _inverse_reporter(hist: dict):
    """``report()``: the state of an inverse-problem iteration, for error messages."""
    def report():
        if not hist["phi"]:
            return "no step taken"
        return (f"sum of squared rod length errors = {hist['constraint_sq'][-1]:.3g} m², "
                f"max multiplier change = {hist['d_lambda'][-1]:.3g}, "
                f"phi = {hist['phi'][-1]:.3g} after {len(hist['phi'])} iterations")
    return report


def _check_step(model, extent, what, step, k, report) -> float:
    """Max-norm of a Newton step; refuses a non-finite or runaway one (divergence)."""
    norm = float(np.abs(step).max(initial=0.0))
    if not norm <= DIVERGENCE_STEPS * extent:                      # NaN fails too
        raise ConvergenceError(f"{model.source}: {what} diverged at iteration {k} ({report()})")
    return norm


# ---------------------------------------------------------------------------------------
# mirror images of components
# ---------------------------------------------------------------------------------------

class _Mirror:
    """The orientation test of :func:`mirrored_components` against fixed reference
    coordinates ``X0``, reduced to one product per call.

    With ``p`` the nodes of a component at ``X0`` about their centroid, the cross-covariance
    ``Σ p (q − q̄)ᵀ = Σ p qᵀ`` is linear in the coordinates ``q``: the map ``W`` from the
    coordinates to every component's matrix is set up here, once. Only the components whose
    nodes span the plane (2D) or space (3D) at ``X0`` are kept.
    """

    def __init__(self, model, X0: np.ndarray):
        dim = model.dim
        comps = model.components
        names = list(comps)
        pairs = np.array([(node, k) for k, name in enumerate(names)
                          for node in np.unique(model.rod_nodes[comps[name]])],
                         dtype=np.intp).reshape(-1, 2)
        node, group = pairs.T
        centroid = np.zeros((len(names), dim))
        np.add.at(centroid, group, X0[node])
        P = X0[node] - (centroid / np.maximum(np.bincount(group, minlength=len(names)), 1)[:, None])[group]
        spread = np.zeros((len(names), dim, dim))
        np.add.at(spread, group, P[:, :, None] * P[:, None, :])
        size = np.einsum("kii->k", spread) ** dim
        keep = np.flatnonzero(np.linalg.det(spread) > 1e-9 * size) if names else []
        self.names = [names[k] for k in keep]
        self.dim = dim
        rows = np.full(len(names), -1, dtype=np.intp)
        rows[keep] = np.arange(len(keep))
        sel = rows[group] >= 0
        d, e = np.meshgrid(np.arange(dim), np.arange(dim), indexing="ij")
        entries = (np.repeat(P[sel], dim, axis=1).ravel(),
                   (((rows[group[sel], None, None] * dim + d) * dim + e).ravel(),
                    (node[sel, None, None] * dim + e).ravel()))
        shape = (len(keep) * dim * dim, model.n_dofs)
        if shape[0] * shape[1] <= MIRROR_DENSE:
            self.W = np.zeros(shape)
            self.W[entries[1]] = entries[0]
        else:
            self.W = sp.csr_matrix(entries, shape=shape)

    def flipped(self, X: np.ndarray) -> list[str]:
        """Components whose nodes at ``X`` mirror those at ``X0`` (see mirrored_components)."""
        if not self.names:
            return []
        M = (self.W @ X.reshape(-1)).reshape(-1, self.dim, self.dim)
        det = (M[:, 0, 0] * M[:, 1, 1] - M[:, 0, 1] * M[:, 1, 0] if self.dim == 2
               else np.linalg.det(M))
        return [self.names[i] for i in np.flatnonzero(det < 0)] if det.min() < 0 else []


def mirrored_components(model, X0: np.ndarray, X: np.ndarray) -> list[str]:
    """Components whose nodes at ``X`` are a mirror image of those at ``X0``.

    Rods fix lengths only, so Newton may land on the reflected assembly of a rigid component:
    the same lengths, the other branch. For a rigid motion the cross-covariance
    ``Σ (p − p̄)(q − q̄)ᵀ`` of a component's nodes has a positive determinant; a reflection
    makes it negative. Components whose nodes span less than the plane (2D) or space (3D)
    cannot be mirrored and are skipped.
    """
    return _Mirror(model, np.asarray(X0, dtype=float)).flipped(np.asarray(X, dtype=float))


# ---------------------------------------------------------------------------------------
# direct position problem (eqs 40-59)
# ---------------------------------------------------------------------------------------

def _set_lengths(model, lengths: dict, base: np.ndarray) -> np.ndarray:
    """``L`` per rod: ``base`` with the given actuator lengths put in (bounds checked)."""
    L = np.array(base, dtype=float)
    for rid, value in lengths.items():
        i = model.rod_index(rid)
        if model.kind[i] != "actuator":
            raise ModelError(f"{model.source}: rod {rid!r} is of kind {model.kind[i]!r}, not an "
                             f"actuator: its length cannot be set")
        value = float(value)
        if not (np.isfinite(value) and value > 0):
            raise ModelError(f"{model.source}: actuator {rid!r}: length must be positive, got {value!r}")
        lo, hi = model.min_length[i], model.max_length[i]
        if value < lo or value > hi:
            raise ModelError(f"{model.source}: actuator {rid!r}: length {value:g} is outside its "
                             f"bounds [{lo:g}, {hi:g}]")
        L[i] = value
    return L


class _Direct:
    """Direct problems on one model: assembly over its free DOFs, mechanism checked once."""

    def __init__(self, model, what="direct position problem"):
        self.model = model
        self.free = model.free_dofs
        self.rods = np.arange(model.n_rods)
        self.extent = _extent(model)
        self.cap = STEP_CAP * self.extent
        self.mirror = _Mirror(model, model.coords)
        if self.free.size <= LEAN_LIMIT:        # the lean path (see accelerated)
            self.lean = _Rods(model, self.free)
            self.lean.fix(model.coords)
            J = self.lean.jacobian(*self.lean.lengths(model.coords.reshape(-1)[self.free]))[1]
            regular = self.free.size > 0 and cholesky(J.T @ J) is not None
        else:
            self.lean, self.asm = None, _Assembly(model, self.free)
            gbar = _local_terms(model.coords, model.rod_nodes)[2]
            regular = factorize(self.asm.matrix(gbar), spd=True) is not None
        if not regular:
            raise SingularStructureError(
                f"{model.source}: {what}: the model is a mechanism with these lengths set "
                f"(G of eq 32 is singular over the free DOFs; check `vgt`'s mobility)")

    def step(self, local, L):
        """(δ of eq 50, safeguarded): with the Hessian of eq 59 when ``max |δL_i| / l_i ≤``
        :data:`NEWTON_RANGE` and it is positive definite, else with ``G`` (Gauss–Newton);
        no longer than ``STEP_CAP · extent``. δ is None when ``G`` is singular too (a
        singular position)."""
        weights = _weights(local[0], self.rods, 1.0, L)
        near = np.abs(weights[2]).max() <= NEWTON_RANGE          # w_t = δL/l (eq 59)
        choices = [(False, weights)] if near else []
        choices.append((True, (weights[0], np.ones(L.size), np.zeros(L.size))))   # G
        for safeguarded, w in choices:
            grad, hess = _newton_terms(self.asm, local, w)
            factor = factorize(hess, spd=True)
            if factor is not None:
                step = factor.solve(-grad)     # shortened to STEP_CAP · extent (max-norm)
                return step * (self.cap / np.abs(step).max(initial=self.cap)), safeguarded
        return None, True

    def newton(self, X0: np.ndarray, L, tol, max_iter, what) -> PositionResult:
        """Newton on φ of eq 40 from ``X0`` (eqs 50-51, 53, 59, safeguarded: see module);
        on the lean path (up to :data:`LEAN_LIMIT` free DOFs) :meth:`accelerated`."""
        if self.lean is not None:
            return self.accelerated(X0, L, tol, max_iter, what)
        model, free = self.model, self.free
        X = np.array(X0, dtype=float)
        x = X.reshape(-1)
        scale = float(L.mean())
        accept = max(tol * scale, ROUND_OFF * float(np.abs(X).max()))
        hist = {"phi": [], "max_length_error": [], "step_norm": [], "safeguarded": []}
        report = _reporter(hist)
        for k in range(max_iter + 1):
            local = _local_terms(X, model.rod_nodes)
            dL = local[0] - L
            hist["phi"].append(0.5 * float(dL @ dL))
            hist["max_length_error"].append(float(np.abs(dL).max()))
            if hist["max_length_error"][-1] <= accept:
                return self._converged(X, local[0], k, hist, what, report)
            if k == max_iter:
                break
            self._check_stall(hist, k, tol * scale, what, report)
            step, safeguarded = self.step(local, L)
            if step is None:
                raise ConvergenceError(f"{model.source}: {what}: the Hessian (eq 59) and G (eq 32) "
                                       f"became singular at iteration {k + 1}: a singular position "
                                       f"or lengths out of reach ({report()})")
            hist["step_norm"].append(_check_step(model, self.extent, what, step, k + 1, report))
            x[free] += step
            hist["safeguarded"].append(safeguarded)
        raise ConvergenceError(f"{model.source}: {what} did not converge ({report()})")

    def _converged(self, X, l, k, hist, what, report) -> PositionResult:
        """The result of a converged iteration ``k``, unless X is a mirror-image assembly."""
        flipped = self.mirror.flipped(X)
        if flipped:
            raise ConvergenceError(
                f"{self.model.source}: {what} jumped to the mirror-image assembly of "
                f"component {flipped[0]!r} (the lengths are met, but on another "
                f"branch): take smaller steps ({report()})")
        return PositionResult(X, l, True, k, hist["phi"][-1], hist["max_length_error"][-1],
                              hist, f"converged in {k} iterations")

    def _check_stall(self, hist, k, step_floor, what, report):
        """A step of at most 1e-3 · ``step_floor`` (tol · ℓ) without convergence: a stall."""
        if k > 0 and hist["step_norm"][-1] <= 1e-3 * step_floor:
            raise ConvergenceError(f"{self.model.source}: {what} stalled: the lengths cannot be "
                                   f"reached ({report()})")

    def accelerated(self, X0: np.ndarray, L, tol, max_iter, what) -> PositionResult:
        """Gauss–Newton with the second-order term of the lengths, on the lean path.

        The step meets the lengths to second order along it: ``δ = δ₁ + δ₂`` with
        ``G δ₁ = −Σ δL_i h_i`` (``G = JᵀJ``, eqs 32, 53) and ``G δ₂ = −½ Σ κ_i h_i``, ``κ_i``
        the second derivative of ``l_i`` along ``δ₁`` (:meth:`_Rods.curvature`, eq 36): one
        Cholesky factorization, two solves. Convergence is cubic (``δ₂`` cancels the
        quadratic error of the linearized lengths), so a warm-started step of a sequence
        takes two iterations where Newton on eq 59 takes four. ``δ₂`` is taken only while
        ``|δ₂| ≤`` :data:`ACCEL_LIMIT` ``· |δ₁|`` (max-norms; far from the solution the
        expansion is not to be trusted), and the step is capped as in the module docstring.
        ``history["accelerated"]`` marks the steps that took ``δ₂``.
        """
        model, free, rods = self.model, self.free, self.lean
        X0 = np.asarray(X0, dtype=float)
        z = X0.reshape(-1)[free]
        scale = float(L.sum()) / L.size
        accept = max(tol * scale, ROUND_OFF * float(np.abs(X0).max()))
        hist = {"phi": [], "max_length_error": [], "step_norm": [], "accelerated": []}
        report = _reporter(hist)
        for k in range(max_iter + 1):
            r, l = rods.lengths(z)
            dL = l - L
            err = float(np.abs(dL).max())
            hist["phi"].append(0.5 * float(dL @ dL))
            hist["max_length_error"].append(err)
            if err <= accept:
                X = X0.copy()
                X.reshape(-1)[free] = z
                return self._converged(X, l, k, hist, what, report)
            if k == max_iter:
                break
            self._check_stall(hist, k, tol * scale, what, report)
            c, J = rods.jacobian(r, l)
            factor = cholesky(J.T @ J)
            if factor is None:
                raise ConvergenceError(f"{model.source}: {what}: G (eq 32) became singular at "
                                       f"iteration {k + 1}: a singular position or lengths out "
                                       f"of reach ({report()})")
            step = lapack.dpotrs(factor, J.T @ dL)[0]                       # −δ₁
            second = 0.5 * lapack.dpotrs(factor, J.T @ rods.curvature(c, l, step))[0]
            norm = float(np.abs(step).max())
            accelerated = float(np.abs(second).max()) <= ACCEL_LIMIT * norm
            if accelerated:
                step += second                                               # −δ₁ − δ₂
                norm = float(np.abs(step).max())
            if norm > self.cap:
                step *= self.cap / norm
            hist["step_norm"].append(_check_step(model, self.extent, what, step, k + 1, report))
            hist["accelerated"].append(accelerated)
            z = z - step
        raise ConvergenceError(f"{model.source}: {what} did not converge ({report()})")


def solve_direct(model, lengths: dict, tol: float = 1e-10, max_iter: int = 50) -> PositionResult:
    """Direct position problem: the configuration with the given actuator lengths (eqs 40-59).

    ``lengths`` maps actuator ids to lengths (m); every other rod keeps its current length.
    Starts from ``model.coords`` (nearest assembly branch); Newton with the safeguarded
    Hessian of the module docstring. Converged when every rod length is within ``tol · ℓ``
    of its target (ℓ: mean rod length). Raises SingularStructureError for a mechanism,
    ConvergenceError when the lengths cannot be reached, ModelError for a length that is
    not positive, outside the actuator's bounds, or given to a rod that is no actuator.
    """
    L = _set_lengths(model, lengths, model.lengths)
    what = "direct position problem"
    return _Direct(model, what).newton(model.coords, L, tol, max_iter, what)


def solve_direct_sequence(model, settings: list, tol: float = 1e-10,
                          max_iter: int = 50, max_halvings: int = 4) -> SequenceResult:
    """Direct problems in succession; step j starts from step j−1's solution.

    ``settings[j]`` maps actuator ids to lengths; actuators not named keep their last length;
    the rigid lengths are those of ``model`` throughout (no drift). The mechanism check is
    done once, at ``model``'s geometry. A step whose Newton run fails (no convergence, or a
    jump to a mirrored branch) is retried as 2, 4, … up to ``2**max_halvings`` equal
    sub-steps; the iterations of all sub-steps count for the step. A step that fails even
    so raises ConvergenceError naming the step, and stops.
    """
    direct = _Direct(model)
    L = model.lengths
    X = model.coords
    steps = []
    for j, setting in enumerate(settings):
        target = _set_lengths(model, setting, L)
        what = f"direct position problem, step {j + 1} of {len(settings)}"
        result = _substepped(direct, X, L, target, tol, max_iter, max_halvings, what)
        steps.append(result)
        L, X = target, result.x
    nit = tuple(r.nit for r in steps)
    return SequenceResult(tuple(steps), nit, sum(nit))


def _substepped(direct, X, L0, L1, tol, max_iter, max_halvings, what) -> PositionResult:
    """Reach lengths ``L1`` from ``X`` (at lengths ``L0``) in 1, 2, 4 … steps."""
    for h in range(max_halvings + 1):
        n_sub = 2 ** h
        current, nit = X, 0
        try:
            for k in range(1, n_sub + 1):
                L = L0 + (L1 - L0) * (k / n_sub)
                result = direct.newton(current, L, tol, max_iter, what)
                current, nit = result.x, nit + result.nit
        except ConvergenceError:
            if h == max_halvings:
                raise
        else:
            if n_sub == 1:
                return result
            return replace(result, nit=nit,
                           message=f"converged in {nit} iterations over {n_sub} sub-steps")


# ---------------------------------------------------------------------------------------
# inverse position problem (eqs 60-79)
# ---------------------------------------------------------------------------------------

def _held_nodes(model, targets: dict) -> tuple:
    """Sorted indices of the target nodes (they are eliminated like supports)."""
    return tuple(sorted({model.node_index(node) for node in targets}))


def _target_coords(model, coords: np.ndarray, targets: dict) -> np.ndarray:
    """``coords`` with the targets put in (each checked)."""
    X = np.array(coords, dtype=float)
    for node, value in targets.items():
        k = model.node_index(node)
        value = np.asarray(value, dtype=float).ravel()
        if value.shape != (model.dim,) or not np.all(np.isfinite(value)):
            raise ModelError(f"{model.source}: target of node {node!r} needs {model.dim} finite "
                             f"coordinates")
        if model.fixed[k].any() and not np.allclose(value[model.fixed[k]], X[k, model.fixed[k]]):
            raise ModelError(f"{model.source}: target of node {node!r} moves a supported direction")
        X[k] = value
    return X


def _independent_rods(X, rod_nodes, rods: np.ndarray, free: np.ndarray):
    """Split rods into an independent set of constraints and the redundant rest.

    Column-pivoted QR of ``(∂c/∂x)ᵀ`` (eq 71, N_free × b, dense) at coordinates ``X``; above
    ``DENSE_MODE_LIMIT`` free DOFs the rods are taken as independent (not sought).
    """
    if free.size == 0:
        return rods[:0], rods
    if rods.size == 0 or free.size > DENSE_MODE_LIMIT:
        return rods, rods[:0]
    C_T = expanded_rod_vectors(X, rod_nodes[rods]).tocsr()[free].toarray()
    R, piv = la.qr(C_T, mode="r", pivoting=True)
    diag = np.abs(np.diag(R))
    rank = int(np.sum(diag > RANK_TOL * max(diag.max(initial=0.0), 1e-300)))
    keep = np.sort(piv[:rank])
    return rods[keep], np.setdiff1d(rods, rods[keep])


class _Inverse:
    """Inverse problems on one model with one set of prescribed nodes (eqs 60-79).

    Springs, independent constraints (found at coordinates ``X``), tolerances and the
    assembly over the free DOFs are set up, and the start checked for a free mode, once;
    :meth:`solve` then runs one problem from any coordinates with targets at those nodes.
    """

    def __init__(self, model, X, held: tuple, L_rigid=None, tol=1e-10, max_iter=50,
                 what="inverse position problem"):
        self.model = model
        fixed = model.fixed.copy()
        fixed[list(held)] = True
        self.free = np.flatnonzero(~fixed.ravel())
        self.springs = model.rods_of_kind("actuator", "spring")
        self.rods = model.rods_of_kind("rod")
        self.actuators = model.rods_of_kind("actuator")
        self.L = model.lengths[self.rods] if L_rigid is None else np.asarray(L_rigid, float)
        self.sigma = float(model.stiffness[self.springs].max()) if self.springs.size else 1.0
        self.s = model.stiffness[self.springs] / self.sigma
        self.cons, self.redundant = _independent_rods(X, model.rod_nodes, self.rods, self.free)
        self.L_cons = self.L[np.searchsorted(self.rods, self.cons)]
        self.held_rods = self.rods[fixed[model.rod_nodes[self.rods]].all(axis=(1, 2))]
        self.tol, self.max_iter = tol, max_iter
        self.ell = ell = float(self.L.mean()) if self.L.size else float(model.lengths.mean())
        self.eps = {"d_lambda": tol * self.sigma * ell, "constraint_sq": (tol * ell) ** 2,
                    "d_phi": tol * self.sigma * ell ** 2}
        self.extent = _extent(model)
        self._assemblies = {}
        self.lean = _Rods(model, self.free) if self.free.size <= LEAN_LIMIT else None
        self.s_rod = np.zeros(model.n_rods)
        self.s_rod[self.springs] = self.s
        self._check_mechanism(X, what)

    # -- structure ---------------------------------------------------------------------
    def _assembly(self, bound_rods: np.ndarray) -> _Assembly:
        """The assembly bordered by the independent rods and the actuators held at bounds."""
        key = tuple(bound_rods.tolist())
        if key not in self._assemblies:
            self._assemblies[key] = _Assembly(self.model, self.free,
                                              np.concatenate([self.cons, bound_rods]))
        return self._assemblies[key]

    def _check_mechanism(self, X, what):
        """Refuse springs and targets that leave a free mode (B of eq 74 singular at ``X``)."""
        if self.free.size == 0:
            return
        if self.lean is not None:
            self.lean.fix(X)
            r, l = self.lean.lengths(X.reshape(-1)[self.free])
            B = np.zeros((self.free.size + self.cons.size,) * 2)
            self._lean_terms(r, l, l, self.cons, np.zeros(self.cons.size), B)
            if lu_solve(B, np.ones(B.shape[0])) is None:
                raise SingularStructureError(
                    f"{self.model.source}: {what}: with these targets the springs and rods "
                    f"leave a free mode, or rods are redundant (B of eq 74 is singular at the "
                    f"start)")
            return
        local = _local_terms(X, self.model.rod_nodes)
        D = local[0][self.springs]
        weights = _weights(local[0], self.springs, self.s, D, self.cons, np.zeros(self.cons.size))
        B = _newton_terms(self._assembly(np.zeros(0, dtype=np.intp)), local, weights)[1]
        if factorize(B) is None:
            raise SingularStructureError(
                f"{self.model.source}: {what}: with these targets the springs and rods "
                f"leave a free mode, or rods are redundant (B of eq 74 is singular at the start)")

    def _check_held_rods(self, X0, what):
        """A rigid rod between two supported / prescribed nodes must keep its length."""
        if not self.held_rods.size:
            return
        model = self.model
        l = rod_vectors(X0, model.rod_nodes[self.held_rods])[1]
        L = self.L[np.searchsorted(self.rods, self.held_rods)]
        worst = int(np.argmax(np.abs(l - L)))
        if abs(l[worst] - L[worst]) > self.tol * self.ell:
            raise ConvergenceError(
                f"{model.source}: {what}: target out of reach: rod "
                f"{model.rod_ids[self.held_rods[worst]]!r} joins two held nodes and would change "
                f"length from {L[worst]:.6g} to {l[worst]:.6g} m (no iteration taken)")

    # -- Newton ------------------------------------------------------------------------
    def newton(self, X, D, bounds: dict, lam0, what):
        """Newton on eq 69 from coordinates ``X`` with bound constraints {rod: length}."""
        if self.lean is not None and self.free.size:
            return self.lean_newton(X, D, bounds, lam0, what)
        model, free = self.model, self.free
        bound_rods = np.array(sorted(bounds), dtype=np.intp)
        asm = self._assembly(bound_rods)
        cons = asm.border
        Lc = np.concatenate([self.L_cons, [bounds[i] for i in bound_rods]])
        checked = np.concatenate([self.rods, bound_rods])
        Lchk = np.concatenate([self.L, [bounds[i] for i in bound_rods]])
        lam = np.zeros(cons.size) if lam0 is None else np.array(lam0, dtype=float)
        X = np.array(X, dtype=float)
        x = X.reshape(-1)
        hist = {"phi": [], "constraint_sq": [], "d_lambda": [], "step_norm": []}
        report = _inverse_reporter(hist)

        local = _local_terms(X, model.rod_nodes)
        phi = 0.5 * float(self.s @ (local[0][self.springs] - D) ** 2)
        for k in range(1, self.max_iter + 1):
            grad, B = _newton_terms(asm, local, _weights(local[0], self.springs, self.s, D,
                                                         cons, lam))
            factor = factorize(B)
            if factor is None:
                raise ConvergenceError(
                    f"{model.source}: {what}: B (eq 74) became singular at iteration {k}: "
                    f"a target out of reach or a singular position ({report()})")
            dq = factor.solve(-np.concatenate([grad, local[0][cons] - Lc]))
            step, dlam = dq[:free.size], dq[free.size:]
            norm = _check_step(model, self.extent, what, step, k, report)
            x[free] += step
            lam = lam + dlam
            local = _local_terms(X, model.rod_nodes)
            phi_new = 0.5 * float(self.s @ (local[0][self.springs] - D) ** 2)
            csq = float(np.sum((local[0][checked] - Lchk) ** 2))
            crit = self._criteria(hist, phi_new, phi, dlam, csq, norm, what, report)
            phi = phi_new
            if crit is not None:
                return X, lam, crit, k, hist
        raise ConvergenceError(f"{model.source}: {what} did not converge in "
                               f"{self.max_iter} iterations ({report()})")

    def _criteria(self, hist, phi_new, phi, dlam, csq, norm, what, report):
        """The three criteria of eq 79 after a step (recorded in ``hist``): their values when
        all hold, None while iterating; a stall (multipliers and φ settled, lengths still
        wrong) raises ConvergenceError."""
        crit = {"d_lambda": self.sigma * float(np.abs(dlam).max(initial=0.0)),
                "constraint_sq": csq, "d_phi": self.sigma * abs(phi_new - phi)}
        hist["phi"].append(self.sigma * phi_new)
        hist["constraint_sq"].append(csq)
        hist["d_lambda"].append(crit["d_lambda"])
        hist["step_norm"].append(norm)
        met = {key: crit[key] < self.eps[key] for key in crit}
        if all(met.values()):
            return crit
        if met["d_lambda"] and met["d_phi"] and norm < self.tol * self.ell:
            raise ConvergenceError(f"{self.model.source}: {what} stalled with rod lengths "
                                   f"still wrong: a target out of reach ({report()})")
        return None

    def _lean_terms(self, r, l, rest, cons, lam, B):
        """Gradient (eq 63) over the free DOFs and the Jacobian at rod vectors ``r``; ``B``
        (eq 74, Hessian of eq 77 bordered by the rows ``h_iᵀ`` of ``cons``) filled in place.
        ``f = s (l − rest) + λ`` per rod; ``w_t = f / l``, ``w_g = s − w_t`` (eqs 59, 77)."""
        n, A2 = self.free.size, self.lean.A2
        J = self.lean.jacobian(r, l)[1]
        f = self.s_rod * (l - rest)
        f[cons] += lam
        wt = f / l
        B[:n, :n] = J.T @ ((self.s_rod - wt)[:, None] * J) + A2.T @ (
            np.repeat(wt, self.model.dim)[:, None] * A2)
        Jc = J[cons]
        B[:n, n:] = Jc.T
        B[n:, :n] = Jc
        return J.T @ f, J

    def lean_newton(self, X, D, bounds: dict, lam0, what):
        """:meth:`newton` on the lean path (:class:`_Rods`): the same iterates, with the
        gradient (eq 63) ``Jᵀ f`` and the Hessian (eq 77) ``Jᵀ diag(w_g) J + Σ w_t A_iᵀ A_i``
        (``t̄_i = A_iᵀ A_i`` over the free DOFs) from the dense Jacobian, ``B`` (eq 74) filled
        in place and solved by LAPACK's LU. Per rod, with ``f`` the force of ``_weights``:
        ``w_t = f / l`` and ``w_g = s − w_t`` (``s`` zero but at springs)."""
        model, free, rods = self.model, self.free, self.lean
        n = free.size
        bound_rods = np.array(sorted(bounds), dtype=np.intp)
        cons = np.concatenate([self.cons, bound_rods])
        Lc = np.concatenate([self.L_cons, [bounds[i] for i in bound_rods]])
        checked = np.concatenate([self.rods, bound_rods])
        Lchk = np.concatenate([self.L, [bounds[i] for i in bound_rods]])
        lam = np.zeros(cons.size) if lam0 is None else np.array(lam0, dtype=float)
        X = np.array(X, dtype=float)
        rods.fix(X)
        z = X.reshape(-1)[free]
        s, springs = self.s, self.springs
        rest = np.zeros(model.n_rods)
        rest[springs] = D
        B = np.zeros((n + cons.size, n + cons.size))
        hist = {"phi": [], "constraint_sq": [], "d_lambda": [], "step_norm": []}
        report = _inverse_reporter(hist)

        r, l = rods.lengths(z)
        dD = l[springs] - D
        phi = 0.5 * float(s @ (dD * dD))
        for k in range(1, self.max_iter + 1):
            grad, J = self._lean_terms(r, l, rest, cons, lam, B)
            dq = lu_solve(B, np.concatenate([-grad, Lc - l[cons]]))
            if dq is None:
                raise ConvergenceError(
                    f"{model.source}: {what}: B (eq 74) became singular at iteration {k}: "
                    f"a target out of reach or a singular position ({report()})")
            step, dlam = dq[:n], dq[n:]
            norm = _check_step(model, self.extent, what, step, k, report)
            z = z + step
            lam = lam + dlam
            r, l = rods.lengths(z)
            dD = l[springs] - D
            phi_new = 0.5 * float(s @ (dD * dD))
            e = l[checked] - Lchk
            crit = self._criteria(hist, phi_new, phi, dlam, float(e @ e), norm, what, report)
            phi = phi_new
            if crit is not None:
                X.reshape(-1)[free] = z
                return X, lam, crit, k, hist
        raise ConvergenceError(f"{model.source}: {what} did not converge in "
                               f"{self.max_iter} iterations ({report()})")

    def solve(self, coords, targets: dict, what="inverse position problem") -> InverseResult:
        """From ``coords`` (the springs' rest lengths ``D``) to ``targets``: Newton, then the
        active set of actuator bounds until none is violated (see module)."""
        model = self.model
        X = _target_coords(model, coords, targets)
        self._check_held_rods(X, what)
        D = rod_vectors(coords, model.rod_nodes[self.springs])[1]
        lo, hi = model.min_length, model.max_length
        bounds: dict[int, float] = {}
        lam, nit = None, 0
        hist_all = {"phi": [], "constraint_sq": [], "d_lambda": [], "step_norm": []}
        for _ in range(2 * self.springs.size + 1):
            X, lam, crit, k, hist = self.newton(X, D, bounds, lam, what)
            nit += k
            for key in hist_all:
                hist_all[key] += hist[key]
            l = rod_vectors(X, model.rod_nodes)[1]
            bound_rods = np.array(sorted(bounds), dtype=np.intp)
            lam_b = lam[self.cons.size:]
            wrong = [i for i, lb in zip(bound_rods, lam_b)
                     if (bounds[i] == lo[i] and lb > 0) or (bounds[i] == hi[i] and lb < 0)]
            tol_len = self.tol * self.ell
            new = {i: (lo[i] if l[i] < lo[i] else hi[i]) for i in self.actuators
                   if i not in bounds and (l[i] < lo[i] - tol_len or l[i] > hi[i] + tol_len)}
            if not wrong and not new:
                return self._result(X, l, D, lam, crit, nit, bounds, hist_all)
            carried = dict(zip(bound_rods.tolist(), lam_b))
            for i in wrong:
                del bounds[i]
            bounds.update(new)
            lam = np.concatenate([lam[:self.cons.size],
                                  [carried.get(i, 0.0) for i in sorted(bounds)]])
        raise ConvergenceError(f"{model.source}: {what}: the actuator bounds did not settle "
                               f"(active: {', '.join(model.rod_ids[i] for i in bounds)})")

    def _result(self, X, l, D, lam, crit, nit, bounds, hist) -> InverseResult:
        model = self.model
        ids = model.rod_ids
        lam_rods = np.zeros(model.n_rods)
        lam_rods[self.cons] = self.sigma * lam[:self.cons.size]
        bound_rods = sorted(bounds)
        dD = l[self.springs] - D
        return InverseResult(
            x=X, lengths=l,
            actuator_lengths={ids[i]: float(l[i]) for i in self.actuators},
            multipliers={ids[i]: float(lam_rods[i]) for i in self.rods},
            converged=True, nit=nit,
            phi=0.5 * self.sigma * float(self.s @ dD ** 2),
            criteria=crit, tolerances=dict(self.eps),
            redundant_rods=tuple(ids[i] for i in self.redundant),
            active_bounds={ids[i]: ("min" if bounds[i] == model.min_length[i] else "max")
                           for i in bound_rods},
            bound_multipliers={ids[i]: float(self.sigma * v)
                               for i, v in zip(bound_rods, lam[self.cons.size:])},
            history=hist, message=f"converged in {nit} iterations")


def solve_inverse(model, targets: dict, tol: float = 1e-10, max_iter: int = 50) -> InverseResult:
    """Inverse position problem: actuator lengths that bring ``targets`` {node: coords} there.

    See the module docstring for the model (springs, constraints, targets prescribed), the
    convergence criteria (eq 79, with ε1 = tol·σℓ, ε2 = (tol·ℓ)², ε3 = tol·σℓ²), redundant rods
    and actuator bounds. Raises SingularStructureError when the springs and targets leave a
    free mode, ConvergenceError when a target is out of reach.
    """
    _target_coords(model, model.coords, targets)      # the targets checked before the set-up
    inverse = _Inverse(model, model.coords, _held_nodes(model, targets), tol=tol,
                       max_iter=max_iter)
    return inverse.solve(model.coords, targets)


def solve_inverse_sequence(model, targets: list, tol: float = 1e-10,
                           max_iter: int = 50) -> SequenceResult:
    """Inverse problems in succession; step j starts from step j−1's solution.

    At each step the springs' nominal lengths ``D_i`` are their lengths at the previous
    solution (each step minimizes the actuator movement from the last position) and the
    multipliers restart at 0 (with ``D`` reset no spring is loaded); the rigid lengths are
    those of ``model`` throughout. The set-up and checks of :class:`_Inverse` are done once
    per set of target nodes, at the first step that uses it. A failing step raises
    ConvergenceError naming the step.
    """
    L = model.lengths[model.rods_of_kind("rod")]
    X = model.coords
    structures = {}
    steps = []
    for j, target in enumerate(targets):
        what = f"inverse position problem, step {j + 1} of {len(targets)}"
        held = _held_nodes(model, target)
        if held not in structures:
            _target_coords(model, X, target)
            structures[held] = _Inverse(model, X, held, L_rigid=L, tol=tol, max_iter=max_iter,
                                        what=what)
        result = structures[held].solve(X, target, what)
        steps.append(result)
        X = result.x
    nit = tuple(r.nit for r in steps)
    return SequenceResult(tuple(steps), nit, sum(nit))
