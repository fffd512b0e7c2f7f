"""Lower bounds on the optimum of a placement problem, and the pieces branch-and-bound uses.

The problem is ``min_S agg_s β_s(S)`` over sets S of u links, with the fast form of eq 27

    β_s(S) = 1 − q_s(S) / 2V_s,     q_s(S) = g_{s,S}ᵀ Φ_{m,SS}⁺ g_{s,S}

(eqs 22-27, 28-30 or 2-27 by objective; β_s = 0 where 2V_s = 0). Every number this module
returns is a *valid* lower bound: no placement of u links has a smaller objective (up to
round-off). Each bound rests on one of three facts, argued in ``docs/bounds.md``:

1. **Monotonicity** (adding a link never raises β_s, eq 22: f_k = 0 is allowed): for a
   partial set C whose completions draw from a pool R, ``β_s(C ∪ R) ≤ β_s(C ∪ T)`` for every
   T ⊆ R — the *pool bound* (:class:`PoolBound`).
2. **Additivity over coupled blocks.** Rods i and j are *coupled* when Φ_{m,ij} ≠ 0 in some
   configuration. If the candidates split into blocks with no coupling between them,
   Φ_SS is block diagonal after a permutation, so is Φ_SS⁺, and

       q_s(S) = Σ_b q_s(S ∩ b).

   In the energy objective Φ = k^{-1/2} (I − P_N) k^{-1/2}, with P_N the orthogonal
   projection on the self-stresses of the truss (scaled by k^{-1/2}), so rods i ≠ j are
   coupled only when a self-stress runs through both: the statically determinate parts of
   a truss are blocks of one rod, whose gain ``g_j² / Φ_jj`` adds up exactly. (The *plain*
   sum of single-link gains over a coupled block is not a bound: two links of one
   self-stress can remove far more together than apart.) Entries below
   :data:`COUPLING_TOL` · √(Φ_ii Φ_jj) are round-off and do not couple.
3. **Lagrangian weights over the scenarios.** For λ ≥ 0 with Σ λ_s = 1,
   ``max_s β_s(S) ≥ Σ_s λ_s β_s(S)`` (equality for the mean with λ_s = 1/n_s), and the
   weighted objective is separable over the blocks: its best value over all sets of at
   most u links, each block's subset from an enumerated table (exact gains) or bounded by
   its pool, is a small knapsack solved exactly by dynamic programming
   (:class:`LagrangianBound`). The unit vectors λ = e_s give the per-scenario bounds; the
   duals of the linear relaxation (HiGHS, :func:`lagrange_weights`) combine the scenarios.
   Any λ is valid, so solver tolerances can weaken the bound but never invalidate it.

The quotas ``max_per_component`` are left out of every bound (dropping a constraint can
only lower the optimum), so the bounds stay valid with them. :func:`root_bound` is the bound
reported with every search result; ``bnb`` evaluates the same bounds at every node.
"""

from __future__ import annotations

import itertools
import math
import weakref
from dataclasses import dataclass
from functools import partial

import numpy as np
from scipy import sparse
from scipy.optimize import linprog
from scipy.sparse.csgraph import connected_components

from placement.search.lazy import block_positions
from placement.search.objective.batched import (
    Objective,
    noise_floor,
    pivot_threshold,
    semidefinite_reduction,
)
from placement.search.objective.measures import measured
from placement.search.problem import Problem
from placement.search.scenarios import ScenarioSet

#: ``|Φ_ij|`` at or below this fraction of √(Φ_ii Φ_jj), in every configuration: not coupled
COUPLING_TOL = 1e-11
#: most subsets of one block (sizes 0..u) that a table enumerates; larger blocks get the pool
BLOCK_OPTIONS = 4096
#: most bytes of all enumerated gains (options × scenarios doubles)
TABLE_BYTES = 64 * 2**20
#: largest block whose pool β the root bound computes (larger ones: gain ≤ 1)
POOL_LIMIT = 400
#: bytes of the rows of a dense Φ compared at a time when the blocks are found
ROW_CHUNK_BYTES = 32 * 2**20


def relative_gap(value: float, bound: float) -> float:
    """``(value − bound) / value``, 0 once the bound reaches the value (or the value is 0)."""
    if not value > bound:
        return 0.0
    return float((value - bound) / value)


def coupling_blocks(scenarios: ScenarioSet, tol: float = COUPLING_TOL) -> list[np.ndarray]:
    """The candidates split into blocks with no coupling between them (fact 2 above).

    Rods i and j are coupled when ``|Φ_{m,ij}| > tol · √(Φ_{m,ii} Φ_{m,jj})`` in some
    configuration m; a rod whose Φ_jj is at or below the objective's noise floor
    (:func:`~placement.search.objective.batched.noise_floor`) corrects nothing there and couples to
    nothing. Blocks are the connected components (positions ascending), ordered by their
    first position. A lazy Φ is read once, block of rows by block of rows.
    """
    c = scenarios.n_candidates
    diag = scenarios.diagonal()                                        # (M, c)
    live = diag > noise_floor(scenarios)[:, None]
    root = np.sqrt(np.where(live, diag, 0.0))
    if scenarios.lazy:
        chunks = ((block_positions(b, c), scenarios.Phi.rows(b))
                  for b in range(scenarios.Phi.n_blocks))
    else:
        per_chunk = max(1, ROW_CHUNK_BYTES // (8 * c * scenarios.n_configurations))
        chunks = ((J, scenarios.Phi[:, J].transpose(1, 2, 0))
                  for J in np.array_split(np.arange(c), -(-c // per_chunk)))
    rows, cols = [], []
    for J, part in chunks:                                             # part (|J|, c, M)
        big = np.abs(part) > tol * root[:, J].T[:, None, :] * root.T[None, :, :]
        big &= live[:, J].T[:, None, :] & live.T[None, :, :]
        i, j = np.nonzero(big.any(axis=2))
        rows.append(J[i])
        cols.append(j)
    i, j = np.concatenate(rows), np.concatenate(cols)
    graph = sparse.csr_matrix((np.ones(i.size), (i, j)), shape=(c, c))
    _, label = connected_components(graph, directed=False)
    blocks = [np.flatnonzero(label == k) for k in range(label.max() + 1)]
    return sorted(blocks, key=lambda b: int(b[0]))


def subset_count(n: int, u: int) -> int:
    """Subsets of sizes 0..min(n, u) of n rods: the options of a block of n rods."""
    return sum(math.comb(n, k) for k in range(min(n, u) + 1))


def split_blocks(blocks, u: int, n_scenarios: int, limit: int = BLOCK_OPTIONS):
    """(enumerated, pooled) blocks: a block is enumerated when it has at most ``limit``
    options and the table stays within :data:`TABLE_BYTES`, smallest blocks first."""
    budget = TABLE_BYTES // (8 * max(n_scenarios, 1))
    enumerated, pooled = [], []
    for b in sorted(blocks, key=lambda b: (subset_count(b.size, u), int(b[0]))):
        count = subset_count(b.size, u)
        if count <= limit and count <= budget:
            enumerated.append(b)
            budget -= count
        else:
            pooled.append(b)
    key = lambda b: int(b[0])                                          # noqa: E731
    return sorted(enumerated, key=key), sorted(pooled, key=key)


def scenario_gains(beta: np.ndarray, scenarios: ScenarioSet) -> np.ndarray:
    """``q_s / 2V_s = 1 − β_s`` (P, n_s) from β (P, M, L); 0 where 2V_s = 0 (nothing to
    correct, β_s = 0 whatever the links)."""
    corrects = (scenarios.twoV > 0).ravel()
    return np.where(corrects, 1.0 - beta.reshape(beta.shape[0], -1), 0.0)


def base_beta(scenarios: ScenarioSet) -> np.ndarray:
    """β_s of the empty set (n_s,): 1 where there is energy to correct, else 0."""
    return (scenarios.twoV > 0).ravel().astype(float)


@dataclass(frozen=True, eq=False)
class BlockOptions:
    """Every subset of the enumerated blocks (the empty one included) with its exact gains.

    Option o belongs to block ``block[o]`` (an index into ``blocks``), has ``size[o]`` rods
    ``rods[o, :size[o]]`` (candidate positions; −1 pads) and gains ``gain[o]`` (n_s,) —
    ``1 − β_s`` of that subset alone, which by additivity (fact 2) is what it adds to any
    set that contains nothing else of its block. Pseudo-options (``exact`` False) stand for
    a pooled block: size 1 and the gains of the whole block, an upper bound on what any
    subset of it adds (fact 1) at the price of one slot.
    """

    blocks: tuple
    block: np.ndarray
    size: np.ndarray
    rods: np.ndarray
    gain: np.ndarray
    exact: np.ndarray

    @property
    def n_blocks(self) -> int:
        return len(self.blocks)

    def of_block(self, b: int) -> np.ndarray:
        """Option indices of block ``b``, empty option first."""
        return np.flatnonzero(self.block == b)


def block_options(problem: Problem, blocks, objective: Objective, pools=()) -> BlockOptions:
    """The options of ``blocks`` (enumerated) and of ``pools`` (pseudo-options), gains from
    ``objective`` (counted there: every subset is one evaluation)."""
    sc = problem.scenarios
    n_s = sc.n_scenarios
    width = max([min(b.size, problem.u) for b in blocks] + [1])
    block, size, exact = [np.zeros(0, np.intp)], [np.zeros(0, np.intp)], [np.zeros(0, bool)]
    rods, gain = [np.zeros((0, width), np.intp)], [np.zeros((0, n_s))]

    def add(index, k, members, gains, is_exact):
        block.append(np.full(len(members), index, dtype=np.intp))
        size.append(np.full(len(members), k, dtype=np.intp))
        rods.append(np.pad(members, ((0, 0), (0, width - members.shape[1])), constant_values=-1))
        gain.append(gains)
        exact.append(np.full(len(members), is_exact))

    empty = np.zeros((1, 0), dtype=np.intp)
    for index, b in enumerate(blocks):
        add(index, 0, empty, np.zeros((1, n_s)), True)
        for k in range(1, min(b.size, problem.u) + 1):
            combos = np.array(list(itertools.combinations(b.tolist(), k)), dtype=np.intp)
            add(index, k, combos, scenario_gains(objective.beta(combos), sc), True)
    for p, b in enumerate(pools):
        add(len(blocks) + p, 0, empty, np.zeros((1, n_s)), True)
        add(len(blocks) + p, 1, empty, pool_gains(problem, b)[None, :], False)
    return BlockOptions(blocks=tuple(blocks) + tuple(pools), block=np.concatenate(block),
                        size=np.concatenate(size), rods=np.vstack(rods),
                        gain=np.vstack(gain), exact=np.concatenate(exact))


def pool_gains(problem: Problem, block: np.ndarray) -> np.ndarray:
    """Gains (n_s,) of a whole block: every rod of it active (fact 1), computed when it has
    at most :data:`POOL_LIMIT` rods, else 1 where there is energy to correct (β_s ≥ 0)."""
    sc = problem.scenarios
    if block.size > POOL_LIMIT:
        return base_beta(sc)
    return scenario_gains(Objective(sc, problem.aggregate).beta(block[None, :]), sc)[0]


class LagrangianBound:
    """``max_λ [ λ·β_C − D_λ(j, r) ]`` for nodes at block level j with r slots left (fact 3).

    ``weights`` (n_w, n_s): rows λ ≥ 0 that sum to one; ``per_scenario``: every unit vector
    e_s is a row too (evaluated elementwise, without a product); ``options``: the blocks'
    options; ``order``: block indices in branching order. ``D_λ(j, r)`` is the largest
    weighted gain of at most r more links taken from the blocks ``order[j:]``, one option
    per block — a knapsack over blocks solved exactly by max-plus convolution, for every λ,
    j and r at once when the bound is built. β_C (n, n_s) is the per-scenario β of what a
    node has fixed: exact for the blocks before j, or any valid lower value (a pool's β).
    """

    def __init__(self, weights: np.ndarray, options: BlockOptions, order, u: int,
                 per_scenario: bool = False):
        self.weights = np.asarray(weights, dtype=float).reshape(-1, options.gain.shape[1])
        self.per_scenario = per_scenario
        self.u = u
        self.order = np.asarray(order, dtype=np.intp)
        B = self.order.size
        position = np.full(options.n_blocks, -1)
        position[self.order] = np.arange(B)
        sel = np.flatnonzero((position[options.block] >= 0) & (options.size <= u))
        value = options.gain[sel] @ self.weights.T                         # (n_sel, n_w)
        if per_scenario:
            value = np.hstack([options.gain[sel], value])
        n_lam = value.shape[1]
        best = np.full((B, u + 1, n_lam), -np.inf)
        np.maximum.at(best, (position[options.block[sel]], options.size[sel]), value)
        best[:, 0] = np.maximum(best[:, 0], 0.0)
        D = np.full((B + 1, n_lam, u + 1), -np.inf)
        D[B] = 0.0
        for j in range(B - 1, -1, -1):
            acc = np.full((n_lam, u + 1), -np.inf)
            for k in np.flatnonzero(np.isfinite(best[j, :, 0])):
                acc[:, k:] = np.maximum(acc[:, k:], best[j, k][:, None] + D[j + 1][:, :u + 1 - k])
            D[j] = acc
        self.D = D                                                         # (B + 1, n_λ, u + 1)

    def __call__(self, beta: np.ndarray, level, slots) -> np.ndarray:
        """Bounds (n,) of nodes with fixed-part β (n, n_s) at ``level`` with ``slots`` left."""
        level = np.broadcast_to(np.asarray(level, dtype=np.intp), (beta.shape[0],))
        slots = np.broadcast_to(np.asarray(slots, dtype=np.intp), (beta.shape[0],))
        rest = self.D[level, :, slots]                                      # (n, n_λ)
        lhs = beta @ self.weights.T
        if self.per_scenario:
            lhs = np.hstack([beta, lhs])
        return np.max(lhs - rest, axis=1)


def lagrange_weights(options: BlockOptions, base: np.ndarray, u: int) -> np.ndarray:
    """Scenario weights λ (n_s,) from the duals of the linear relaxation (HiGHS).

    ``min t`` s.t. ``base_s − Σ_o gain_{o,s} x_o ≤ t`` for every scenario, ``Σ_{o ∈ b} x_o =
    1`` for every block, ``Σ_o size_o x_o ≤ u`` and ``0 ≤ x ≤ 1``: the worst-case problem
    with each block's choice relaxed. The duals of the scenario rows are the λ that make the
    Lagrangian bound as large as this relaxation; any λ is valid (fact 3), so a solver
    that fails or stops early only costs strength — the uniform λ is used then.
    """
    n_s = options.gain.shape[1]
    uniform = np.full(n_s, 1.0 / n_s)
    if n_s == 1:
        return uniform
    keep = _scenario_best(options)
    block, size, gain = options.block[keep], options.size[keep], options.gain[keep]
    n_opt, B = keep.size, options.n_blocks
    worst = sparse.hstack([sparse.csr_matrix(-gain.T), -np.ones((n_s, 1))])
    cap = sparse.csr_matrix(np.r_[size, 0.0][None, :].astype(float))
    choose = sparse.csr_matrix((np.ones(n_opt), (block, np.arange(n_opt))),
                               shape=(B, n_opt + 1))
    cost = np.zeros(n_opt + 1)
    cost[-1] = 1.0
    res = linprog(cost, A_ub=sparse.vstack([worst, cap]).tocsr(),
                  b_ub=np.r_[-base, float(u)], A_eq=choose, b_eq=np.ones(B),
                  bounds=[(0.0, 1.0)] * n_opt + [(None, None)], method="highs")
    if res.status != 0:
        return uniform
    lam = np.maximum(-np.asarray(res.ineqlin.marginals[:n_s]), 0.0)
    return lam / lam.sum() if lam.sum() > 0 else uniform


def _scenario_best(options: BlockOptions) -> np.ndarray:
    """Indices of the options that are, for some scenario, the best of their block and size:
    the relaxation over these alone is smaller and its duals are as valid (any λ is)."""
    group = options.block * (int(options.size.max()) + 1) + options.size
    order = np.argsort(group, kind="stable")
    starts = np.flatnonzero(np.r_[True, np.diff(group[order]) != 0])
    keep = []
    for lo, hi in zip(starts, np.r_[starts[1:], order.size]):
        members = order[lo:hi]
        keep.append(members if members.size == 1 else
                    np.unique(members[np.argmax(options.gain[members], axis=0)]))
    return np.sort(np.concatenate(keep))


def scenario_weights(aggregate: str, options: BlockOptions, base: np.ndarray, u: int):
    """The general λ rows of the Lagrangian bound: the uniform row for the mean (then the
    bound is the mean's own decomposition), the linear relaxation's duals for the worst
    case — which also takes every unit vector (the per-scenario bounds, ``per_scenario``)."""
    n_s = base.size
    if aggregate == "mean":
        return np.full((1, n_s), 1.0 / n_s)
    return lagrange_weights(options, base, u)[None, :]


def lagrangian_bound(aggregate: str, options: BlockOptions, order, base: np.ndarray,
                     u: int, lp_options: BlockOptions | None = None) -> LagrangianBound:
    """The Lagrangian bound of a problem's aggregate over ``options`` in branching ``order``
    (the weights from ``lp_options``, default ``options``)."""
    weights = scenario_weights(aggregate, options if lp_options is None else lp_options,
                               base, u)
    return LagrangianBound(weights, options, order, u, per_scenario=aggregate == "max")


_ROOT_CACHE: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def separable(problem: Problem) -> bool:
    """Whether the block and Lagrangian machinery (facts 2 and 3) is used for ``problem``.

    Not for a scenario set with random load sets (β pools several load columns), under
    ``robust = "one-failure"`` (a placement is worth its worst lost link, a max over
    subsets that is not additive over blocks), with force or stroke limits (a bounded
    correction's gain is not additive over blocks) nor with the residual measure (the
    Lagrangian weights are of β): for those the bounds fall back to the plain pool bound
    (fact 1, pooled over a random set's columns; under one-failure the lost-link bound of
    :class:`PoolBound`; with limits :class:`BoundedPoolBound`), whose validity is argued in
    ``docs/bounds.md``.
    """
    return (not problem.scenarios.random and problem.robust == "none"
            and problem.scenarios.bounds is None and problem.measure == "ratio")


def root_bound(problem: Problem) -> float:
    """A lower bound on the optimum of ``problem`` (the one every search result reports).

    The Lagrangian bound at the root (fact 3) over the coupled blocks (fact 2): enumerated
    blocks with exact gains, larger ones by their pool (fact 1), never below 0 (β ≥ 0).
    The same for a lazy scenario set (it reads Φ once to find the blocks). For a problem
    that is not :func:`separable` (random load sets, one-failure, limits, the residual
    measure) it is the plain pool bound of the root: the intact aggregate objective with
    every candidate active, q pooled over a random set's columns (a lost link never lowers
    β, so it bounds the robust value too; with limits, f = 0 stays feasible for the links a
    placement does not use, so every candidate active is not worse than any placement; with
    limits and random load sets it is the Monte Carlo estimate of every candidate active on
    the objective's fixed sample, monotone realization by realization: a bound of the
    estimate, ``docs/bounds.md``).
    Cached per scenario set, u, aggregate and robustness.
    """
    sc = problem.scenarios
    key = (problem.u, problem.aggregate, problem.robust, problem.measure)
    cache = _ROOT_CACHE.setdefault(sc, {})
    if key not in cache:
        if not separable(problem):
            every = np.arange(sc.n_candidates, dtype=np.intp)[None, :]
            bound = problem.objective().evaluate(every, intact=True).values[0]
            cache[key] = max(0.0, float(bound))
            return cache[key]
        enumerated, pooled = split_blocks(coupling_blocks(sc), problem.u, sc.n_scenarios)
        options = block_options(problem, enumerated, Objective(sc, problem.aggregate), pooled)
        base = base_beta(sc)
        bound = lagrangian_bound(problem.aggregate, options, np.arange(options.n_blocks),
                                 base, problem.u)
        cache[key] = max(0.0, float(bound(base[None, :], 0, problem.u)[0]))
    return cache[key]


def semidefinite_factor(A: np.ndarray, G: np.ndarray, floor: np.ndarray, panel: int = 64):
    """Semidefinite Cholesky ``A = L Lᵀ`` (dependent columns zero) and ``L y = G``.

    ``A`` (M, n, n), ``G`` (M, L, n), ``floor`` (M,): see :func:`pivot_threshold`. Blocked
    right-looking: the columns of a panel are eliminated one by one within the panel, then
    the trailing matrix is updated by one product per configuration (level-3 BLAS instead
    of n rank-one updates of the whole matrix). Returns L (M, n, n) lower triangular and
    y (M, L, n).
    """
    A = A.copy()
    M, n, _ = A.shape
    threshold = pivot_threshold(np.diagonal(A, axis1=1, axis2=2).T, floor)   # (n, M)
    Lf = np.zeros_like(A)
    y = np.zeros(G.shape)
    G = G.copy()
    with np.errstate(invalid="ignore", divide="ignore"):
        for p0 in range(0, n, panel):
            p1 = min(p0 + panel, n)
            for k in range(p0, p1):
                d = A[:, k, k]
                r = np.where(d > threshold[k], 1.0 / np.sqrt(d), 0.0)      # (M,)
                col = A[:, k:, k] * r[:, None]                              # (M, n-k)
                Lf[:, k:, k] = col
                y[:, :, k] = G[:, :, k] * r[:, None]
                A[:, k + 1:, k + 1:p1] -= col[:, 1:, None] * col[:, None, 1:p1 - k]
                G[:, :, k + 1:p1] -= y[:, :, k, None] * col[:, None, 1:p1 - k]
            below = Lf[:, p1:, p0:p1]                                       # (M, n-p1, b)
            A[:, p1:, p1:] -= below @ below.transpose(0, 2, 1)
            G[:, :, p1:] -= y[:, :, p0:p1] @ below.transpose(0, 2, 1)
    return Lf, y


class PoolBound:
    """β_s(C ∪ R) per scenario for batches of nodes over ranked candidates (fact 1).

    ``order`` (n,): candidate positions by rank (all candidates or one pooled block). A node
    is an (n, k) array of ranks C = {i_1 < … < i_k}; its pool R is every rank above i_k.
    Φ of every configuration is factored once in *reversed* rank order, ``Φ_rev = L Lᵀ``
    (semidefinite Cholesky) with ``L y = g_rev``: R is then a leading block of that order,
    ``q(R) = Σ_{p<|R|} y_p²``, and adding C is a Schur complement of k rows,
    ``Ã = Φ_CC − L_{C,R} L_{C,R}ᵀ``, ``g̃ = g_C − L_{C,R} y_R``, ::

        q(C ∪ R) = Σ_{p<|R|} y_p² + g̃ᵀ Ã⁺ g̃,

    O(k² ``|R|``) per scenario instead of a factorization of size ``|C ∪ R|`` per node; ``Ã⁺`` uses
    the objective's semidefinite reduction and thresholds. Random load sets sum q over
    their columns before β (``ScenarioSet.pool``), as the objective does.

    Under ``robust = "one-failure"`` a completion T is worth ``max_k aggregate β(C ∪ T \\
    {k})``, and for a lost link k in C, ``C ∪ T \\ {k} ⊆ (C \\ {k}) ∪ R``; so the aggregate
    bound of a node (:meth:`__call__`) is the largest of ``aggregate β(C ∪ R)`` and
    ``aggregate β((C \\ {k}) ∪ R)`` over k in C (the same pool). :meth:`betas` stays the
    intact per-scenario bound, which alone is valid too (losing a link never helps).
    """

    def __init__(self, problem: Problem, order: np.ndarray, chunk_bytes: int = 16 * 2**20):
        sc = problem.scenarios
        self.aggregate = problem.aggregate
        self.robust = problem.robust == "one-failure"
        self.pool = sc.pool
        rev = np.asarray(order, dtype=np.intp)[::-1]
        self.c = rev.size
        self.chunk_bytes = chunk_bytes
        self.rev, self.Phi = rev, sc.Phi                        # Φ in reversed rank order
        self.G = sc.g[:, :, rev]                                            # (M, C, n)
        self.floor = noise_floor(sc)
        self.diag = sc.diagonal()[:, rev]                                   # (M, n)
        self.Lf, self.y = semidefinite_factor(sc.Phi[:, rev][:, :, rev], self.G, self.floor)
        self.y2 = np.concatenate([np.zeros(self.y.shape[:2] + (1,)),
                                  np.cumsum(self.y ** 2, axis=2)], axis=2)  # (M, C, n+1)
        self.corrects = sc.twoV > 0
        self.twoV = np.where(self.corrects, sc.twoV, 1.0)
        self.measured = partial(measured, twoV=sc.twoV, objective=sc.objective,
                                measure=problem.measure)       # β → the problem's measure

    def root_betas(self) -> np.ndarray:
        """The measure of each scenario (n_s,) with every ranked candidate active (β for
        the ratio measure)."""
        q = self.pool(self.y2[:, :, -1], axis=1)                            # (M, L)
        return self.measured(np.where(self.corrects, 1.0 - q / self.twoV, 0.0)).ravel()

    def root(self) -> float:
        """The aggregate bound of the empty set: every ranked candidate active."""
        beta = self.root_betas()
        return float(beta.max() if self.aggregate == "max" else beta.mean())

    def betas(self, nodes: np.ndarray, pool: np.ndarray | None = None) -> np.ndarray:
        """β_s(C ∪ R) (n, n_s) of the nodes (n, k) of ranks, ascending per row (intact);
        ``pool`` (n,): the sizes ``|R|`` (default: every rank above the node's last)."""
        nodes = np.asarray(nodes, dtype=np.intp)
        n, k = nodes.shape
        if pool is None:
            pool = self.c - 1 - nodes[:, -1] if k else np.full(n, self.c, dtype=np.intp)
        M, L = self.twoV.shape
        per = 8 * M * max(k, 1) * (3 * self.c + 2 * self.G.shape[1] + 4)
        step = max(1, self.chunk_bytes // per)
        out = np.empty((n, M * L))
        for start in range(0, n, step):
            out[start:start + step] = self._betas(nodes[start:start + step],
                                                  pool[start:start + step])
        return out

    def _aggregate(self, beta: np.ndarray) -> np.ndarray:
        return beta.max(axis=1) if self.aggregate == "max" else beta.mean(axis=1)

    def __call__(self, nodes: np.ndarray, cutoff: float = np.inf) -> np.ndarray:
        """The aggregate bound (n,) of the nodes (n, k) (with the lost-link bound under
        one-failure); ``cutoff``: a node whose bound reaches it is pruned whatever (used by
        :class:`BoundedPoolBound`)."""
        nodes = np.asarray(nodes, dtype=np.intp)
        out = self._aggregate(self.betas(nodes))
        n, k = nodes.shape
        if self.robust and k:
            pool = self.c - 1 - nodes[:, -1]
            smaller = np.stack([np.delete(nodes, j, axis=1) for j in range(k)], axis=1)
            lost = self._aggregate(self.betas(smaller.reshape(n * k, k - 1), np.repeat(pool, k)))
            out = np.maximum(out, lost.reshape(n, k).max(axis=1))
        return out

    def _betas(self, nodes: np.ndarray, pool: np.ndarray) -> np.ndarray:
        n, k = nodes.shape
        rho = self.c - 1 - nodes                                            # (n, k) reversed
        if k == 0:
            q = self.y2[:, :, pool].transpose(2, 0, 1)                      # (n, M, C)
        else:
            Lr = self.Lf[:, rho, :]                                         # (M, n, k, c)
            Lr = Lr * (np.arange(self.c) < pool[:, None])[None, :, None, :]
            C = self.rev[rho]                                               # positions
            A = self.Phi[:, C[:, :, None], C[:, None, :]]                   # (M, n, k, k)
            A = A - np.einsum("mnap,mnbp->mnab", Lr, Lr)
            G = self.G[:, :, rho] - np.einsum("mnap,mlp->mlna", Lr, self.y)  # (M, C, n, k)
            W = np.concatenate([A.transpose(2, 3, 1, 0), G.transpose(3, 1, 2, 0)], axis=1)
            diag = self.diag[:, rho]                                        # (M, n, k)
            threshold = pivot_threshold(diag.transpose(2, 1, 0), self.floor)
            q = semidefinite_reduction(W, k, threshold).transpose(1, 2, 0)  # (n, M, C)
            q = q + self.y2[:, :, pool].transpose(2, 0, 1)
        q = self.pool(q, axis=2)                                            # (n, M, L)
        return self.measured(np.where(self.corrects, 1.0 - q / self.twoV, 0.0)).reshape(n, -1)


class BoundedPoolBound(PoolBound):
    """The pool bound with force or stroke limits (``ScenarioSet.bounds``).

    f = 0 is feasible for every link of the pool a completion T does not use, so the bounded
    objective of C ∪ R is not above that of any C ∪ T, T ⊆ R (adding a link never hurts): it
    is a valid bound. The Schur form of :class:`PoolBound` is the *unbounded* value of the
    pool, below the bounded one: valid too, but weaker. So every node gets the unbounded pool
    bound first, and the nodes it leaves below ``cutoff`` the bounded objective of C ∪ R
    (one batched call per pool size: a box QP of ``|C ∪ R|`` links per scenario where a limit
    binds); the larger of the two is the bound.

    With random load sets (``ScenarioSet.sampled``) the objective is a Monte Carlo estimate
    on a fixed sample, and the Schur form's closed-form expectation of the unbounded pool is
    not below it (the sample's own unbounded value is, the closed form only up to sampling
    error): that first pass is switched off, and every node gets the bounded estimate of
    C ∪ R, which is monotone realization by realization (``docs/bounds.md``).
    """

    def __init__(self, problem: Problem, order: np.ndarray, chunk_bytes: int = 16 * 2**20):
        super().__init__(problem, order, chunk_bytes)
        self.order = np.asarray(order, dtype=np.intp)
        self.pools = problem.objective()                  # its own counters: not the search's
        self.closed_form = not problem.scenarios.sampled  # the Schur pass bounds the objective

    def root(self) -> float:
        value = self.pools.value(self.order)
        return max(super().root(), value) if self.closed_form else value

    def __call__(self, nodes: np.ndarray, cutoff: float = np.inf) -> np.ndarray:
        nodes = np.asarray(nodes, dtype=np.intp)
        out = (super().__call__(nodes) if self.closed_form
               else np.full(nodes.shape[0], -np.inf))
        if nodes.shape[1] == 0:
            return np.maximum(out, self.root())
        open_ = np.flatnonzero(out < cutoff)
        last = nodes[open_, -1]
        for rank in np.unique(last):
            rows = open_[last == rank]
            pool = np.broadcast_to(np.arange(rank + 1, self.c), (rows.size, self.c - rank - 1))
            X = np.sort(self.order[np.hstack([nodes[rows], pool])], axis=1)
            out[rows] = np.maximum(out[rows], self.pools(X))
        return out
