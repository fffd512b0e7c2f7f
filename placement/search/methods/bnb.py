"""Certified branch-and-bound: the optimum, proven by the monotone pool bound.

:class:`BranchAndBound` uses the monotonicity of the correction (adding a link never raises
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
Load sets with random errors sum q over their columns before β, as the objective does.

Under ``robust = "one-failure"`` a completion T is worth ``max_k aggregate β(C ∪ T \\ {k})``,
and for a lost link k in C, ``C ∪ T \\ {k} ⊆ (C \\ {k}) ∪ R``; so the bound of a node is the
largest of ``aggregate β(C ∪ R)`` and ``aggregate β((C \\ {k}) ∪ R)`` over k in C — k + 1
pool bounds of the same form, the pool still the suffix after C's last rank. At a leaf
(R empty) it is the placement's own value.

With force or stroke limits (:mod:`vgtcore.limits`) the bound still holds: f = 0 is feasible
for every link of a completion that C ∪ T does not use, so the bounded β of C ∪ R is not
above that of any C ∪ T, T ⊆ R (adding a link never hurts). The Schur form above is the
*unbounded* value of the pool, which is below the bounded one and so a valid but weaker
bound; :class:`BoundedPoolBound` takes it first and, for the nodes it does not prune,
evaluates the bounded value of C ∪ R itself (the batched objective with limits, a box QP of
|C ∪ R| links per scenario where a limit binds), the larger of the two being the bound.
Both are in the problem's measure (β, or the residual: each an increasing function of β per
scenario, so the order of values and bounds is kept).

The search is depth first over batches of nodes, written as an explicit stack so that it
fits the driver protocol (a step pops one batch: leaves are evaluated, inner nodes bounded,
pruned, sorted best bound first and their children pushed in batches of ``node_batch``), and
its state — the stack, the incumbent and the counters — is a checkpoint like any other.
"""


from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from placement.errors import PlacementError
from placement.search.driver import SearchMethod
from placement.search.methods.local import exchange, forward_selection
from placement.search.measures import measured
from placement.search.objective import noise_floor, pivot_threshold, semidefinite_reduction
from placement.search.options import check_options, option
from placement.search.problem import Problem
from placement.search.state import RunState

#: a node is pruned unless its bound is below the incumbent by more than this margin
BOUND_TOL = 1e-12
#: nodes per batch of bound evaluations
NODE_BATCH = 2048
#: history columns of branch-and-bound
HISTORY = ("iteration", "best", "mean", "evaluations", "bounds", "leaves")


@dataclass(frozen=True)
class BnbOptions:
    """Options of the ``"bnb"`` method."""

    node_batch: int = option(NODE_BATCH, "int", lower=1, doc="nodes per batch of bounds")
    tol: float = option(BOUND_TOL, "float", lower=0.0,
                        doc="prune unless the bound is below the incumbent by more than this")

    def __post_init__(self):
        check_options(self, "bnb", PlacementError)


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
        self.robust = problem.robust == "one-failure"
        self.pool = sc.pool
        self.measure = lambda beta: measured(beta, sc.twoV, sc.objective, problem.measure)
        self.c = sc.n_candidates
        self.chunk_bytes = chunk_bytes
        rev = np.asarray(order, dtype=np.intp)[::-1]
        self.A = sc.Phi[:, rev][:, :, rev]                                  # (M, c, c)
        self.G = sc.g[:, :, rev]                                            # (M, C, c)
        self.floor = noise_floor(sc)
        self.Lf, self.y = semidefinite_factor(self.A, self.G, self.floor)
        self.y2 = np.concatenate([np.zeros(self.y.shape[:2] + (1,)),
                                  np.cumsum(self.y ** 2, axis=2)], axis=2)  # (M, C, c+1)
        self.corrects = sc.twoV > 0
        self.twoV = np.where(self.corrects, sc.twoV, 1.0)
        self.evaluations = 0

    def root(self) -> float:
        """The bound of the empty set: every candidate active."""
        q = self.pool(self.y2[:, :, -1], axis=1)
        beta = self.measure(np.where(self.corrects, 1.0 - q / self.twoV, 0.0))
        self.evaluations += 1
        return float(beta.max() if self.aggregate == "max" else beta.mean())

    def __call__(self, nodes: np.ndarray, cutoff: float = np.inf) -> np.ndarray:
        """The bounds (n,) of the nodes (n, k) (``cutoff``: a node whose bound reaches it
        will be pruned whatever; :class:`BoundedPoolBound` uses it)."""
        nodes = np.asarray(nodes, dtype=np.intp)
        n, k = nodes.shape
        per = 8 * self.twoV.shape[0] * max(k, 1) * (3 * self.c + 2 * self.G.shape[1] + 4)
        step = max(1, self.chunk_bytes // (per * (k + 1 if self.robust else 1)))
        out = np.empty(n)
        for start in range(0, n, step):
            part = nodes[start:start + step]
            pool = self.c - 1 - part[:, -1]                                 # (n,) |R|
            out[start:start + step] = self._bound(part, pool)
            if self.robust:
                out[start:start + step] = np.maximum(out[start:start + step],
                                                     self._lost_link_bound(part, pool))
        self.evaluations += n
        return out

    def _lost_link_bound(self, nodes: np.ndarray, pool: np.ndarray) -> np.ndarray:
        """``max_k aggregate β((C \\ {k}) ∪ R)`` (n,) over the links k of each node C."""
        n, k = nodes.shape
        smaller = np.stack([np.delete(nodes, j, axis=1) for j in range(k)], axis=1)
        values = self._bound(smaller.reshape(n * k, k - 1), np.repeat(pool, k))
        return values.reshape(n, k).max(axis=1)

    def _bound(self, nodes: np.ndarray, pool: np.ndarray) -> np.ndarray:
        """``aggregate β(C ∪ R)`` (n,) of nodes C (n, k) with pools of sizes ``pool`` (n,)
        (the pool of a node is the suffix of that many ranks, all above its own)."""
        n, k = nodes.shape
        rho = self.c - 1 - nodes                                            # (n, k) reversed
        Lr = self.Lf[:, rho, :]                                             # (M, n, k, c)
        Lr = Lr * (np.arange(self.c) < pool[:, None])[None, :, None, :]
        A = self.A[:, rho[:, :, None], rho[:, None, :]]                     # (M, n, k, k)
        A = A - np.einsum("mnap,mnbp->mnab", Lr, Lr)
        G = self.G[:, :, rho] - np.einsum("mnap,mlp->mlna", Lr, self.y)     # (M, C, n, k)
        W = np.concatenate([A.transpose(2, 3, 1, 0), G.transpose(3, 1, 2, 0)], axis=1)
        diag = np.diagonal(self.A, axis1=1, axis2=2)[:, rho]                # (M, n, k)
        threshold = pivot_threshold(diag.transpose(2, 1, 0), self.floor)
        q = semidefinite_reduction(W, k, threshold).transpose(1, 2, 0)      # (n, M, C)
        q = self.pool(q + self.y2[:, :, pool].transpose(2, 0, 1), axis=2)   # (n, M, L)
        beta = self.measure(np.where(self.corrects, 1.0 - q / self.twoV, 0.0)).reshape(n, -1)
        return beta.max(axis=1) if self.aggregate == "max" else beta.mean(axis=1)


class BoundedPoolBound(PoolBound):
    """The pool bound with force limits (module docstring): the unbounded pool bound, then,
    for the nodes it leaves below ``cutoff``, the bounded objective of C ∪ R (grouped by
    pool size, one batched call per size), the larger of the two."""

    def __init__(self, problem: Problem, order: np.ndarray, chunk_bytes: int = 16 * 2**20):
        super().__init__(problem, order, chunk_bytes)
        self.order = np.asarray(order, dtype=np.intp)
        self.pools = problem.objective()                  # its own counters: not the search's

    def root(self) -> float:
        return max(super().root(), self.pools.value(np.arange(self.c)))

    def __call__(self, nodes: np.ndarray, cutoff: float = np.inf) -> np.ndarray:
        nodes = np.asarray(nodes, dtype=np.intp)
        out = super().__call__(nodes)
        open_ = np.flatnonzero(out < cutoff)
        last = nodes[open_, -1]
        for size in np.unique(last):
            rows = open_[last == size]
            pool = np.broadcast_to(np.arange(size + 1, self.c), (rows.size, self.c - size - 1))
            X = np.sort(self.order[np.hstack([nodes[rows], pool])], axis=1)
            out[rows] = np.maximum(out[rows], self.pools(X))
        return out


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
    q = np.zeros(sc.g.shape[:2])                                           # (M, C)
    left = np.arange(c)
    picked = []
    with np.errstate(invalid="ignore", divide="ignore"):
        for _ in range(c):
            d = A[:, left, left]                                           # (M, n)
            r = np.where(d > threshold[:, left], 1.0 / np.sqrt(d), 0.0)
            y = G[:, :, left] * r[:, None, :]                              # (M, C, n)
            qn = q[:, :, None] + y * y
            beta = np.where(corrects[:, :, None],
                            1.0 - sc.pool(qn, axis=1) / twoV[:, :, None], 0.0)
            beta = measured(beta.transpose(2, 0, 1), sc.twoV, sc.objective,
                            problem.measure).transpose(1, 2, 0).reshape(-1, left.size)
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


@dataclass(frozen=True, eq=False)
class BnbState(RunState):
    """A :class:`RunState` whose ``stack`` holds the node batches still to explore (the last
    one next), each an (n, k) array of ranks."""

    stack: tuple = ()

    def to_arrays(self):
        shapes = np.array([b.shape for b in self.stack], dtype=np.intp).reshape(-1, 2)
        flat = np.concatenate([b.ravel() for b in self.stack]) if self.stack else \
            np.zeros(0, dtype=np.intp)
        return {**super().to_arrays(), "stack_shapes": shapes, "stack_nodes": flat}

    @classmethod
    def from_arrays(cls, d):
        base = RunState.from_arrays({k: v for k, v in d.items() if not k.startswith("stack")})
        sizes = np.prod(d["stack_shapes"], axis=1) if len(d["stack_shapes"]) else []
        parts = np.split(np.asarray(d["stack_nodes"], dtype=np.intp), np.cumsum(sizes)[:-1]) \
            if len(sizes) else []
        stack = tuple(p.reshape(shape) for p, shape in zip(parts, d["stack_shapes"]))
        return cls(**{f: getattr(base, f) for f in base.__dataclass_fields__}, stack=stack)


class BranchAndBound(SearchMethod):
    """Certified optimum by branch-and-bound (deterministic; the seed is not used).

    Incumbent from greedy + swap; candidates ranked by :func:`weakest_pool_order`. A node is
    pruned unless its pool bound is below the incumbent by more than ``tol``, so no placement
    beats the returned one by more than ``tol`` (plus round-off). ``info``: ``nodes``
    (bounds computed + complete sets evaluated), ``bounds``, ``leaves``, ``pruned``,
    ``incumbent`` (the start value), ``root_bound``, ``certified``, ``placements``.
    """

    name = "bnb"
    Options = BnbOptions
    history_columns = HISTORY

    def __init__(self, problem, options=None, n_jobs=None):
        if problem.scenarios.lazy:
            raise PlacementError(f"{problem.scenarios.source}: bnb factors the whole Φ of every "
                                 f"configuration and the scenario set is lazy (Φ on demand): "
                                 f"use ga, greedy+swap or random, or build it with "
                                 f"storage='dense'")
        super().__init__(problem, options, n_jobs)
        self.order = weakest_pool_order(problem)
        bound = PoolBound if problem.scenarios.bounds is None else BoundedPoolBound
        self.bound = bound(problem, self.order)

    def start(self, seed) -> BnbState:
        objective = self.counted(RunState())
        self.bound.evaluations = 0
        S, _ = forward_selection(self.problem, objective)
        S, value, _ = exchange(self.problem, objective, S)
        root = self.bound.root()
        c, u = self.problem.n_candidates, self.problem.u
        stack = ()
        if root < value - self.options.tol:
            stack = (_children(np.zeros((1, 0), dtype=np.intp), c, u),)
        data = {"incumbent": np.array(value), "root_bound": np.array(root),
                "bounds": np.array(self.bound.evaluations), "leaves": np.array(0),
                "pruned": np.array(0)}
        state = BnbState(best=S, value=value, evaluations=objective.evaluations,
                         scenario_evaluations=objective.scenario_evaluations,
                         history=np.zeros((0, len(HISTORY))), data=data, stack=stack)
        return replace(state, message=self._message(state))

    def advance(self, state: BnbState) -> BnbState:
        objective = self.counted(state)
        self.bound.evaluations = int(state.data["bounds"])
        nodes, stack = state.stack[-1], state.stack[:-1]
        nodes = nodes[self.problem.feasible(self.order[nodes])]
        data = dict(state.data)
        best, value, rows = state.best, state.value, []
        if nodes.shape[0] and nodes.shape[1] == self.problem.u:
            X = np.sort(self.order[nodes], axis=1)
            values = objective(X)
            data["leaves"] = np.array(int(data["leaves"]) + X.shape[0])
            k = int(np.argmin(values))
            if values[k] < value:
                best, value = X[k], float(values[k])
            rows = [(state.history.shape[0] + 1, value, float(values.mean()),
                     objective.evaluations, self.bound.evaluations, int(data["leaves"]))]
        elif nodes.shape[0]:
            bounds = self.bound(nodes, value - self.options.tol)
            keep = bounds < value - self.options.tol
            data["pruned"] = np.array(int(data["pruned"]) + int(np.sum(~keep)))
            nodes = nodes[keep][np.argsort(bounds[keep], kind="stable")]
            children = _children(nodes, self.problem.n_candidates, self.problem.u)
            batch = self.options.node_batch
            chunks = [children[i:i + batch] for i in range(0, children.shape[0], batch)]
            stack = stack + tuple(reversed(chunks))
        data["bounds"] = np.array(self.bound.evaluations)
        nxt = replace(state.advanced(objective, rows, best=best, value=value, data=data),
                      stack=stack)
        return replace(nxt, message=self._message(nxt))

    def _message(self, state: BnbState) -> str:
        if state.stack:
            return ""
        nodes = int(state.data["bounds"]) + int(state.data["leaves"])
        return (f"certified optimum ({nodes:,} nodes, {int(state.data['leaves']):,} of "
                f"{math.comb(self.problem.n_candidates, self.problem.u):,} placements "
                f"evaluated)")

    def state_from_arrays(self, arrays) -> BnbState:
        return BnbState.from_arrays(arrays)

    def result_info(self, state, seq) -> dict:
        d = {k: v.item() for k, v in state.data.items()}
        return {"nodes": d["bounds"] + d["leaves"], "bounds": d["bounds"], "leaves": d["leaves"],
                "pruned": d["pruned"], "incumbent": d["incumbent"], "root_bound": d["root_bound"],
                "certified": True,
                "placements": math.comb(self.problem.n_candidates, self.problem.u)}
