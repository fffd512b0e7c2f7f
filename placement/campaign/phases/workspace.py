"""The value of given placements anywhere in the actuator box, and its local maximization.

A placement S is judged at the configurations of a scenario set, but its promise is the worst
case over every configuration the VGT can take. At actuator lengths q of the box
(:class:`~placement.campaign.study.designs.ActuatorBox`) :class:`Workspace` evaluates the
value the search minimizes, configuration by configuration, there:

1. the direct position problem (eqs 40-59) at q, on the reduced model when there is one,
   warm-started from a nearby solved configuration
   (:class:`vgtcore.position.DirectProblem`), then the full model placed by its components'
   rigid transforms;
2. the one-configuration scenario set at q, built exactly as the precompute builds every
   configuration of the study (:func:`placement.search.scenarios.build_scenarios`: K
   factorized, eq 1 — a singular K, a singular position, is a point that cannot be used, like
   a setting out of reach —, the fast form over the rods of S only, eqs 22-27, 28-30 or 2-27
   by objective, a random load set's error columns, the force bounds of the study's limits);
3. the placement objective of ``placement.search`` on it, with the study's ``robust`` and
   ``measure`` (:class:`~placement.search.objective.batched.Objective`: the same semidefinite
   reduction, pooled random sets, box QPs where a limit binds, one-failure downdates).

So there is one definition of the value: at a configuration of the scenario set it is what
the search's objective has there, and ``value(S) = max_q value(S; q)`` is the search's
objective over the whole box (the aggregate is the worst case, which refinement needs).

The value at q is the largest of its *pieces* (:func:`value_pieces`): the measure (β, or the
residual) of load set l with link k of S lost, for every lost link k under ``robust =
"one-failure"`` (one piece per load set intact). :func:`maximize` climbs one piece from a
start by L-BFGS-B (``scipy.optimize.minimize``) inside the box, in unit coordinates
z ∈ [0, 1]^d. The max over the pieces has kinks where two of them cross; each piece is smooth
wherever the direct problem is (a force limit that starts or stops binding is a kink of its
own), and ``max_q max_p = max_p max_q``, so each start climbs one piece. A residual is
climbed relative to its value at the start (L-BFGS-B's tolerances are absolute, made for a
β of order 1).

*Gradients* are central differences of the direct problem: ``∂p/∂z_i ≈ (p(z + h e_i) −
p(z − h e_i)) / 2h`` of the climbed piece p with h = :data:`STEP` (one-sided at a face of the
box or where a neighbour cannot be assembled), each neighbour warm-started from the centre's
solution (a step of h · (stroke) in one actuator: one or two Newton iterations); the centre
and its neighbours are evaluated together, in one scenario set (so the neighbours are solved
before the centre's K is known to be regular). The solves are converged
to :data:`TOL` (relative to the mean rod length) so that the differences are not round-off:
with h = 1e-4 of the box, an error of 1e-12 in the coordinates moves a difference quotient
by about 1e-8. A point where the direct problem fails or K is singular counts as worse than
any (−p = +1) with a zero gradient, so the line search backs off from the edge of the
workspace; the best point ever evaluated (centre or neighbour) is what the maximization
returns, whatever the optimizer's last word.

Counters: ``direct_solves`` (position problems solved, failures included) and
``evaluations`` (placement × configuration evaluations of the value). BLAS runs on one
thread, so that a maximization gives the same numbers in any worker.
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np
from scipy.optimize import minimize

from placement.campaign.phases.precompute import monte_carlo_sample
from placement.parallel import one_blas_thread
from placement.search.objective.batched import Objective
from placement.search.scenarios import ScenarioSet, build_scenarios
from vgtcore.errors import ConvergenceError, SingularStructureError
from vgtcore.position import DirectProblem
from vgtcore.reduced import ReducedPair

#: finite-difference step in unit coordinates of the box
STEP = 1e-4
#: convergence tolerance of the direct problems (relative to the mean rod length)
TOL = 1e-12
#: L-BFGS-B: stop when the largest projected gradient entry is below this (unit coordinates)
GTOL = 1e-7
#: what a point that cannot be assembled counts as, in −β (worse than any β ∈ [0, 1], and
#: than any residual relative to a start)
UNUSABLE = 1.0
#: the lost link of an intact piece
INTACT = -1


class Unusable(Exception):
    """A point of the box that cannot be used: out of reach, or a singular position."""


class Workspace:
    """Evaluate placements anywhere in the study's actuator box (module docstring).

    ``study``: the campaign's :class:`~placement.campaign.study.types.Study` (model, reduced
    model, load sets, objective, limits, robust, measure, box); ``rods``: model indices of the
    candidate rods (the scenario set's ``rod_indices``), to which placements' positions refer.
    """

    def __init__(self, study, rods):
        self.model, self.objective = study.model, study.objective
        self.loads = {ls.name: dict(ls.cases) for ls in study.loads}
        self.limits = study.limits.resolved
        # the search's own Monte Carlo sample (limits with random sets): the same estimate
        self.monte_carlo = monte_carlo_sample(study)
        self.robust, self.measure = study.robust, study.measure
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

    def evaluate(self, coords, placements) -> list:
        """The pieces of the value of placements (a sequence of P position arrays, any u) at
        full-model configurations ``coords`` (a sequence of n coordinate arrays): per
        configuration None where it is a singular position, else per placement
        (measure (K, L), β (K, L)) of :func:`value_pieces`. One scenario set of the n
        configurations over the rods of the placements, built as the precompute builds the
        study's, then the objective of each configuration on its own: the values at a
        configuration do not depend on what is evaluated beside it."""
        if not len(coords):
            return []
        union = np.unique(np.concatenate([self.rods[np.asarray(p, dtype=np.intp)]
                                          for p in placements]))
        try:
            some = build_scenarios(self.model, {f"q{k}": self.model.with_coords(x)
                                                for k, x in enumerate(coords)},
                                   loads=self.loads, objective=self.objective,
                                   candidates=[self.model.rod_ids[i] for i in union], n_jobs=1,
                                   storage="dense", limits=self.limits,
                                   monte_carlo=self.monte_carlo)
        except SingularStructureError:
            if len(coords) == 1:
                return [None]
            return [out for x in coords for out in self.evaluate([x], placements)]
        X = [np.searchsorted(some.rod_indices, self.rods[np.asarray(p, dtype=np.intp)])
             for p in placements]
        out = []
        for m in range(len(coords)):
            objective = Objective(_configuration(some, m), "max", robust=self.robust,
                                  measure=self.measure)
            out.append([tuple(a[0] for a in value_pieces(objective, x)) for x in X])
        self.evaluations += len(coords) * len(placements)
        return out

    def pieces(self, coords, placements) -> list[tuple[np.ndarray, np.ndarray]]:
        """:meth:`evaluate` at one configuration; raises :class:`Unusable` at a singular
        position."""
        out = self.evaluate([coords], placements)[0]
        if out is None:
            raise Unusable("a singular position")
        return out

    def scale(self, value: float) -> float:
        """What a climbed piece is divided by: 1 for β, its value at the start for a
        residual (1 where that is not positive)."""
        return 1.0 if self.measure == "ratio" or not value > 0 else float(value)


def _configuration(scenarios: ScenarioSet, m: int) -> ScenarioSet:
    """The scenario set of configuration m of a dense ``scenarios`` alone."""
    one = slice(m, m + 1)
    return replace(scenarios, Phi=scenarios.Phi[one], g=scenarios.g[one],
                   twoV=scenarios.twoV[one], configurations=scenarios.configurations[one],
                   bounds=None if scenarios.bounds is None else scenarios.bounds[one])


def value_pieces(objective: Objective, positions) -> tuple[np.ndarray, np.ndarray]:
    """The pieces of the value of placement ``positions`` (candidate positions of
    ``objective``'s scenario set) on each of its M configurations: (measure (M, K, L),
    β (M, K, L)) — the measure (β, or the residual) and β of every load set, the links intact
    (K = 1) or, under ``robust = "one-failure"``, with link ``positions[k]`` lost (K = u).
    The worst case over all of them is ``objective``'s value of the placement (refinement
    needs the aggregate ``max``). One evaluation of the objective."""
    X = np.asarray(positions, dtype=np.intp)[None, :]
    if objective.robust == "one-failure":
        beta = objective.failures(X)[0]                                  # (u, M, L)
        return objective.measured(beta).transpose(1, 0, 2), beta.transpose(1, 0, 2)
    ev = objective.evaluate(X, per_scenario=True)
    return ev.measured[0][:, None], ev.beta[0][:, None]


def per_load(measure: np.ndarray, beta: np.ndarray, robust: str):
    """(value (…, L), β (…, L), lost (…, L)) from pieces (…, K, L): per load set the worst
    piece over the lost links (the first on ties), β there and the index of its lost link
    among the placement's (:data:`INTACT` when no link is lost)."""
    k = measure.argmax(axis=-2)
    pick = lambda a: np.take_along_axis(a, k[..., None, :], axis=-2)[..., 0, :]  # noqa: E731
    lost = k if robust == "one-failure" else np.full_like(k, INTACT)
    return pick(measure), pick(beta), lost


def maximize(study, rods, positions, piece, z0, start, iterations: int) -> dict:
    """Local maximum of one piece of the value of placement ``positions`` from unit point
    ``z0`` (solver coordinates ``start``): ``piece = (lost, load)``, the index of the lost
    link among the positions (:data:`INTACT` for none) and of the load set.

    Returns the best point evaluated — by the value, the worst over every piece: ``z``
    (unit), ``lengths``, ``value``, per load set ``values``, ``beta`` and ``lost`` (L,)
    (:func:`per_load`), ``solver_x``, ``x`` (full model), ``nit`` and
    ``rigid_fit_residual``; and the counters ``direct_solves``, ``evaluations``,
    ``seconds`` and the optimizer's ``message``. A joblib task (module-level, one BLAS
    thread).
    """
    started = time.perf_counter()
    with one_blas_thread():
        ws = Workspace(study, rods)
        climb = _Climb(ws, np.asarray(positions, dtype=np.intp), piece, start)
        d = ws.box.dim
        res = minimize(climb.fun, np.clip(np.asarray(z0, dtype=float), 0.0, 1.0), jac=True,
                       method="L-BFGS-B", bounds=[(0.0, 1.0)] * d,
                       options={"maxiter": iterations, "gtol": GTOL})
    best = dict(climb.best)
    best.update(direct_solves=ws.direct_solves, evaluations=ws.evaluations,
                seconds=time.perf_counter() - started, message=str(res.message))
    return best


class _Climb:
    """−(the climbed piece) / scale and its central-difference gradient in unit coordinates;
    keeps the best point evaluated (by the value) and the last centre's solution (the warm
    start of the next points). The centre and its neighbours are evaluated together, in one
    scenario set."""

    def __init__(self, ws: Workspace, positions: np.ndarray, piece, start):
        self.ws, self.positions = ws, positions
        lost, self.load = (int(k) for k in piece)
        self.row = max(lost, 0)                 # the pieces' row: 0 when intact
        self.centre = np.asarray(start, dtype=float)
        self.best = {"value": -np.inf}
        self.scaled = None

    def solve(self, z: np.ndarray, start) -> dict | None:
        """The configuration at unit point z, solved from ``start``, or None out of reach."""
        lengths = self.ws.box.lengths(z)
        try:
            xs, x, nit, residual = self.ws.solve(lengths, start)
        except Unusable:
            return None
        return {"z": z.copy(), "lengths": lengths, "solver_x": xs, "x": x, "nit": nit,
                "rigid_fit_residual": residual}

    def pieces(self, points: list) -> list:
        """The climbed piece at every point (None where it cannot be used), in order; the
        best point so far updated in that order."""
        ws = self.ws
        solved = [p for p in points if p is not None]
        found = iter(ws.evaluate([p["x"] for p in solved], [self.positions]))
        out = []
        for point in points:
            here = None if point is None else next(found)
            if here is None:
                out.append(None)
                continue
            measure, beta = here[0]
            if measure.max() > self.best["value"]:
                values, betas, lost = per_load(measure, beta, ws.robust)
                self.best = {**point, "value": float(measure.max()), "values": values,
                             "beta": betas, "lost": lost}
            out.append(measure[self.row, self.load])
        return out

    def fun(self, z: np.ndarray):
        centre = self.solve(z, self.centre)
        if centre is None:
            return UNUSABLE, np.zeros_like(z)
        xs = centre["solver_x"]
        points, steps = [centre], []
        for i in range(z.size):
            up, down = z.copy(), z.copy()
            up[i], down[i] = min(z[i] + STEP, 1.0), max(z[i] - STEP, 0.0)
            points.append(self.solve(up, xs) if up[i] > z[i] else None)
            points.append(self.solve(down, xs) if down[i] < z[i] else None)
            steps.append((up[i], down[i]))
        value, *around = self.pieces(points)
        if value is None:                       # a singular position
            return UNUSABLE, np.zeros_like(z)
        if self.scaled is None:
            self.scaled = self.ws.scale(value)
        self.centre = xs
        grad = np.zeros_like(z)
        for i, (up, down) in enumerate(steps):
            hi, lo = around[2 * i], around[2 * i + 1]
            top = (hi, up) if hi is not None else (value, z[i])
            bottom = (lo, down) if lo is not None else (value, z[i])
            if top[1] > bottom[1]:
                grad[i] = (top[0] - bottom[0]) / (top[1] - bottom[1])
        return -value / self.scaled, -grad / self.scaled


def evaluate_points(study, rods, placements, lengths, start, keep: bool = False) -> dict:
    """The value of ``placements`` at a chain of points ``lengths`` (n, d), each solved from
    the last one that can be used (the first from solver coordinates ``start``), or else from
    the model's own geometry. Returns per load set ``value``, ``beta`` (n, P, L; NaN where a
    point cannot be used) and ``lost`` (n, P, L; :func:`per_load`, :data:`INTACT` where
    unusable), ``usable`` (n,), the counters and, with ``keep``, ``solver_x`` (n, …) the
    solver coordinates (NaN where unusable). A joblib task.

    The chain is solved first and its points evaluated together, in one scenario set; a
    singular position among them (known only then) is dropped and the chain solved again
    from the point before it, as if it had been evaluated on the way."""
    started = time.perf_counter()
    lengths = np.asarray(lengths, dtype=float)
    with one_blas_thread():
        ws = Workspace(study, rods)
        shape = (len(lengths), len(placements), len(study.loads))
        value, beta = np.full(shape, np.nan), np.full(shape, np.nan)
        lost = np.full(shape, INTACT, dtype=np.intp)
        usable = np.zeros(len(lengths), dtype=bool)
        coords = np.full((len(lengths), *ws.solver.coords.shape), np.nan)
        here = None if start is None else np.asarray(start, dtype=float)
        first = 0
        while first < len(lengths):
            chain = []                                  # (k, solver x, full x) reached
            at = here
            for k in range(first, len(lengths)):
                try:
                    xs, x, _, _ = ws.solve(lengths[k], at, retry=True)
                except Unusable:
                    continue
                chain.append((k, xs, x))
                at = xs
            found = ws.evaluate([x for _, _, x in chain], placements)
            first = len(lengths)
            for (k, xs, _), pieces in zip(chain, found):
                if pieces is None:                      # singular: solve on from `here`
                    first = k + 1
                    break
                parts = [per_load(m, b, ws.robust) for m, b in pieces]
                value[k], beta[k], lost[k] = (np.stack(a) for a in zip(*parts))
                usable[k], here, coords[k] = True, xs, xs
    out = {"value": value, "beta": beta, "lost": lost, "usable": usable,
           "direct_solves": ws.direct_solves, "evaluations": ws.evaluations,
           "seconds": time.perf_counter() - started}
    if keep:
        out["solver_x"] = coords
    return out
