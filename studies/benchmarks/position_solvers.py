"""Benchmark: vgtcore's Newton position solvers against SciPy on the same sequences.

**Problems** (free DOFs in brackets). ``fig7_inverse`` [16]: the 12 positions of P of Fig. 7
(studies/models/fig7.toml, fig7_trajectory.csv) by the inverse problem.
``vgt4_reduced_direct_sweep`` [16] and ``vgt4_full_direct_sweep`` [92]: vgt4_reduced.toml /
vgt4.toml with the four actuators taken together from nominal to their minima (6 steps), then
to their maxima (24 steps), by the direct problem. ``vgt4_reduced_inverse`` [16]: the TIP of
vgt4_reduced.toml around a circle of radius 0.5 m through its start position (12 steps), by
the inverse problem. ``chain<n>_direct_sweep`` [4n]: a generated planar arm of n rigid
triangles hinged in series (:func:`triangle_chain`), every actuator ramped at once to
``(1 + 0.06 w_j)`` times its length (``w_j`` uniform in [−1, 1], seed 0) in 6 steps, for
n = 100, 250, 1000 (400, 1000, 4000 free DOFs: vgtcore's sparse path). Every sequence is
warm-started step after step, by every solver.

**Solvers.** vgtcore's ``solve_direct_sequence`` (safeguarded Newton on φ of eq 40 with the
Hessian of eq 59; up to ``LEAN_LIMIT`` free DOFs, on the 16-DOF problems here, Gauss–Newton
with the second-order term of the lengths, eq 36: ``_Direct.accelerated``) and
``solve_inverse_sequence`` (Newton on the bordered system of eq 74), at
their default tolerance and at ``TIGHT``; on the chains also with the dense assembly forced
(``DENSE_LIMIT`` raised), to show what the sparse path buys. Direct problem against
``scipy.optimize.least_squares`` ("lm" and "trf") on the residuals ``r_i = l_i − L_i`` over
the free DOFs, with the analytic dense Jacobian (rows ``h_iᵀ``, eqs 42/71) and xtol = ftol =
gtol = ``TIGHT``: both on the vgt4 models and chain100, "lm" only on chain250 ("trf" takes
minutes there), neither on chain1000 (a dense 4000×4000 Jacobian factorized per evaluation:
minutes per step; "trf" with a sparse Jacobian and ``tr_solver="lsmr"`` did not reach
TIGHT, nor 1e-10, in 80 s for one chain100 step). Inverse problem against
``scipy.optimize.minimize(method="SLSQP")`` on min ½ Σ s_i (d_i − D_i)² (eq 38) subject to
``l_i = L_i`` for the rods of kind "rod" (eq 39), target nodes held, with the analytic
gradient (eq 63) and constraint Jacobian (eq 71); as in ``solve_inverse_sequence`` the rest
lengths ``D_i`` of each step are the spring lengths of the previous solution. No actuator bound
is active on these paths (checked), so the two inverse problems are the same.

**Measures**, per problem and solver, over the whole sequence: ``n_free`` free DOFs;
``nit`` (vgtcore: Newton steps reported; SLSQP: iterations); ``nfev`` / ``njev`` (vgtcore:
geometry evaluations ``local_terms`` and gradient + Newton-matrix assemblies
``newton_terms`` (:mod:`vgtcore.position.assembly`) — on the lean path of models up to
``LEAN_LIMIT`` free DOFs, the rod lengths ``Rods.lengths`` and Jacobians ``Rods.jacobian``
(:mod:`vgtcore.position.lean`) — set-up checks and failed sub-step
attempts included, counted in one extra untimed run; SciPy: its counts); ``time_s`` (best of
``--repeats`` runs of the whole sequence, fewer when the runs of a row pass ``BUDGET_S``);
``max_rod_error_m`` (max |l_i − L_i| over rigid rods and steps), ``max_actuator_error_m`` (direct:
over the set actuators),
``objective`` (inverse: Σ over steps of φ of eq 38; each solver's ``D`` come from its own
previous step), ``objective_gap`` (inverse: max over steps of φ minus the minimum of that
step's problem, from the same start and ``D``, found by ``solve_inverse`` at ``TIGHT``),
``stationarity`` (inverse: max over steps of the ∞-norm of ∇φ minus its least-squares fit by
the constraint normals, the KKT residual, in s·m), ``distance_m`` (max node distance to
vgtcore at ``TIGHT``, over steps), ``mirrored_steps`` (steps that landed on a mirror-image
assembly of a component; vgtcore refuses those), ``speedup`` / ``speedup_tight`` (this row's
time over vgtcore's at its default / at the tight tolerance: how many times faster vgtcore
is), ``peak_mem_mb`` (the process's ``resource.getrusage(RUSAGE_SELF).ru_maxrss`` in MiB when
the row's solver has finished its runs: the high-water mark of the whole process — Python,
NumPy, SciPy, the models — cumulative over the rows and problems before it, not the solver's
own footprint). Writes results/benchmarks/position_solvers.csv and prints the table.

**Timing.** BLAS runs single-threaded unless the environment sets ``OPENBLAS_NUM_THREADS``
(or OMP / MKL): these matrices are small, and on a shared machine BLAS threads only add
contention, to SciPy's dense solvers and to vgtcore's dense path alike. Run from the
repository root:

    python studies/benchmarks/position_solvers.py [--repeats 7] [--problem NAME ...]
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")     # before numpy: see "Timing" in the docstring

import argparse
import time
from dataclasses import dataclass, field
from pathlib import Path
from unittest import mock

import numpy as np
import pandas as pd
from memory import peak_mem_mb
from scipy.optimize import least_squares, minimize

from vgtcore import load_model, model_from_arrays
from vgtcore.geometry import rod_dofs, rod_vectors
from vgtcore.position import (
    assembly,
    direct,
    inverse,
    lean,
    mirrored_components,
    solve_direct_sequence,
    solve_inverse,
    solve_inverse_sequence,
)

ROOT = Path(__file__).resolve().parents[2]
MODELS = ROOT / "studies" / "models"
#: tolerance of the accuracy-matched vgtcore runs, and SciPy's xtol / ftol / gtol
TIGHT = 1e-15
#: vgtcore's default tolerance (solve_direct_sequence, solve_inverse_sequence)
DEFAULT = 1e-10
SLSQP_OPTIONS = {"ftol": 1e-14, "maxiter": 1000}
#: a row's timed runs stop repeating once they have taken this long in all
BUDGET_S = 20.0


@dataclass(frozen=True)
class Problem:
    """A sequence of position problems: ``steps`` are actuator settings or node targets."""

    name: str
    kind: str          # "direct" | "inverse"
    model: object
    steps: list
    scipy: tuple = ("lm", "trf")    # least_squares methods run (direct problems)
    dense_row: bool = False         # also time vgtcore with the dense assembly forced


@dataclass(frozen=True)
class Run:
    """One solver on a whole sequence: coordinates (n_nodes, dim) per step, whether every step
    converged (SciPy's success flags; vgtcore raises instead of returning a failed step), its
    counts and the process's peak memory when the Run is made (after the solver's runs)."""

    solver: str
    X: list
    converged: bool
    nit: float
    nfev: int
    njev: int
    time_s: float
    peak_mem_mb: float = field(default_factory=peak_mem_mb)


# ---------------------------------------------------------------------------------------
# problems
# ---------------------------------------------------------------------------------------

def fig7_problem() -> Problem:
    model = load_model(MODELS / "fig7.toml")
    path = pd.read_csv(MODELS / "fig7_trajectory.csv")
    return Problem("fig7_inverse", "inverse", model,
                   [{"P": [x, y]} for x, y in zip(path.x, path.y)])


def vgt4_sweep_problem(file: str, down: int = 6, up: int = 24) -> Problem:
    """All four actuators from nominal to min in ``down`` steps, then to max in ``up``."""
    model = load_model(MODELS / f"{file}.toml")
    acts = model.rods_of_kind("actuator")
    lo, hi = model.min_length[acts], model.max_length[acts]
    path = np.vstack([np.linspace(model.lengths[acts], lo, down + 1)[1:],
                      np.linspace(lo, hi, up + 1)[1:]])
    ids = [model.rod_ids[i] for i in acts]
    name = "vgt4_full" if file == "vgt4" else file
    return Problem(f"{name}_direct_sweep", "direct", model,
                   [dict(zip(ids, row)) for row in path])


def triangle_chain(bays: int, width: float = 1.0, height: float = 0.5):
    """A planar arm of ``bays`` rigid triangles b(j−1)-b(j)-t(j) (component c<j>), each hinged
    to the one before at b(j−1); the top chords t(j−1)-t(j) are actuators; b0 and t0 pinned.
    4·bays free DOFs and as many rods: rigid with the actuators locked."""
    j = np.arange(bays + 1)
    bottom, top = j, bays + 1 + j
    coords = np.vstack([np.c_[j * width, np.zeros(bays + 1)],
                        np.c_[j * width, np.full(bays + 1, height)]])
    k = j[1:]
    rod_nodes = np.vstack([np.c_[bottom[k - 1], bottom[k]], np.c_[bottom[k - 1], top[k]],
                           np.c_[bottom[k], top[k]], np.c_[top[k - 1], top[k]]])
    fixed = np.zeros((2 * bays + 2, 2), dtype=bool)
    fixed[[bottom[0], top[0]]] = True
    return model_from_arrays(coords, rod_nodes, 2.1e11, 1e-4, fixed=fixed,
                             kind=["rod"] * (3 * bays) + ["actuator"] * bays,
                             component=[f"c{i}" for i in k] * 3 + [None] * bays,
                             node_ids=[f"b{i}" for i in j] + [f"t{i}" for i in j],
                             name=f"chain{bays}")


def chain_sweep_problem(bays: int, scipy: tuple, stroke: float = 0.06, n: int = 6) -> Problem:
    """Every actuator of :func:`triangle_chain` ramped to ``1 + stroke·w_j`` in ``n`` steps."""
    model = triangle_chain(bays)
    acts = model.rods_of_kind("actuator")
    w = np.random.default_rng(0).uniform(-1.0, 1.0, acts.size)
    ids = [model.rod_ids[i] for i in acts]
    path = model.lengths[acts] * (1 + stroke * np.outer(np.arange(1, n + 1) / n, w))
    return Problem(f"chain{bays}_direct_sweep", "direct", model,
                   [dict(zip(ids, row)) for row in path], scipy=scipy,
                   dense_row=model.free_dofs.size <= 1000)


def vgt4_inverse_problem(radius: float = 0.5, n: int = 12) -> Problem:
    """TIP around a circle of ``radius`` through its start position, back to the start."""
    model = load_model(MODELS / "vgt4_reduced.toml")
    tip = model.coords[model.node_index("TIP")]
    angle = np.linspace(0.0, 2 * np.pi, n + 1)[1:]
    centre = tip - [radius, 0.0]
    return Problem("vgt4_reduced_inverse", "inverse", model,
                   [{"TIP": centre + radius * np.array([np.cos(a), np.sin(a)])} for a in angle])


# ---------------------------------------------------------------------------------------
# shared pieces of the SciPy formulations
# ---------------------------------------------------------------------------------------

def rod_jacobian(X: np.ndarray, rod_nodes: np.ndarray, free: np.ndarray) -> np.ndarray:
    """Dense ``∂l/∂x`` over the free DOFs: row i is ``h_iᵀ`` (eqs 42, 71)."""
    c = rod_vectors(X, rod_nodes)[2]
    J = np.zeros((len(rod_nodes), X.size))
    np.put_along_axis(J, rod_dofs(rod_nodes, X.shape[1]), np.hstack([-c, c]), axis=1)
    return J[:, free]


def embedding(X: np.ndarray, free: np.ndarray):
    """``z ↦ X`` with the free DOFs set to ``z`` and the others kept from ``X``."""
    base = X.ravel().copy()
    shape = X.shape

    def coords(z):
        x = base.copy()
        x[free] = z
        return x.reshape(shape)
    return coords


def set_lengths(model, setting: dict, L: np.ndarray) -> np.ndarray:
    """Target lengths: ``L`` with the actuator lengths of ``setting`` put in."""
    L = L.copy()
    L[model.rod_indices(setting)] = list(setting.values())
    return L


def held(model, X: np.ndarray, target: dict):
    """(coordinates with the target nodes moved there, free DOFs with them held)."""
    X = X.copy()
    fixed = model.fixed.copy()
    for node, value in target.items():
        k = model.node_index(node)
        X[k] = value
        fixed[k] = True
    return X, np.flatnonzero(~fixed.ravel())


# ---------------------------------------------------------------------------------------
# solvers
# ---------------------------------------------------------------------------------------

def best_time(fn, repeats: int):
    """(best wall time of up to ``repeats`` calls of ``fn``, its last result); no new call
    once the calls have taken ``BUDGET_S`` in all."""
    best, spent = np.inf, 0.0
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        elapsed = time.perf_counter() - t0
        best, spent = min(best, elapsed), spent + elapsed
        if spent > BUDGET_S:
            break
    return best, out


def run_vgtcore(problem: Problem, tol: float, repeats: int, dense: bool = False) -> Run:
    """vgtcore's sequence solver; ``dense``: the dense assembly forced at any size."""
    solve = solve_direct_sequence if problem.kind == "direct" else solve_inverse_sequence
    solver = direct if problem.kind == "direct" else inverse      # where the terms are used
    limit = 10 ** 9 if dense else assembly.DENSE_LIMIT
    with mock.patch.object(assembly, "DENSE_LIMIT", limit):
        t, seq = best_time(lambda: solve(problem.model, problem.steps, tol=tol), repeats)
        with (mock.patch.object(solver, "local_terms", wraps=assembly.local_terms) as fev,
              mock.patch.object(solver, "newton_terms", wraps=assembly.newton_terms) as jev,
              mock.patch.object(lean.Rods, "lengths", autospec=True,
                                side_effect=lean.Rods.lengths) as lean_fev,
              mock.patch.object(lean.Rods, "jacobian", autospec=True,
                                side_effect=lean.Rods.jacobian) as lean_jev):
            solve(problem.model, problem.steps, tol=tol)
    if problem.kind == "inverse":
        extra = [(r.active_bounds, r.redundant_rods) for r in seq.steps
                 if r.active_bounds or r.redundant_rods]
        if extra:
            raise RuntimeError(f"{problem.name}: active bounds or redundant rods {extra[0]} make "
                               f"SLSQP's problem differ from vgtcore's")
    name = f"vgtcore{' dense' if dense else ''} (tol {tol:g})"
    return Run(name, [r.x for r in seq.steps], True,      # a failed step raises instead
               seq.total_nit, fev.call_count + lean_fev.call_count,
               jev.call_count + lean_jev.call_count, t)


def _least_squares_sequence(problem: Problem, method: str):
    model = problem.model
    free = model.free_dofs
    X, L = model.coords, model.lengths
    out, ok, nfev, njev = [], True, 0, 0
    for setting in problem.steps:
        L = set_lengths(model, setting, L)
        coords = embedding(X, free)
        r = least_squares(lambda z, c=coords, L=L: rod_vectors(c(z), model.rod_nodes)[1] - L,
                          X.ravel()[free],
                          jac=lambda z, c=coords: rod_jacobian(c(z), model.rod_nodes, free),
                          method=method, xtol=TIGHT, ftol=TIGHT, gtol=TIGHT)
        X = coords(r.x)
        out.append(X)
        ok, nfev, njev = ok and r.success, nfev + r.nfev, njev + (r.njev or 0)
    return out, ok, nfev, njev


def run_least_squares(problem: Problem, method: str, repeats: int) -> Run:
    t, (X, ok, nfev, njev) = best_time(lambda: _least_squares_sequence(problem, method), repeats)
    return Run(f"least_squares {method}", X, ok, np.nan, nfev, njev, t)


def _inverse_functions(model, coords, free, D):
    """φ (eq 38), its gradient (eq 63) and the rod constraints (eqs 39, 71) over ``z``."""
    springs, rods = model.rods_of_kind("actuator", "spring"), model.rods_of_kind("rod")
    s, L = model.stiffness[springs], model.lengths[rods]
    spring_nodes, rod_nodes = model.rod_nodes[springs], model.rod_nodes[rods]

    def phi(z):
        dD = rod_vectors(coords(z), spring_nodes)[1] - D
        return 0.5 * float(s @ dD ** 2)

    def grad(z):
        X = coords(z)
        return (s * (rod_vectors(X, spring_nodes)[1] - D)) @ rod_jacobian(X, spring_nodes, free)

    constraint = {"type": "eq",
                  "fun": lambda z: rod_vectors(coords(z), rod_nodes)[1] - L,
                  "jac": lambda z: rod_jacobian(coords(z), rod_nodes, free)}
    return phi, grad, constraint


def _slsqp_sequence(problem: Problem):
    model = problem.model
    springs = model.rods_of_kind("actuator", "spring")
    X = model.coords
    out, ok, nit, nfev, njev = [], True, 0, 0, 0
    for target in problem.steps:
        D = rod_vectors(X, model.rod_nodes[springs])[1]
        X0, free = held(model, X, target)
        coords = embedding(X0, free)
        phi, grad, constraint = _inverse_functions(model, coords, free, D)
        r = minimize(phi, X0.ravel()[free], jac=grad, method="SLSQP", constraints=[constraint],
                     options=SLSQP_OPTIONS)
        X = coords(r.x)
        out.append(X)
        ok, nit, nfev, njev = ok and r.success, nit + r.nit, nfev + r.nfev, njev + r.njev
    return out, ok, nit, nfev, njev


def run_slsqp(problem: Problem, repeats: int) -> Run:
    t, (X, ok, nit, nfev, njev) = best_time(lambda: _slsqp_sequence(problem), repeats)
    return Run("SLSQP", X, ok, nit, nfev, njev, t)


# ---------------------------------------------------------------------------------------
# measures
# ---------------------------------------------------------------------------------------

def length_errors(problem: Problem, X: list) -> tuple[float, float]:
    """(max |l − L| over rigid rods, over the set actuators (NaN for inverse)) over steps."""
    model = problem.model
    rods = model.rods_of_kind("rod")
    L = model.lengths
    rod_err, act_err = 0.0, np.nan
    for j, Xj in enumerate(X):
        l = rod_vectors(Xj, model.rod_nodes)[1]
        rod_err = max(rod_err, float(np.abs(l[rods] - L[rods]).max()))
        if problem.kind == "direct":
            L = set_lengths(model, problem.steps[j], L)
            set_ = model.rod_indices(problem.steps[j])
            act_err = np.nanmax([act_err, np.abs(l[set_] - L[set_]).max()])
    return rod_err, float(act_err)


def inverse_measures(problem: Problem, X: list) -> tuple[float, float, float]:
    """(Σ over steps of φ (eq 38), max over steps of φ − its minimum, of ‖∇φ + Cᵀλ‖∞).

    The minimum of step j is vgtcore's solution at ``TIGHT`` from step j−1 of ``X`` (the
    same start and rest lengths ``D``); the KKT residual uses the least-squares ``λ``.
    """
    model = problem.model
    springs, rods = model.rods_of_kind("actuator", "spring"), model.rods_of_kind("rod")
    s = model.stiffness[springs]
    objective, gap, residual = 0.0, 0.0, 0.0
    prev = model.coords
    for Xj, target in zip(X, problem.steps):
        D = rod_vectors(prev, model.rod_nodes[springs])[1]
        free = held(model, Xj, target)[1]
        dD = rod_vectors(Xj, model.rod_nodes[springs])[1] - D
        phi = 0.5 * float(s @ dD ** 2)
        objective += phi
        gap = max(gap, phi - solve_inverse(model.with_coords(prev), target, tol=TIGHT).phi)
        g = (s * dD) @ rod_jacobian(Xj, model.rod_nodes[springs], free)
        C = rod_jacobian(Xj, model.rod_nodes[rods], free)
        lam = np.linalg.lstsq(C.T, -g, rcond=None)[0]
        residual = max(residual, float(np.abs(g + C.T @ lam).max()))
        prev = Xj
    return objective, gap, residual


def distance(X: list, ref: list) -> float:
    """Max node distance between two sequences of coordinates."""
    return max(float(np.linalg.norm(a - b, axis=1).max()) for a, b in zip(X, ref))


def mirrored_steps(model, X: list) -> int:
    """Steps whose solution mirrors a component of the previous one (another branch)."""
    prev, count = model.coords, 0
    for Xj in X:
        count += bool(mirrored_components(model, prev, Xj))
        prev = Xj
    return count


def benchmark(problem: Problem, repeats: int) -> list[dict]:
    """Rows of the table for one problem: every solver, its counts and measures."""
    ours, tight = run_vgtcore(problem, DEFAULT, repeats), run_vgtcore(problem, TIGHT, repeats)
    others = [run_vgtcore(problem, DEFAULT, repeats, dense=True)] if problem.dense_row else []
    if problem.kind == "direct":
        others += [run_least_squares(problem, m, repeats) for m in problem.scipy]
    else:
        others.append(run_slsqp(problem, repeats))
    rows = []
    for run in [ours, tight, *others]:
        rod_err, act_err = length_errors(problem, run.X)
        objective, gap, kkt = (inverse_measures(problem, run.X) if problem.kind == "inverse"
                               else (np.nan, np.nan, np.nan))
        rows.append({
            "problem": problem.name, "kind": problem.kind, "solver": run.solver,
            "n_free": problem.model.free_dofs.size,
            "steps": len(problem.steps), "converged": run.converged, "nit": run.nit,
            "nfev": run.nfev, "njev": run.njev, "time_s": run.time_s,
            "ms_per_step": 1e3 * run.time_s / len(problem.steps),
            "max_rod_error_m": rod_err, "max_actuator_error_m": act_err,
            "objective": objective, "objective_gap": gap, "stationarity": kkt,
            "distance_m": distance(run.X, tight.X),
            "mirrored_steps": mirrored_steps(problem.model, run.X),
            "speedup": run.time_s / ours.time_s, "speedup_tight": run.time_s / tight.time_s,
            "peak_mem_mb": run.peak_mem_mb})
    return rows


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7, help="timed runs per sequence (best)")
    parser.add_argument("--out", type=Path,
                        default=ROOT / "results" / "benchmarks" / "position_solvers.csv")
    parser.add_argument("--problem", action="append",
                        help="run only this problem (by name; may be repeated)")
    args = parser.parse_args(argv)
    problems = [fig7_problem(), vgt4_sweep_problem("vgt4_reduced"), vgt4_inverse_problem(),
                vgt4_sweep_problem("vgt4"), chain_sweep_problem(100, ("lm", "trf")),
                chain_sweep_problem(250, ("lm",)), chain_sweep_problem(1000, ())]
    problems = [p for p in problems if not args.problem or p.name in args.problem]
    table = pd.DataFrame([row for p in problems for row in benchmark(p, args.repeats)])
    args.out.parent.mkdir(parents=True, exist_ok=True)
    table.to_csv(args.out, index=False, float_format="%.6g")
    shown = {"problem": "problem", "solver": "solver", "n_free": "n", "nit": "nit",
             "nfev": "nfev", "njev": "njev", "time_s": "time_s", "max_rod_error_m": "rod_err",
             "max_actuator_error_m": "act_err", "stationarity": "kkt", "objective": "phi",
             "objective_gap": "phi_gap", "distance_m": "dist", "mirrored_steps": "mirror",
             "speedup": "speedup", "speedup_tight": "speedup_tight", "peak_mem_mb": "MiB"}
    print(table[list(shown)].rename(columns=shown).to_string(
        index=False, float_format=lambda v: f"{v:.3g}"))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
