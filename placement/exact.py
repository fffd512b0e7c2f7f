"""Exact placement: exhaustive enumeration and a certified branch-and-bound.

:func:`exhaustive` evaluates all C(c, u) sets in lexicographic order, in blocks that are
evaluated in parallel (joblib) and vectorized; blocks do not depend on ``n_jobs``, and ties
go to the lexicographically first set, so the answer never depends on the parallel setting.

:func:`branch_and_bound` uses the monotonicity of the correction (adding a link never raises
any β_s, eqs 22-27): for a partial set C whose completions draw from the pool R,

    max_s β_s(C ∪ R) ≤ max_s β_s(C ∪ T)    for every completion T ⊆ R,

(and the same for the mean), so a node whose bound is not below the incumbent (by more than
a round-off margin ``tol``) is pruned; the root's bound, β with every candidate active,
certifies an incumbent at once when it is reached.

The bound is cheap. Candidates are ranked and a node C = {i_1 < … < i_k} (ranks) draws from
the suffix R = {i > i_k}. The ranks are built from the back so that every suffix pool is as
weak as a greedy choice makes it (:func:`weakest_pool_order`): pools that correct little
give high bounds and prune early. Factor every configuration's
Φ once in *reversed* rank order, ``Φ_rev = L Lᵀ`` (semidefinite Cholesky), with the forward
solves ``L y = g_rev``. The suffix R is then a leading block of the reversed order, so its
factor is the leading block of L and ``q(R) = Σ_{p<|R|} y_p²``; adding C is a Schur
complement of k rows, ``Ã = Φ_CC − L_{C,R} L_{C,R}ᵀ``, ``g̃ = g_C − L_{C,R} y_R``, and

    q(C ∪ R) = Σ_{p<|R|} y_p² + g̃ᵀ Ã⁺ g̃,

which costs O(k² |R|) per scenario instead of a |C ∪ R|-sized factorization per node.
"""

from __future__ import annotations

import itertools
import math
import time

import numpy as np

from .baselines import exchange, forward_selection
from .objective import noise_floor, pivot_threshold, semidefinite_reduction
from .parallel import parallel_map
from .scenarios import PlacementError
from .search import Problem, SearchResult, make_result

#: default largest C(c, u) that :func:`exhaustive` agrees to enumerate
EXHAUSTIVE_LIMIT = 5_000_000
#: placements per enumeration block (a joblib task)
BLOCK = 250_000
#: a node is pruned unless its bound is below the incumbent by more than this margin
BOUND_TOL = 1e-12
#: nodes per batch of bound evaluations in branch-and-bound
NODE_BATCH = 2048


# ---------------------------------------------------------------------------------------
# exhaustive enumeration
# ---------------------------------------------------------------------------------------

def _pairs(c: int) -> tuple[np.ndarray, np.ndarray]:
    """All pairs i < j < c in lexicographic order (n, 2) and ``start[a]``: first pair with i ≥ a."""
    i, j = np.triu_indices(c, k=1)
    pairs = np.column_stack([i, j]).astype(np.intp)
    start = np.searchsorted(i, np.arange(c + 1))
    return pairs, start


def _prefix_blocks(c: int, u: int, block: int) -> list[np.ndarray]:
    """Lexicographic prefixes (first u−2 elements) grouped into blocks of about ``block`` sets."""
    k = u - 2
    if k <= 0:
        return [np.zeros((1, 0), dtype=np.intp)]
    prefixes = np.array(list(itertools.combinations(range(c - 2), k)), dtype=np.intp)
    tail = c - 1 - prefixes[:, -1]
    counts = tail * (tail - 1) // 2
    cum = np.cumsum(counts)
    cuts = np.searchsorted(cum, np.arange(block, int(cum[-1]), block), side="left") + 1
    return [p for p in np.split(prefixes, np.unique(cuts)) if p.size]


def _expand(prefixes: np.ndarray, c: int, u: int) -> np.ndarray:
    """Every set of size u that extends one of ``prefixes`` (n, u−2) by a pair, lex order."""
    if u == 1:
        return np.arange(c, dtype=np.intp)[:, None]
    pairs, start = _pairs(c)
    if prefixes.shape[1] == 0:
        return pairs
    first = start[prefixes[:, -1] + 1]
    counts = pairs.shape[0] - first
    offsets = np.cumsum(counts) - counts
    rows = np.repeat(np.arange(prefixes.shape[0]), counts)
    idx = np.arange(int(counts.sum())) - offsets[rows] + first[rows]
    return np.hstack([prefixes[rows], pairs[idx]])


def _exhaustive_block(problem: Problem, prefixes: np.ndarray):
    """(best value, best set, evaluations, scenario evaluations) of one block (joblib task)."""
    objective = problem.objective()
    X = _expand(prefixes, problem.n_candidates, problem.u)
    if problem.constrained:
        X = X[problem.feasible(X)]
    if X.shape[0] == 0:
        return np.inf, None, 0, 0
    values = objective(X)
    k = int(np.argmin(values))
    return float(values[k]), X[k], objective.evaluations, objective.scenario_evaluations


def exhaustive(problem: Problem, seed=None, n_jobs=None, limit: int = EXHAUSTIVE_LIMIT,
               block: int = BLOCK) -> SearchResult:
    """Evaluate every placement; refuse when C(c, u) exceeds ``limit`` (raise it to go on)."""
    started = time.perf_counter()
    c, u = problem.n_candidates, problem.u
    total = math.comb(c, u)
    if total > limit:
        raise PlacementError(f"{problem.scenarios.source}: exhaustive search over C({c}, {u}) = "
                             f"{total:,} placements exceeds the limit of {limit:,} "
                             f"(raise it with limit=..., or use method 'bnb' or 'ga')")
    blocks = _prefix_blocks(c, u, block)
    parts = parallel_map(_exhaustive_block, [(problem, p) for p in blocks], n_jobs=n_jobs)
    objective = problem.objective()
    best, best_value, rows = None, np.inf, []
    for value, X, n_eval, n_scen in parts:
        objective.evaluations += n_eval
        objective.scenario_evaluations += n_scen
        if value < best_value:
            best, best_value = X, value
        rows.append((len(rows) + 1, best_value, np.nan, objective.evaluations))
    return make_result(problem, "exhaustive", best, objective, started, rows,
                       info={"placements": total, "blocks": len(blocks)},
                       message=f"all {objective.evaluations:,} feasible placements evaluated")


# ---------------------------------------------------------------------------------------
# branch-and-bound
# ---------------------------------------------------------------------------------------

def semidefinite_factor(A: np.ndarray, G: np.ndarray, floor: np.ndarray):
    """Semidefinite Cholesky ``A = L Lᵀ`` (dependent columns zero) and ``L y = G``.

    ``A`` (M, n, n), ``G`` (M, L, n), ``floor`` (M,): see :func:`pivot_threshold`.
    Returns L (M, n, n) lower triangular and y (M, L, n).
    """
    A = A.copy()
    M, n, _ = A.shape
    threshold = pivot_threshold(np.diagonal(A, axis1=1, axis2=2).T, floor)   # (n, M)
    Lf = np.zeros_like(A)
    y = np.zeros(G.shape)
    G = G.copy()
    with np.errstate(invalid="ignore", divide="ignore"):
        for k in range(n):
            d = A[:, k, k]
            r = np.where(d > threshold[k], 1.0 / np.sqrt(d), 0.0)          # (M,)
            col = A[:, k:, k] * r[:, None]                                  # (M, n-k)
            Lf[:, k:, k] = col
            y[:, :, k] = G[:, :, k] * r[:, None]
            A[:, k + 1:, k + 1:] -= col[:, 1:, None] * col[:, None, 1:]
            G[:, :, k + 1:] -= y[:, :, k, None] * col[:, None, 1:]
    return Lf, y


class PoolBound:
    """``aggregate_s β_s(C ∪ suffix)`` for batches of nodes (see the module docstring).

    ``order`` (c,): candidate positions by rank. Nodes are (n, k) arrays of ranks, ascending
    per row; the pool of a node is every rank above its last one.
    """

    def __init__(self, problem: Problem, order: np.ndarray, chunk_bytes: int = 16 * 2**20):
        sc = problem.scenarios
        self.aggregate = problem.aggregate
        self.c = sc.n_candidates
        self.chunk_bytes = chunk_bytes
        rev = np.asarray(order, dtype=np.intp)[::-1]
        self.A = sc.Phi[:, rev][:, :, rev]                                  # (M, c, c)
        self.G = sc.g[:, :, rev]                                            # (M, L, c)
        self.floor = noise_floor(sc)
        self.Lf, self.y = semidefinite_factor(self.A, self.G, self.floor)
        self.y2 = np.concatenate([np.zeros(self.y.shape[:2] + (1,)),
                                  np.cumsum(self.y ** 2, axis=2)], axis=2)  # (M, L, c+1)
        self.corrects = sc.twoV > 0
        self.twoV = np.where(self.corrects, sc.twoV, 1.0)
        self.evaluations = 0

    def root(self) -> float:
        """The bound of the empty set: every candidate active."""
        beta = np.where(self.corrects, 1.0 - self.y2[:, :, -1] / self.twoV, 0.0)
        self.evaluations += 1
        return float(beta.max() if self.aggregate == "max" else beta.mean())

    def __call__(self, nodes: np.ndarray) -> np.ndarray:
        nodes = np.asarray(nodes, dtype=np.intp)
        M, L = self.twoV.shape
        per = 8 * M * nodes.shape[1] * (3 * self.c + 2 * L + 4)
        step = max(1, self.chunk_bytes // per)
        out = np.empty(nodes.shape[0])
        for start in range(0, nodes.shape[0], step):
            out[start:start + step] = self._bound(nodes[start:start + step])
        self.evaluations += nodes.shape[0]
        return out

    def _bound(self, nodes: np.ndarray) -> np.ndarray:
        n, k = nodes.shape
        rho = self.c - 1 - nodes                                            # (n, k) reversed
        pool = self.c - 1 - nodes[:, -1]                                    # (n,) |R|
        Lr = self.Lf[:, rho, :]                                             # (M, n, k, c)
        Lr = Lr * (np.arange(self.c) < pool[:, None])[None, :, None, :]
        A = self.A[:, rho[:, :, None], rho[:, None, :]]                     # (M, n, k, k)
        A = A - np.einsum("mnap,mnbp->mnab", Lr, Lr)
        G = self.G[:, :, rho] - np.einsum("mnap,mlp->mlna", Lr, self.y)     # (M, L, n, k)
        W = np.concatenate([A.transpose(2, 3, 1, 0), G.transpose(3, 1, 2, 0)], axis=1)
        diag = np.diagonal(self.A, axis1=1, axis2=2)[:, rho]                # (M, n, k)
        threshold = pivot_threshold(diag.transpose(2, 1, 0), self.floor)
        q = semidefinite_reduction(W, k, threshold).transpose(1, 2, 0)      # (n, M, L)
        q += self.y2[:, :, pool].transpose(2, 0, 1)
        beta = np.where(self.corrects, 1.0 - q / self.twoV, 0.0).reshape(n, -1)
        return beta.max(axis=1) if self.aggregate == "max" else beta.mean(axis=1)


def weakest_pool_order(problem: Problem) -> np.ndarray:
    """Candidate positions by rank: the last rank is the rod whose pool of one corrects
    least, each earlier rank the rod whose addition lowers the pool's aggregate β least.

    A greedy pivoted semidefinite Cholesky of every configuration's Φ at once: at step t
    the pool P_t (the last t ranks) is factored, the Schur complements give the gain
    ``y_j² = g̃_j² / d_j`` of each remaining rod j, and the rod leaving the largest
    aggregate β(P_t ∪ {j}) is ranked next (ties: lowest position).
    """
    sc = problem.scenarios
    A, G = sc.Phi.copy(), sc.g.copy()
    c = sc.n_candidates
    threshold = pivot_threshold(np.diagonal(A, axis1=1, axis2=2), noise_floor(sc)[:, None])
    corrects = sc.twoV > 0
    twoV = np.where(corrects, sc.twoV, 1.0)
    q = np.zeros(sc.twoV.shape)
    left = np.arange(c)
    picked = []
    with np.errstate(invalid="ignore", divide="ignore"):
        for _ in range(c):
            d = A[:, left, left]                                           # (M, n)
            r = np.where(d > threshold[:, left], 1.0 / np.sqrt(d), 0.0)
            y = G[:, :, left] * r[:, None, :]                              # (M, L, n)
            qn = q[:, :, None] + y * y
            beta = np.where(corrects[:, :, None], 1.0 - qn / twoV[:, :, None], 0.0)
            beta = beta.reshape(-1, left.size)
            k = int(np.argmax(beta.max(axis=0) if problem.aggregate == "max" else beta.mean(axis=0)))
            j = left[k]
            col = A[:, :, j] * r[:, k, None]                               # (M, c)
            A -= col[:, :, None] * col[:, None, :]
            G -= y[:, :, k, None] * col[:, None, :]
            q = qn[:, :, k]
            picked.append(j)
            left = np.delete(left, k)
    return np.array(picked[::-1], dtype=np.intp)


def _children(nodes: np.ndarray, c: int, u: int) -> np.ndarray:
    """Every child of the nodes (n, k): append a rank j > last with room for the rest."""
    k = nodes.shape[1]
    last = nodes[:, -1] if k else np.full(nodes.shape[0], -1)
    hi = c - u + k                                   # largest rank for the (k+1)-th element
    counts = np.maximum(hi - last, 0)
    rows = np.repeat(np.arange(nodes.shape[0]), counts)
    offsets = np.cumsum(counts) - counts
    j = np.arange(int(counts.sum())) - offsets[rows] + last[rows] + 1
    return np.column_stack([nodes[rows], j]).astype(np.intp)


class _BranchAndBound:
    def __init__(self, problem, objective, order, value, best, node_batch, tol):
        self.problem, self.objective, self.order = problem, objective, order
        self.value, self.best = value, best
        self.node_batch, self.tol = node_batch, tol
        self.bound = PoolBound(problem, order)
        self.pruned = 0
        self.leaves = 0
        self.rows = []

    def feasible(self, nodes):
        return nodes[self.problem.feasible(self.order[nodes])]

    def explore(self, nodes: np.ndarray) -> None:
        """Depth-first over batches: bound, prune, expand the survivors best-bound first."""
        nodes = self.feasible(nodes)
        if nodes.shape[0] == 0:
            return
        if nodes.shape[1] == self.problem.u:
            X = np.sort(self.order[nodes], axis=1)
            values = self.objective(X)
            self.leaves += X.shape[0]
            k = int(np.argmin(values))
            if values[k] < self.value:
                self.value, self.best = float(values[k]), X[k]
            self.rows.append((len(self.rows) + 1, self.value, float(values.mean()),
                              self.objective.evaluations, self.bound.evaluations, self.leaves))
            return
        bounds = self.bound(nodes)
        keep = bounds < self.value - self.tol
        self.pruned += int(np.sum(~keep))
        nodes = nodes[keep][np.argsort(bounds[keep], kind="stable")]
        children = _children(nodes, self.problem.n_candidates, self.problem.u)
        for start in range(0, children.shape[0], self.node_batch):
            self.explore(children[start:start + self.node_batch])


def branch_and_bound(problem: Problem, seed=None, n_jobs=None, node_batch: int = NODE_BATCH,
                     tol: float = BOUND_TOL) -> SearchResult:
    """Certified optimum by branch-and-bound (deterministic; ``seed``/``n_jobs`` unused).

    Incumbent from greedy + swap; candidates ranked by :func:`weakest_pool_order`. A node
    is pruned unless its pool bound is below the incumbent by more than ``tol``, so no
    placement beats the returned one by more than ``tol`` (plus round-off). ``info``:
    ``nodes`` (bounds computed + complete sets evaluated), ``bounds``, ``leaves``,
    ``pruned``, ``incumbent`` (the start value), ``root_bound``, ``certified``.
    """
    if problem.scenarios.lazy:
        raise PlacementError(f"{problem.scenarios.source}: bnb factors the whole Φ of every "
                             f"configuration and the scenario set is lazy (Φ on demand): use "
                             f"ga, greedy+swap or random, or build it with storage='dense'")
    started = time.perf_counter()
    objective = problem.objective()
    S, _ = forward_selection(problem, objective)
    S, value, _ = exchange(problem, objective, S)
    start_value = value
    order = weakest_pool_order(problem)
    bb = _BranchAndBound(problem, objective, order, value, S, node_batch, tol)
    root = bb.bound.root()
    if root < value - tol:
        bb.explore(_children(np.zeros((1, 0), dtype=np.intp), problem.n_candidates, problem.u))
    info = {"nodes": bb.bound.evaluations + bb.leaves, "bounds": bb.bound.evaluations,
            "leaves": bb.leaves, "pruned": bb.pruned, "incumbent": start_value, "root_bound": root,
            "certified": True, "placements": math.comb(problem.n_candidates, problem.u)}
    rows = [dict(zip(("iteration", "best", "mean", "evaluations", "bounds", "leaves"), r))
            for r in bb.rows]
    return make_result(problem, "bnb", bb.best, objective, started, rows, info=info,
                       message=f"certified optimum ({info['nodes']:,} nodes, "
                               f"{bb.leaves:,} of {info['placements']:,} placements evaluated)")
