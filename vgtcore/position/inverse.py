"""The inverse position problem (eqs 60-79), solved by Newton's method.

Prescribe the coordinates of some nodes (targets); the actuators and springs become springs
of stiffness ``s_i`` (``model.stiffness``) and nominal length ``D_i`` = their current length;
the rigid rods (kind "rod") keep ``l_i = L_i`` as constraints with multipliers ``λ_i``
(eq 39, 60). The target nodes are moved to their targets at once and eliminated like
supports. Newton (eq 78) on the bordered symmetric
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

*Lean path* (up to :data:`~vgtcore.position.lean.LEAN_LIMIT` free DOFs): the same Newton
iterates of eq 78 from the dense Jacobian (``B`` filled in place, LAPACK's LU).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as la

from ..errors import ConvergenceError, ModelError, SingularStructureError
from ..geometry import expanded_rod_vectors, rod_vectors
from ..linalg import LU, factorize
from ..statics import DENSE_MODE_LIMIT
from .assembly import Assembly, local_terms, newton_terms, rod_weights
from .lean import lean_rods
from .reach import inverse_reach
from .results import InverseResult, SequenceResult, failure_reason
from .steps import check_step, model_extent

#: relative pivot below which a constraint row is dependent in the rank-revealing QR
RANK_TOL = 1e-10


def _inverse_reporter(hist: dict):
    """``report()``: the state of an inverse-problem iteration, for error messages."""
    def report():
        if not hist["phi"]:
            return "no step taken"
        return (f"sum of squared rod length errors = {hist['constraint_sq'][-1]:.3g} m², "
                f"max multiplier change = {hist['d_lambda'][-1]:.3g}, "
                f"phi = {hist['phi'][-1]:.3g} after {len(hist['phi'])} iterations")
    return report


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
        self.extent = model_extent(model)
        self._assemblies = {}
        self.lean = lean_rods(model, self.free)
        self.s_rod = np.zeros(model.n_rods)
        self.s_rod[self.springs] = self.s
        self._check_mechanism(X, what)

    # -- structure ---------------------------------------------------------------------
    def _assembly(self, bound_rods: np.ndarray) -> Assembly:
        """The assembly bordered by the independent rods and the actuators held at bounds."""
        key = tuple(bound_rods.tolist())
        if key not in self._assemblies:
            self._assemblies[key] = Assembly(self.model, self.free,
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
            factor = LU.of(B)
        else:
            local = local_terms(X, self.model.rod_nodes)
            D = local[0][self.springs]
            weights = rod_weights(local[0], self.springs, self.s, D, self.cons,
                                  np.zeros(self.cons.size))
            B = newton_terms(self._assembly(np.zeros(0, dtype=np.intp)), local, weights)[1]
            factor = factorize(B)
        if factor is None:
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

        local = local_terms(X, model.rod_nodes)
        phi = 0.5 * float(self.s @ (local[0][self.springs] - D) ** 2)
        for k in range(1, self.max_iter + 1):
            grad, B = newton_terms(asm, local, rod_weights(local[0], self.springs, self.s, D,
                                                           cons, lam))
            factor = factorize(B)
            if factor is None:
                raise ConvergenceError(
                    f"{model.source}: {what}: B (eq 74) became singular at iteration {k}: "
                    f"a target out of reach or a singular position ({report()})")
            dq = factor.solve(-np.concatenate([grad, local[0][cons] - Lc]))
            step, dlam = dq[:free.size], dq[free.size:]
            norm = check_step(model, self.extent, what, step, k, report)
            x[free] += step
            lam = lam + dlam
            local = local_terms(X, model.rod_nodes)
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
        """:meth:`newton` on the lean path (:class:`Rods`): the same iterates, with the
        gradient (eq 63) ``Jᵀ f`` and the Hessian (eq 77) ``Jᵀ diag(w_g) J + Σ w_t A_iᵀ A_i``
        (``t̄_i = A_iᵀ A_i`` over the free DOFs) from the dense Jacobian, ``B`` (eq 74) filled
        in place and solved by LAPACK's LU. Per rod, with ``f`` the force of ``rod_weights``:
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
            factor, dq = LU.with_solution(B, np.concatenate([-grad, Lc - l[cons]]))
            if factor is None:
                raise ConvergenceError(
                    f"{model.source}: {what}: B (eq 74) became singular at iteration {k}: "
                    f"a target out of reach or a singular position ({report()})")
            step, dlam = dq[:n], dq[n:]
            norm = check_step(model, self.extent, what, step, k, report)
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
            nit=nit, phi=0.5 * self.sigma * float(self.s @ dD ** 2),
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
    free mode, ConvergenceError when a target is out of reach (naming the closest point on
    the way to it that the assembly reaches, :mod:`vgtcore.position.reach`).
    """
    X = _target_coords(model, model.coords, targets)  # the targets checked before the set-up
    inverse = _Inverse(model, model.coords, _held_nodes(model, targets), tol=tol,
                       max_iter=max_iter)
    return _solved(inverse, model.coords, X, targets, "inverse position problem")


def _solved(inverse, coords, X, targets, what) -> InverseResult:
    """``inverse.solve`` from ``coords``; a failure is diagnosed by continuation along the
    straight line to the targets (``X``: coords with the targets put in)."""
    inverse._check_held_rods(X, what)                 # refused at once, with its own reason
    try:
        return inverse.solve(coords, targets, what)
    except ConvergenceError as exc:
        inverse_reach(inverse, coords, targets, what, exc)


def solve_inverse_sequence(model, targets: list, tol: float = 1e-10, max_iter: int = 50,
                           skip_unreachable: bool = False) -> SequenceResult:
    """Inverse problems in succession; step j starts from step j−1's solution.

    At each step the springs' nominal lengths ``D_i`` are their lengths at the previous
    solution (each step minimizes the actuator movement from the last position) and the
    multipliers restart at 0 (with ``D`` reset no spring is loaded); the rigid lengths are
    those of ``model`` throughout. The set-up and checks of ``_Inverse`` are done once
    per set of target nodes, at the first step that uses it. A failing step raises
    ConvergenceError naming the step — unless ``skip_unreachable``: then it is tried once
    more from the model's own geometry, and if that fails too (or the targets leave a free
    mode) its reason goes into ``SequenceResult.skipped`` and the next step starts from the
    last solved one.
    """
    L = model.lengths[model.rods_of_kind("rod")]
    X = model.coords
    structures = {}
    steps, skipped = [], {}
    for j, target in enumerate(targets):
        what = f"inverse position problem, step {j + 1} of {len(targets)}"
        held = _held_nodes(model, target)
        try:
            if held not in structures:
                _target_coords(model, X, target)
                structures[held] = _Inverse(model, X, held, L_rigid=L, tol=tol,
                                            max_iter=max_iter, what=what)
            result = _solve_step(structures[held], X, model.coords, target, what,
                                 skip_unreachable)
        except (ConvergenceError, SingularStructureError) as exc:
            if not skip_unreachable:
                raise
            skipped[j] = failure_reason(exc, model, what)
            continue
        steps.append(result)
        X = result.x
    nit = tuple(r.nit for r in steps)
    return SequenceResult(tuple(steps), nit, sum(nit), skipped)


def _solve_step(inverse, X, home, target, what, retry: bool) -> InverseResult:
    """One step of a sequence from ``X``; with ``retry``, from ``home`` when that fails."""
    model = inverse.model
    try:
        return _solved(inverse, X, _target_coords(model, X, target), target, what)
    except ConvergenceError:
        if not retry:
            raise
        return _solved(inverse, home, _target_coords(model, home, target), target, what)
