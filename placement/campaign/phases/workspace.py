"""β of given placements anywhere in the actuator box, and its local maximization.

A placement S is judged at the configurations of a scenario set, but its promise is the worst
case over every configuration the VGT can take. At actuator lengths q of the box
(:class:`~placement.campaign.study.designs.ActuatorBox`) :class:`Workspace` evaluates
``β_l(S; q)`` for every load set l:

1. the direct position problem (eqs 40-59) at q, on the reduced model when there is one,
   warm-started from a nearby solved configuration
   (:class:`vgtcore.position.DirectProblem`), then the full model placed by its components'
   rigid transforms;
2. K assembled and factorized there (eq 1; a singular K — a singular position — is a point
   that cannot be used, like a setting out of reach);
3. the fast form (Φ_SS, g_S, 2V) over the rods of S only (u solves, eqs 22-27, 28-30 or
   2-27 by objective) and β from the placement objective of ``placement.search`` (eq 27,
   the same semidefinite reduction the search uses).

:func:`maximize` climbs ``β_l(S; q)`` of one load set l from a start by L-BFGS-B
(``scipy.optimize.minimize``) inside the box, in unit coordinates z ∈ [0, 1]^d. The max over
the load sets has kinks where two of them cross; each β_l is smooth wherever the direct
problem is, and ``max_q max_l β_l = max_l max_q β_l``, so each start maximizes one load set.

*Gradients* are central differences of the direct problem: ``∂β_l/∂z_i ≈ (β_l(z + h e_i) −
β_l(z − h e_i)) / 2h`` with h = :data:`STEP` (one-sided at a face of the box or where a
neighbour cannot be assembled), each neighbour warm-started from the centre's solution (a
step of h · (stroke) in one actuator: one or two Newton iterations). The solves are converged
to :data:`TOL` (relative to the mean rod length) so that the differences are not round-off:
with h = 1e-4 of the box, an error of 1e-12 in the coordinates moves a difference quotient
by about 1e-8. A point where the direct problem fails or K is singular counts as worse than
any (−β = +1) with a zero gradient, so the line search backs off from the edge of the
workspace; the best point ever evaluated (centre or neighbour) is what the maximization
returns, whatever the optimizer's last word.

Counters: ``direct_solves`` (position problems solved, failures included) and
``evaluations`` (placement × configuration evaluations of β). BLAS runs on one thread, so
that a maximization gives the same numbers in any worker.
"""

from __future__ import annotations

import time

import numpy as np
from scipy.optimize import minimize
from threadpoolctl import threadpool_limits

from vgtcore.errors import ConvergenceError, SingularStructureError
from vgtcore.correction.influence import Influence
from vgtcore.position import DirectProblem
from vgtcore.reduced import ReducedPair
from vgtcore.statics import Statics

from placement.search.objective.batched import Objective
from placement.search.scenarios import ScenarioSet

#: finite-difference step in unit coordinates of the box
STEP = 1e-4
#: convergence tolerance of the direct problems (relative to the mean rod length)
TOL = 1e-12
#: L-BFGS-B: stop when the largest projected gradient entry is below this (unit coordinates)
GTOL = 1e-7
#: what a point that cannot be assembled counts as, in −β (worse than any β ∈ [0, 1])
UNUSABLE = 1.0


class Unusable(Exception):
    """A point of the box that cannot be used: out of reach, or a singular position."""


class Workspace:
    """Evaluate placements anywhere in the study's actuator box (module docstring).

    ``study``: the campaign's :class:`~placement.campaign.study.types.Study` (model, reduced
    model, load sets, objective, box); ``rods``: model indices of the candidate rods (the
    scenario set's ``rod_indices``), to which placements' positions refer.
    """

    def __init__(self, study, rods):
        self.model, self.loads, self.objective = study.model, study.loads, study.objective
        self.box = study.configurations.box
        self.solver = study.solver_model
        self.direct = DirectProblem(self.solver, tol=TOL)
        self.pair = ReducedPair(self.model, study.reduced) if study.reduced is not None else None
        self.rods = np.asarray(rods, dtype=np.intp)
        self.direct_solves = 0
        self.evaluations = 0

    def solve(self, lengths, start, retry: bool = False) -> tuple[np.ndarray, np.ndarray, int,
                                                                  float]:
        """(solver coordinates, full coordinates, Newton iterations, rigid-fit residual) at
        lengths (d,) of the box's actuators, from solver coordinates ``start`` (with
        ``retry``, from the model's own geometry when that fails); raises :class:`Unusable`
        when they cannot be reached. Lengths a round-off outside the box are taken at its
        faces."""
        self.direct_solves += 1
        lengths = np.clip(lengths, self.box.lower, self.box.upper)
        try:
            solved = self.direct.solve(self.box.setting(lengths), start)
        except ConvergenceError as exc:
            if not retry:
                raise Unusable(str(exc)) from None
            return self.solve(lengths, None)
        if self.pair is None:
            return solved.x, solved.x, solved.nit, 0.0
        placed = self.pair.place(solved.x)
        return solved.x, placed.x, solved.nit, placed.max_residual

    def beta(self, coords, placements) -> np.ndarray:
        """β (P, L) of placements (a sequence of P position arrays, any u) at the full-model
        configuration ``coords``; raises :class:`Unusable` at a singular position."""
        conf = self.model.with_coords(coords)
        try:
            statics = Statics(conf)
        except SingularStructureError as exc:
            raise Unusable(str(exc)) from None
        union = np.unique(np.concatenate([np.asarray(p, dtype=np.intp) for p in placements]))
        forces = {ls.name: ls.vector(conf) for ls in self.loads}
        form = Influence(statics, self.rods[union], forces).form(self.objective)
        ids = tuple(self.model.rod_ids[i] for i in self.rods[union])
        one = ScenarioSet(objective=self.objective, Phi=form.Phi[None], g=form.g[None],
                          twoV=form.twoV[None], configurations=("q",), loads=tuple(forces),
                          candidates=ids, rod_indices=self.rods[union],
                          components=tuple(self.model.component[i] for i in self.rods[union]))
        objective = Objective(one, "max")
        out = np.empty((len(placements), len(forces)))
        for k, positions in enumerate(placements):
            X = np.searchsorted(union, np.asarray(positions, dtype=np.intp))[None, :]
            out[k] = objective.beta(X)[0, 0]
        self.evaluations += len(placements)
        return out


def maximize(study, rods, positions, load: int, z0, start, iterations: int) -> dict:
    """Local maximum of β_load(S; q) from unit point ``z0`` (solver coordinates ``start``).

    Returns the best point evaluated: ``z`` (unit), ``lengths``, ``value`` (max over the load
    sets there), ``beta`` (L,), ``solver_x``, ``x`` (full model), ``nit`` and
    ``rigid_fit_residual``; and the counters ``direct_solves``, ``evaluations``,
    ``seconds`` and the optimizer's ``message``. A joblib task (module-level, one BLAS
    thread).
    """
    started = time.perf_counter()
    with threadpool_limits(limits=1, user_api="blas"):
        ws = Workspace(study, rods)
        climb = _Climb(ws, np.asarray(positions, dtype=np.intp), load, start)
        d = ws.box.dim
        res = minimize(climb.fun, np.clip(np.asarray(z0, dtype=float), 0.0, 1.0), jac=True,
                       method="L-BFGS-B", bounds=[(0.0, 1.0)] * d,
                       options={"maxiter": iterations, "gtol": GTOL})
    best = dict(climb.best)
    best.update(direct_solves=ws.direct_solves, evaluations=ws.evaluations,
                seconds=time.perf_counter() - started, message=str(res.message))
    return best


class _Climb:
    """−β_load and its central-difference gradient in unit coordinates; keeps the best point
    evaluated and the last centre's solution (the warm start of the next points)."""

    def __init__(self, ws: Workspace, positions: np.ndarray, load: int, start):
        self.ws, self.positions, self.load = ws, positions, load
        self.centre = np.asarray(start, dtype=float)
        self.best = {"value": -np.inf}

    def at(self, z: np.ndarray, start):
        """(β (L,), solver coordinates) at unit point z, or None where it cannot be used."""
        ws = self.ws
        lengths = ws.box.lengths(z)
        try:
            xs, x, nit, residual = ws.solve(lengths, start)
            beta = ws.beta(x, [self.positions])[0]
        except Unusable:
            return None
        if beta.max() > self.best["value"]:
            self.best = {"z": z.copy(), "lengths": lengths, "value": float(beta.max()),
                         "beta": beta, "solver_x": xs, "x": x, "nit": nit,
                         "rigid_fit_residual": residual}
        return beta, xs

    def fun(self, z: np.ndarray):
        here = self.at(z, self.centre)
        if here is None:
            return UNUSABLE, np.zeros_like(z)
        beta, xs = here
        self.centre = xs
        value = beta[self.load]
        grad = np.zeros_like(z)
        for i in range(z.size):
            up, down = z.copy(), z.copy()
            up[i], down[i] = min(z[i] + STEP, 1.0), max(z[i] - STEP, 0.0)
            hi = self.at(up, xs) if up[i] > z[i] else None
            lo = self.at(down, xs) if down[i] < z[i] else None
            top = (hi[0][self.load], up[i]) if hi is not None else (value, z[i])
            bottom = (lo[0][self.load], down[i]) if lo is not None else (value, z[i])
            if top[1] > bottom[1]:
                grad[i] = (top[0] - bottom[0]) / (top[1] - bottom[1])
        return -value, -grad


def evaluate_points(study, rods, placements, lengths, start, keep: bool = False) -> dict:
    """β of ``placements`` at a chain of points ``lengths`` (n, d), each solved from the last
    one reached (the first from solver coordinates ``start``), or else from the model's own
    geometry. Returns ``beta`` (n, P, L), NaN where a point cannot be used, ``usable`` (n,),
    the counters and, with ``keep``, ``solver_x`` (n, …) the solver coordinates (NaN where
    unusable). A joblib task."""
    started = time.perf_counter()
    with threadpool_limits(limits=1, user_api="blas"):
        ws = Workspace(study, rods)
        beta = np.full((len(lengths), len(placements), len(study.loads)), np.nan)
        usable = np.zeros(len(lengths), dtype=bool)
        coords = np.full((len(lengths), *ws.solver.coords.shape), np.nan)
        here = None if start is None else np.asarray(start, dtype=float)
        for k, q in enumerate(np.asarray(lengths, dtype=float)):
            try:
                xs, x, _, _ = ws.solve(q, here, retry=True)
                beta[k] = ws.beta(x, placements)
            except Unusable:
                continue
            usable[k], here, coords[k] = True, xs, xs
    out = {"beta": beta, "usable": usable, "direct_solves": ws.direct_solves,
           "evaluations": ws.evaluations, "seconds": time.perf_counter() - started}
    if keep:
        out["solver_x"] = coords
    return out
