"""The direct position problem (eqs 40-59), solved by Newton's method.

Given lengths for some actuators, find the configuration in which every rod has its length
``L_i``: the given one for the set actuators, the current length for every other rod (rigid
rods, springs, actuators not set). Newton (eqs 50-51) on ``φ = ½ Σ (l_i − L_i)²`` (eq 40),
gradient ``Σ δL_i h_i`` (eq 53) and Hessian ``Σ l_i⁻¹ (L_i ḡ_i + δL_i t̄_i)`` (eq 59),
supports eliminated, started from the model's current geometry (so it finds the assembly
branch nearest to it). Converged when ``max |l_i − L_i| ≤ tol · ℓ`` (ℓ: mean rod length;
never below the round-off of lengths computed from the coordinates, :data:`ROUND_OFF` ·
``max |x|``); this implies the paper's criterion for the direct problem,
``|φ_k − φ_{k−1}| < ε3`` (eq 79).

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

*Lean path* (up to :data:`~vgtcore.position.lean.LEAN_LIMIT` free DOFs, e.g. the 16-DOF
VGTs of the paper): the problem steps by Gauss–Newton with the second-order term of the
lengths (``_Direct.accelerated``, eq 36 along the step): cubic convergence, about two
iterations per warm-started step of a sequence instead of four, the same solutions as eq-59
Newton; far from the solution the Gauss–Newton part is the safeguard, as above.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..errors import ConvergenceError, ModelError, SingularStructureError
from ..linalg import Cholesky, factorize
from .assembly import Assembly, local_terms, newton_terms, rod_weights
from .lean import lean_rods
from .mirror import Mirror
from .reach import continue_direct
from .results import PositionResult, SequenceResult, failure_reason
from .steps import check_step, model_extent

#: longest step of the direct problem, as a fraction of the model's extent (max-norm)
STEP_CAP = 0.5
#: largest relative length error ``|δL_i| / l_i`` at which the direct problem steps with eq 59
NEWTON_RANGE = 1e-2
#: lengths are met to no better than this many ulps of the largest coordinate (round-off)
ROUND_OFF = 2 * np.finfo(float).eps
#: largest ratio of the second-order to the first-order part of an accelerated step
ACCEL_LIMIT = 0.75


def _reporter(hist: dict):
    """``report()``: the state of a direct-problem iteration, for error messages."""
    def report():
        return (f"phi = {hist['phi'][-1]:.3g}, max length error = "
                f"{hist['max_length_error'][-1]:.3g} m after {len(hist['step_norm'])} iterations")
    return report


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
        self.extent = model_extent(model)
        self.cap = STEP_CAP * self.extent
        self.mirror = Mirror(model, model.coords)
        self.lean = lean_rods(model, self.free)
        if self.lean is not None:               # the lean path (see accelerated)
            self.lean.fix(model.coords)
            J = self.lean.jacobian(*self.lean.lengths(model.coords.reshape(-1)[self.free]))[1]
            regular = self.free.size > 0 and Cholesky.of(J.T @ J) is not None
        else:
            self.asm = Assembly(model, self.free)
            gbar = local_terms(model.coords, model.rod_nodes)[2]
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
        weights = rod_weights(local[0], self.rods, 1.0, L)
        near = np.abs(weights[2]).max() <= NEWTON_RANGE          # w_t = δL/l (eq 59)
        choices = [(False, weights)] if near else []
        choices.append((True, (weights[0], np.ones(L.size), np.zeros(L.size))))   # G
        for safeguarded, w in choices:
            grad, hess = newton_terms(self.asm, local, w)
            factor = factorize(hess, spd=True)
            if factor is not None:
                step = factor.solve(-grad)     # shortened to STEP_CAP · extent (max-norm)
                return step * (self.cap / np.abs(step).max(initial=self.cap)), safeguarded
        return None, True

    def newton(self, X0: np.ndarray, L, tol, max_iter, what) -> PositionResult:
        """Newton on φ of eq 40 from ``X0`` (eqs 50-51, 53, 59, safeguarded: see module);
        on the lean path (:func:`~vgtcore.position.lean.lean_rods`) :meth:`accelerated`."""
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
            local = local_terms(X, model.rod_nodes)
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
            hist["step_norm"].append(check_step(model, self.extent, what, step, k + 1, report))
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
        return PositionResult(X, l, k, hist["phi"][-1], hist["max_length_error"][-1], hist,
                              f"converged in {k} iterations")

    def _check_stall(self, hist, k, step_floor, what, report):
        """A step of at most 1e-3 · ``step_floor`` (tol · ℓ) without convergence: a stall."""
        if k > 0 and hist["step_norm"][-1] <= 1e-3 * step_floor:
            raise ConvergenceError(f"{self.model.source}: {what} stalled: the lengths cannot be "
                                   f"reached ({report()})")

    def accelerated(self, X0: np.ndarray, L, tol, max_iter, what) -> PositionResult:
        """Gauss–Newton with the second-order term of the lengths, on the lean path.

        The step meets the lengths to second order along it: ``δ = δ₁ + δ₂`` with
        ``G δ₁ = −Σ δL_i h_i`` (``G = JᵀJ``, eqs 32, 53) and ``G δ₂ = −½ Σ κ_i h_i``, ``κ_i``
        the second derivative of ``l_i`` along ``δ₁`` (:meth:`Rods.curvature`, eq 36): one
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
            factor = Cholesky.of(J.T @ J)
            if factor is None:
                raise ConvergenceError(f"{model.source}: {what}: G (eq 32) became singular at "
                                       f"iteration {k + 1}: a singular position or lengths out "
                                       f"of reach ({report()})")
            step = factor.solve(J.T @ dL)                                   # −δ₁
            second = 0.5 * factor.solve(J.T @ rods.curvature(c, l, step))
            norm = float(np.abs(step).max())
            accelerated = float(np.abs(second).max()) <= ACCEL_LIMIT * norm
            if accelerated:
                step += second                                               # −δ₁ − δ₂
                norm = float(np.abs(step).max())
            if norm > self.cap:
                step *= self.cap / norm
            hist["step_norm"].append(check_step(model, self.extent, what, step, k + 1, report))
            hist["accelerated"].append(accelerated)
            z = z - step
        raise ConvergenceError(f"{model.source}: {what} did not converge ({report()})")


def solve_direct(model, lengths: dict, tol: float = 1e-10, max_iter: int = 50) -> PositionResult:
    """Direct position problem: the configuration with the given actuator lengths (eqs 40-59).

    ``lengths`` maps actuator ids to lengths (m); every other rod keeps its current length.
    Starts from ``model.coords`` (nearest assembly branch); Newton with the safeguarded
    Hessian of the module docstring; when that fails, continuation from the current lengths
    (:mod:`vgtcore.position.reach`). Converged when every rod length is within ``tol · ℓ``
    of its target (ℓ: mean rod length). Raises SingularStructureError for a mechanism,
    ConvergenceError when the lengths cannot be reached (naming the setting and the closest
    lengths the assembly reaches), ModelError for a length that is not positive, outside the
    actuator's bounds, or given to a rod that is no actuator.
    """
    L = _set_lengths(model, lengths, model.lengths)
    what = "direct position problem"
    direct = _Direct(model, what)
    try:
        return direct.newton(model.coords, L, tol, max_iter, what)
    except ConvergenceError as exc:
        return continue_direct(direct, model.coords, model.lengths, L, tol, max_iter, what, exc)


def solve_direct_sequence(model, settings: list, tol: float = 1e-10, max_iter: int = 50,
                          max_halvings: int = 4, skip_unreachable: bool = False) -> SequenceResult:
    """Direct problems in succession; step j starts from step j−1's solution.

    ``settings[j]`` maps actuator ids to lengths; actuators not named keep their last
    requested length; the rigid lengths are those of ``model`` throughout (no drift). The
    mechanism check is done once, at ``model``'s geometry. A step whose Newton run fails (no
    convergence, or a jump to a mirrored branch) is retried as 2, 4, … up to
    ``2**max_halvings`` equal sub-steps, then by continuation (:mod:`vgtcore.position.reach`);
    the iterations of all sub-steps count for the step. A step that fails even so raises
    ConvergenceError naming the step, the setting out of reach and where the assembly stops,
    and stops — unless ``skip_unreachable``: then it is tried once more from the model's own
    geometry, and if that fails too its reason (the continuation's "… is out of reach: the
    assembly stops at …") goes into ``SequenceResult.skipped`` and the next step starts from
    the last solved one (so every setting is probed, whatever fails before it).
    """
    direct = _Direct(model)
    requested = model.lengths
    L, X = requested, model.coords
    steps, skipped = [], {}
    for j, setting in enumerate(settings):
        requested = _set_lengths(model, setting, requested)
        what = f"direct position problem, step {j + 1} of {len(settings)}"
        try:
            result = _substepped(direct, X, L, requested, tol, max_iter, max_halvings, what)
        except ConvergenceError:
            if not skip_unreachable:
                raise
            try:
                result = _substepped(direct, model.coords, model.lengths, requested, tol,
                                     max_iter, max_halvings, what)
            except ConvergenceError as exc:
                skipped[j] = failure_reason(exc, model, what)
                continue
        steps.append(result)
        L, X = requested, result.x
    nit = tuple(r.nit for r in steps)
    return SequenceResult(tuple(steps), nit, sum(nit), skipped)


class DirectProblem:
    """Direct problems (eqs 40-59) on one model, set up and checked once, each solved from a
    start of the caller's choosing (a nearby configuration already solved).

    ``solve(lengths, start)`` reaches the rod lengths of ``model`` with the given actuator
    lengths put in (actuators not named: their length in ``model``) from the coordinates
    ``start`` (default: the model's geometry), in 1, 2, 4 … sub-steps from the lengths at
    ``start`` as :func:`solve_direct_sequence` does. The mirror-image test is against the
    model's geometry, whatever the start. Raises SingularStructureError for a mechanism
    (once, here), ConvergenceError when the lengths cannot be reached from ``start``.
    """

    def __init__(self, model, tol: float = 1e-10, max_iter: int = 50, max_halvings: int = 4):
        self.model = model
        self.tol, self.max_iter, self.max_halvings = tol, max_iter, max_halvings
        self._direct = _Direct(model)

    def solve(self, lengths: dict, start=None,
              what: str = "direct position problem") -> PositionResult:
        model = self.model
        X = model.coords if start is None else np.asarray(start, dtype=float)
        L0 = local_terms(X, model.rod_nodes)[0]
        target = _set_lengths(model, lengths, model.lengths)
        return _substepped(self._direct, X, L0, target, self.tol, self.max_iter,
                           self.max_halvings, what)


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
        except ConvergenceError as exc:
            if h == max_halvings:
                return continue_direct(direct, X, L0, L1, tol, max_iter, what, exc)
        else:
            if n_sub == 1:
                return result
            return replace(result, nit=nit,
                           message=f"converged in {nit} iterations over {n_sub} sub-steps")

