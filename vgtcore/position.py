"""Direct and inverse position problems of a VGT (eqs 38-79), solved by Newton's method.

**Direct problem** (eqs 40-59). Given lengths for some actuators, find the configuration in
which every rod has its length ``L_i``: the given one for the set actuators, the current
length for every other rod (rigid rods, springs, actuators not set). Newton with α = 1
(eq 51) on ``φ = ½ Σ (l_i − L_i)²`` (eq 40), gradient ``Σ δL_i h_i`` (eq 53) and Hessian
``Σ l_i⁻¹ (L_i ḡ_i + δL_i t̄_i)`` (eq 59), supports eliminated, started from the model's
current geometry (so it finds the assembly branch nearest to it). Converged when
``max |l_i − L_i| ≤ tol · ℓ`` (ℓ: mean rod length); this implies the paper's criterion for
the direct problem, ``|φ_k − φ_{k−1}| < ε3`` (eq 79).

**Inverse problem** (eqs 60-79). Prescribe the coordinates of some nodes (targets); the
actuators and springs become springs of stiffness ``s_i`` (``model.stiffness``) and nominal
length ``D_i`` = their current length; the rigid rods (kind "rod") keep ``l_i = L_i`` as
constraints with multipliers ``λ_i`` (eq 39, 60). The target nodes are moved to their
targets at once and eliminated like supports. Newton (eq 78) on the bordered symmetric
system ``B`` of eq 74 with the Hessian of eq 77, assembled sparse and factorized by a
sparse LU. Stiffnesses are scaled by ``σ = max s_i`` inside so that ``B`` is well balanced;
``λ_i`` is reported in the units of ``s·m`` (N for s in N/m): the tension that rod i carries
to hold the springs at the targets. Converged when all three criteria of eq 79 hold after a
step, with ℓ the mean rigid-rod length::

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

Failures are never silent: a model that is a mechanism with its inputs set raises
:class:`~vgtcore.errors.SingularStructureError`; a setting or target that cannot be reached
(Newton stalls, diverges, meets a singular matrix or runs out of iterations) raises
:class:`~vgtcore.errors.ConvergenceError` saying how far it got. Sequences (eq 78 applied
position after position) warm-start each step from the previous solution.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
import scipy.linalg as la
import scipy.sparse as sp

from .errors import ConvergenceError, ModelError, SingularStructureError
from .geometry import expanded_rod_vectors, rod_vectors, weighted_gram, weighted_t
from .kinematics import factorize, free_gram
from .statics import DENSE_MODE_LIMIT

#: relative pivot below which a constraint row is dependent in the rank-revealing QR
RANK_TOL = 1e-10
#: a step longer than this many model extents is divergence
DIVERGENCE_STEPS = 10.0


@dataclass(frozen=True)
class PositionResult:
    """Solution of the direct position problem (eqs 40-59).

    ``x`` (n_nodes, dim) coordinates; ``lengths`` (b,) rod lengths there; ``phi`` (eq 40) and
    ``max_length_error`` at ``x``; ``nit`` Newton steps; ``history``: per iterate ``phi``,
    ``max_length_error`` and per step ``step_norm`` (max-norm of δ, eq 51).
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
# shared Newton pieces
# ---------------------------------------------------------------------------------------

def _newton_terms(model, X, springs, s, D, cons=None, Lc=None, lam=None):
    """Gradient and Hessian of ``Λ = ½ Σ s (d − D)² + Σ λ (l − L)`` (eqs 53, 59, 63, 77).

    ``springs`` / ``cons`` are rod indices. Returns (grad (N,), Hess (N,N) sparse, spring
    lengths d, constraint values c).
    """
    _, l, _ = rod_vectors(X, model.rod_nodes)
    H = expanded_rod_vectors(X, model.rod_nodes)
    d = l[springs]
    dD = d - D
    force = np.zeros(model.n_rods)          # s δD for springs, λ for constraints
    wg = np.zeros(model.n_rods)             # weights of ḡ_i
    wt = np.zeros(model.n_rods)             # weights of t̄_i
    np.add.at(force, springs, s * dD)
    np.add.at(wg, springs, s * D / d)
    np.add.at(wt, springs, s * dD / d)
    c = np.zeros(0)
    if cons is not None and cons.size:
        lc = l[cons]
        c = lc - Lc
        np.add.at(force, cons, lam)
        np.add.at(wg, cons, -lam / lc)
        np.add.at(wt, cons, lam / lc)
    grad = H @ force
    hess = (weighted_gram(X, model.rod_nodes, wg)
            + weighted_t(model.rod_nodes, model.n_nodes, model.dim, wt))
    return grad, hess, d, c


def _extent(model) -> float:
    return max(float(np.ptp(model.coords, axis=0).max()), float(model.lengths.max()))


def _check_step(model, what, step, k, report):
    """Refuse a non-finite or runaway Newton step (divergence)."""
    if not np.all(np.isfinite(step)) or np.abs(step).max(initial=0.0) > DIVERGENCE_STEPS * _extent(model):
        raise ConvergenceError(f"{model.source}: {what} diverged at iteration {k} ({report()})")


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


def _direct_newton(model, L, tol, max_iter, what="direct position problem") -> PositionResult:
    """Newton with α = 1 on φ of eq 40 from ``model.coords`` (eqs 50-51, 53, 59)."""
    n, dim = model.n_nodes, model.dim
    free = model.free_dofs
    if factorize(free_gram(model, np.arange(model.n_rods)), spd=True) is None:
        raise SingularStructureError(
            f"{model.source}: {what}: the model is a mechanism with these lengths set "
            f"(G of eq 32 is singular over the free DOFs; check `vgt`'s mobility)")
    x = model.coords.ravel().copy()
    rods = np.arange(model.n_rods)
    ones = np.ones(model.n_rods)
    scale = float(L.mean())
    hist = {"phi": [], "max_length_error": [], "step_norm": []}

    def report():
        return (f"phi = {hist['phi'][-1]:.3g}, max length error = "
                f"{hist['max_length_error'][-1]:.3g} m after {len(hist['step_norm'])} iterations")

    for k in range(max_iter + 1):
        X = x.reshape(n, dim)
        grad, hess, l, _ = _newton_terms(model, X, rods, ones, L)
        dL = l - L
        hist["phi"].append(0.5 * float(dL @ dL))
        hist["max_length_error"].append(float(np.abs(dL).max()))
        if hist["max_length_error"][-1] <= tol * scale:
            flipped = mirrored_components(model, model.coords, X)
            if flipped:
                raise ConvergenceError(
                    f"{model.source}: {what} jumped to the mirror-image assembly of component "
                    f"{flipped[0]!r} (the lengths are met, but on another branch): take smaller "
                    f"steps ({report()})")
            return PositionResult(X.copy(), l, True, k, hist["phi"][-1],
                                  hist["max_length_error"][-1], hist,
                                  f"converged in {k} iterations")
        if k == max_iter:
            break
        if k > 0 and hist["step_norm"][-1] <= 1e-3 * tol * scale:
            raise ConvergenceError(f"{model.source}: {what} stalled: the lengths cannot be "
                                   f"reached ({report()})")
        lu = factorize(hess[free][:, free])
        if lu is None:
            raise ConvergenceError(f"{model.source}: {what}: the Hessian (eq 59) became singular "
                                   f"at iteration {k + 1}: a singular position or lengths out of "
                                   f"reach ({report()})")
        step = lu.solve(-grad[free])
        _check_step(model, what, step, k + 1, report)
        x[free] += step
        hist["step_norm"].append(float(np.abs(step).max(initial=0.0)))
    raise ConvergenceError(f"{model.source}: {what} did not converge ({report()})")


def mirrored_components(model, X0: np.ndarray, X: np.ndarray) -> list[str]:
    """Components whose nodes at ``X`` are a mirror image of those at ``X0``.

    Rods fix lengths only, so Newton may land on the reflected assembly of a rigid component:
    the same lengths, the other branch. For a rigid motion the cross-covariance
    ``Σ (p − p̄)(q − q̄)ᵀ`` of a component's nodes has a positive determinant; a reflection
    makes it negative. Components whose nodes span less than the plane (2D) or space (3D)
    cannot be mirrored and are skipped.
    """
    comps = model.components
    if not comps:
        return []
    names = list(comps)
    pairs = np.array([(node, k) for k, name in enumerate(names)
                      for node in np.unique(model.rod_nodes[comps[name]])])
    node, group = pairs[:, 0], pairs[:, 1]
    count = np.bincount(group, minlength=len(names))[:, None]
    centre = lambda Y: Y[node] - (np.add.reduceat(Y[node], np.flatnonzero(  # noqa: E731
        np.r_[True, group[1:] != group[:-1]])) / count)[group]
    P, Q = centre(X0), centre(X)
    dim = model.dim
    C = np.zeros((len(names), dim, dim))
    np.add.at(C, group, P[:, :, None] * Q[:, None, :])
    S = np.zeros((len(names), dim, dim))
    np.add.at(S, group, P[:, :, None] * P[:, None, :])
    spread = np.linalg.det(S)
    size = np.einsum("kii->k", S) ** dim
    det = np.linalg.det(C)
    return [names[k] for k in np.flatnonzero((det < 0) & (spread > 1e-9 * size))]


def solve_direct(model, lengths: dict, tol: float = 1e-10, max_iter: int = 50) -> PositionResult:
    """Direct position problem: the configuration with the given actuator lengths (eqs 40-59).

    ``lengths`` maps actuator ids to lengths (m); every other rod keeps its current length.
    Starts from ``model.coords`` (nearest assembly branch). Converged when every rod length is
    within ``tol · ℓ`` of its target (ℓ: mean rod length). Raises SingularStructureError for a
    mechanism, ConvergenceError when the lengths cannot be reached, ModelError for a length
    that is not positive, outside the actuator's bounds, or given to a rod that is no actuator.
    """
    L = _set_lengths(model, lengths, model.lengths)
    return _direct_newton(model, L, tol, max_iter)


def solve_direct_sequence(model, settings: list, tol: float = 1e-10,
                          max_iter: int = 50, max_halvings: int = 4) -> SequenceResult:
    """Direct problems in succession; step j starts from step j−1's solution.

    ``settings[j]`` maps actuator ids to lengths; actuators not named keep their last length;
    the rigid lengths are those of ``model`` throughout (no drift). A step whose Newton run
    fails (no convergence, or a jump to a mirrored branch) is retried as 2, 4, … up to
    ``2**max_halvings`` equal sub-steps; the iterations of all sub-steps count for the step.
    A step that fails even so raises ConvergenceError naming the step, and stops.
    """
    L = model.lengths
    current = model
    steps = []
    for j, setting in enumerate(settings):
        target = _set_lengths(model, setting, L)
        what = f"direct position problem, step {j + 1} of {len(settings)}"
        result = _substepped(current, L, target, tol, max_iter, max_halvings, what)
        steps.append(result)
        L = target
        current = current.with_coords(result.x)
    nit = tuple(r.nit for r in steps)
    return SequenceResult(tuple(steps), nit, sum(nit))


def _substepped(model, L0, L1, tol, max_iter, max_halvings, what) -> PositionResult:
    """Reach lengths ``L1`` from the configuration of ``model`` (at ``L0``) in 1, 2, 4 … steps."""
    for h in range(max_halvings + 1):
        n_sub = 2 ** h
        current, nit = model, 0
        try:
            for k in range(1, n_sub + 1):
                L = L0 + (L1 - L0) * (k / n_sub)
                result = _direct_newton(current, L, tol, max_iter, what)
                current, nit = current.with_coords(result.x), nit + result.nit
        except ConvergenceError:
            if h == max_halvings:
                raise
        else:
            return replace(result, nit=nit, message=f"converged in {nit} iterations"
                           + (f" over {n_sub} sub-steps" if n_sub > 1 else ""))


# ---------------------------------------------------------------------------------------
# inverse position problem (eqs 60-79)
# ---------------------------------------------------------------------------------------

def _target_coords(model, targets: dict):
    """(coords with targets put in, fixed mask with target DOFs added)."""
    X = model.coords.copy()
    fixed = model.fixed.copy()
    for node, value in targets.items():
        k = model.node_index(node)
        value = np.asarray(value, dtype=float).ravel()
        if value.shape != (model.dim,) or not np.all(np.isfinite(value)):
            raise ModelError(f"{model.source}: target of node {node!r} needs {model.dim} finite "
                             f"coordinates")
        if model.fixed[k].any() and not np.allclose(value[model.fixed[k]], X[k, model.fixed[k]]):
            raise ModelError(f"{model.source}: target of node {node!r} moves a supported direction")
        X[k] = value
        fixed[k] = True
    return X, fixed


def _independent_rods(model, rods: np.ndarray, free: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Split rods into an independent set of constraints and the redundant rest.

    Column-pivoted QR of ``(∂c/∂x)ᵀ`` (eq 71, N_free × b, dense) at the model's geometry;
    above ``DENSE_MODE_LIMIT`` free DOFs the rods are taken as independent (not sought).
    """
    if free.size == 0:
        return rods[:0], rods
    if rods.size == 0 or free.size > DENSE_MODE_LIMIT:
        return rods, rods[:0]
    C_T = expanded_rod_vectors(model.coords, model.rod_nodes[rods]).tocsr()[free].toarray()
    R, piv = la.qr(C_T, mode="r", pivoting=True)
    diag = np.abs(np.diag(R))
    rank = int(np.sum(diag > RANK_TOL * max(diag.max(initial=0.0), 1e-300)))
    keep = np.sort(piv[:rank])
    return rods[keep], np.setdiff1d(rods, rods[keep])


class _Inverse:
    """One inverse problem: springs, constraints, eliminated DOFs and tolerances."""

    def __init__(self, model, targets, L_rigid=None, tol=1e-10, max_iter=50, what=None):
        self.model = model
        self.what = what or "inverse position problem"
        self.X0, fixed = _target_coords(model, targets)
        self.free = np.flatnonzero(~fixed.ravel())
        self.springs = model.rods_of_kind("actuator", "spring")
        self.rods = model.rods_of_kind("rod")
        self.L = model.lengths[self.rods] if L_rigid is None else np.asarray(L_rigid, float)
        self.D = model.lengths[self.springs]
        self.sigma = float(model.stiffness[self.springs].max()) if self.springs.size else 1.0
        self.s = model.stiffness[self.springs] / self.sigma
        self.cons, self.redundant = _independent_rods(model, self.rods, self.free)
        self.L_cons = self.L[np.searchsorted(self.rods, self.cons)]
        self.tol, self.max_iter = tol, max_iter
        self.ell = ell = float(self.L.mean()) if self.L.size else float(model.lengths.mean())
        self.eps = {"d_lambda": tol * self.sigma * ell, "constraint_sq": (tol * ell) ** 2,
                    "d_phi": tol * self.sigma * ell ** 2}
        self._check_fixed_rods(fixed)
        self._check_mechanism()

    # -- structure ---------------------------------------------------------------------
    def _check_fixed_rods(self, fixed):
        """A rigid rod between two supported / prescribed nodes must keep its length."""
        model = self.model
        held = self.rods[fixed[model.rod_nodes[self.rods]].all(axis=(1, 2))]
        if not held.size:
            return
        l = rod_vectors(self.X0, model.rod_nodes[held])[1]
        L = self.L[np.searchsorted(self.rods, held)]
        worst = int(np.argmax(np.abs(l - L)))
        if abs(l[worst] - L[worst]) > self.tol * self.ell:
            raise ConvergenceError(
                f"{model.source}: {self.what}: target out of reach: rod "
                f"{model.rod_ids[held[worst]]!r} joins two held nodes and would change length "
                f"from {L[worst]:.6g} to {l[worst]:.6g} m (no iteration taken)")

    def _check_mechanism(self):
        """Refuse a model whose springs and targets leave a free mode (B singular at x0)."""
        if self.free.size == 0:
            return
        B = self._bordered(sp.csr_matrix(weighted_gram(
            self.model.coords, self.model.rod_nodes[self.springs], self.s)), self.model.coords,
            self.cons)
        if factorize(B) is None:
            raise SingularStructureError(
                f"{self.model.source}: {self.what}: with these targets the springs and rods "
                f"leave a free mode, or rods are redundant (B of eq 74 is singular at the start)")

    def _bordered(self, hess, X, cons):
        """``B = [[∇²Λ_ff, Cᵀ], [C, 0]]`` of eq 74 over the free DOFs."""
        W = hess.tocsr()[self.free][:, self.free]
        C = expanded_rod_vectors(X, self.model.rod_nodes[cons]).tocsr()[self.free].T
        m = cons.size
        return sp.bmat([[W, C.T], [C, sp.csr_matrix((m, m))]], format="csc")

    # -- Newton ------------------------------------------------------------------------
    def newton(self, X, bounds: dict, lam0=None):
        """Newton on eq 69 from coordinates ``X`` with bound constraints {rod: length}."""
        model, free = self.model, self.free
        bound_rods = np.array(sorted(bounds), dtype=np.intp)
        cons = np.concatenate([self.cons, bound_rods])
        Lc = np.concatenate([self.L_cons, [bounds[i] for i in bound_rods]])
        checked = np.concatenate([self.rods, bound_rods])
        Lchk = np.concatenate([self.L, [bounds[i] for i in bound_rods]])
        lam = np.zeros(cons.size) if lam0 is None else np.array(lam0, dtype=float)
        x = X.ravel().copy()
        n, dim = model.n_nodes, model.dim
        hist = {"phi": [], "constraint_sq": [], "d_lambda": [], "step_norm": []}

        def evaluate(x):
            Xk = x.reshape(n, dim)
            terms = _newton_terms(model, Xk, self.springs, self.s, self.D, cons, Lc, lam)
            dD = terms[2] - self.D
            _, l, _ = rod_vectors(Xk, model.rod_nodes[checked])
            return terms, 0.5 * float(self.s @ dD ** 2), float(np.sum((l - Lchk) ** 2))

        def report():
            if not hist["phi"]:
                return "no step taken"
            return (f"sum of squared rod length errors = {hist['constraint_sq'][-1]:.3g} m², "
                    f"max multiplier change = {hist['d_lambda'][-1]:.3g}, "
                    f"phi = {hist['phi'][-1]:.3g} after {len(hist['phi'])} iterations")

        terms, phi, _ = evaluate(x)
        for k in range(1, self.max_iter + 1):
            grad, hess, _, c = terms
            lu = factorize(self._bordered(hess, x.reshape(n, dim), cons))
            if lu is None:
                raise ConvergenceError(
                    f"{model.source}: {self.what}: B (eq 74) became singular at iteration {k}: "
                    f"a target out of reach or a singular position ({report()})")
            dq = lu.solve(-np.concatenate([grad[free], c]))
            step, dlam = dq[:free.size], dq[free.size:]
            _check_step(model, self.what, step, k, report)
            x[free] += step
            lam = lam + dlam
            terms, phi_new, csq = evaluate(x)
            crit = {"d_lambda": self.sigma * float(np.abs(dlam).max(initial=0.0)),
                    "constraint_sq": csq, "d_phi": self.sigma * abs(phi_new - phi)}
            phi = phi_new
            hist["phi"].append(self.sigma * phi)
            hist["constraint_sq"].append(csq)
            hist["d_lambda"].append(crit["d_lambda"])
            hist["step_norm"].append(float(np.abs(step).max(initial=0.0)))
            met = {key: crit[key] < self.eps[key] for key in crit}
            if all(met.values()):
                return x.reshape(n, dim).copy(), lam, crit, k, hist
            if met["d_lambda"] and met["d_phi"] and hist["step_norm"][-1] < self.tol * self.ell:
                raise ConvergenceError(f"{model.source}: {self.what} stalled with rod lengths "
                                       f"still wrong: a target out of reach ({report()})")
        raise ConvergenceError(f"{model.source}: {self.what} did not converge in "
                               f"{self.max_iter} iterations ({report()})")

    def solve(self) -> InverseResult:
        """Newton, then the active set of actuator bounds until none is violated (see module)."""
        model = self.model
        lo, hi = model.min_length, model.max_length
        bounds: dict[int, float] = {}
        X, lam, nit = self.X0, None, 0
        hist_all = {"phi": [], "constraint_sq": [], "d_lambda": [], "step_norm": []}
        for _ in range(2 * self.springs.size + 1):
            X, lam, crit, k, hist = self.newton(X, bounds, lam)
            nit += k
            for key in hist_all:
                hist_all[key] += hist[key]
            l = rod_vectors(X, model.rod_nodes)[1]
            bound_rods = np.array(sorted(bounds), dtype=np.intp)
            lam_b = lam[self.cons.size:]
            wrong = [i for i, lb in zip(bound_rods, lam_b)
                     if (bounds[i] == lo[i] and lb > 0) or (bounds[i] == hi[i] and lb < 0)]
            tol_len = self.tol * self.ell
            act = model.rods_of_kind("actuator")
            new = {i: (lo[i] if l[i] < lo[i] else hi[i]) for i in act
                   if i not in bounds and (l[i] < lo[i] - tol_len or l[i] > hi[i] + tol_len)}
            if not wrong and not new:
                return self._result(X, l, lam, crit, nit, bounds, hist_all)
            carried = dict(zip(bound_rods.tolist(), lam_b))
            for i in wrong:
                del bounds[i]
            bounds.update(new)
            lam = np.concatenate([lam[:self.cons.size],
                                  [carried.get(i, 0.0) for i in sorted(bounds)]])
        raise ConvergenceError(f"{model.source}: {self.what}: the actuator bounds did not settle "
                               f"(active: {', '.join(model.rod_ids[i] for i in bounds)})")

    def _result(self, X, l, lam, crit, nit, bounds, hist) -> InverseResult:
        model = self.model
        ids = model.rod_ids
        lam_rods = np.zeros(model.n_rods)
        lam_rods[self.cons] = self.sigma * lam[:self.cons.size]
        bound_rods = sorted(bounds)
        dD = l[self.springs] - self.D
        return InverseResult(
            x=X, lengths=l,
            actuator_lengths={ids[i]: float(l[i]) for i in model.rods_of_kind("actuator")},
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
    return _Inverse(model, targets, tol=tol, max_iter=max_iter).solve()


def solve_inverse_sequence(model, targets: list, tol: float = 1e-10,
                           max_iter: int = 50) -> SequenceResult:
    """Inverse problems in succession; step j starts from step j−1's solution.

    At each step the springs' nominal lengths ``D_i`` are their lengths at the previous
    solution (each step minimizes the actuator movement from the last position) and the
    multipliers restart at 0 (with ``D`` reset no spring is loaded); the rigid lengths are
    those of ``model`` throughout. A failing step raises ConvergenceError naming the step.
    """
    L = model.lengths[model.rods_of_kind("rod")]
    current = model
    steps = []
    for j, target in enumerate(targets):
        what = f"inverse position problem, step {j + 1} of {len(targets)}"
        result = _Inverse(current, target, L_rigid=L, tol=tol, max_iter=max_iter, what=what).solve()
        steps.append(result)
        current = current.with_coords(result.x)
    nit = tuple(r.nit for r in steps)
    return SequenceResult(tuple(steps), nit, sum(nit))
