"""The branch-and-bound tree: its nodes, their bounds and children, and the exploration of a
subtree — what :mod:`placement.search.methods.bnb` drives, round by round.

The candidates split into coupled blocks (:func:`~placement.search.lower_bounds.coupling_blocks`).
Blocks with few enough subsets are *enumerated*: each of their subsets is an option with
exact gains (:class:`~placement.search.lower_bounds.BlockOptions`). The rest are *pooled*: their
rods are ranked (:func:`weakest_pool_order`) and branched one at a time with the pool bound.
A node fixes part of the placement in two phases:

* **pooled phase** (items ``LARGE``): C is a set of pooled ranks, its pool every rank above
  the last; its bound is the Lagrangian bound with β_s(C ∪ R) (the pool bound) as the fixed
  part and every slot left open to the enumerated blocks. Its children append one rank
  above the last, and one more child (items ``ENTER``) stops there: C is final, the
  enumerated blocks take the remaining slots;
* **enumerated phase** (items ``SMALL``): the blocks are decided one at a time in branching
  order, a node at level j holding the exact per-scenario β of what it has fixed (additive
  over blocks); its bound is the Lagrangian bound ``max_λ [λ·β_C − D_λ(j, r)]`` and its
  children are the options of block j that fit. Children are kept as (parent row, option)
  pairs beside one copy of their parents' arrays, so a block of 2,000 options does not
  multiply the memory of a batch by 2,000.

A node whose bound is not below the incumbent by more than ``tol`` is pruned; a node with u
links is a leaf, scored by the objective itself. Every node also keeps the bound of its
parent (valid for it: its subtree is part of its parent's), so the least bound over the open
nodes is a lower bound on the optimum at any time (:func:`open_bound`).
"""

from __future__ import annotations

import copy
import time
from dataclasses import dataclass

import numpy as np

from placement.search.lower_bounds import (
    BlockOptions,
    BoundedPoolBound,
    PoolBound,
    base_beta,
    block_options,
    coupling_blocks,
    lagrangian_bound,
    scenario_gains,
    separable,
    split_blocks,
)
from placement.search.objective.batched import noise_floor, pivot_threshold
from placement.search.problem import Problem

LARGE, ENTER, SMALL = 0, 1, 2
#: memory of one chunk of the leaves' objective (leaves come in batches of whole items)
LEAF_CHUNK_BYTES = 8 * 2**20
#: most pooled rods ranked by :func:`weakest_pool_order` (its work grows as their cube)
RANK_LIMIT = 400


def weakest_pool_order(problem: Problem, positions=None) -> np.ndarray:
    """Candidate positions (of ``positions``, default all) by rank: the last rank is the rod
    whose pool of one corrects least, each earlier rank the rod whose addition lowers the
    pool's aggregate β least.

    A greedy pivoted semidefinite Cholesky of every configuration's Φ at once: at step t
    the pool P_t (the last t ranks) is factored, the Schur complements give the gain
    ``y_j² = g̃_j² / d_j`` of each remaining rod j, and the rod leaving the largest
    aggregate β(P_t ∪ {j}) is ranked next (ties: lowest position).
    """
    sc = problem.scenarios
    pos = np.arange(sc.n_candidates) if positions is None else np.asarray(positions, np.intp)
    A, G = sc.Phi[:, pos][:, :, pos].copy(), sc.g[:, :, pos].copy()
    c = pos.size
    threshold = pivot_threshold(np.diagonal(A, axis1=1, axis2=2), noise_floor(sc)[:, None])
    corrects = sc.twoV > 0
    twoV = np.where(corrects, sc.twoV, 1.0)
    q = np.zeros(sc.g.shape[:2])                                       # (M, C)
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
            beta = beta.reshape(-1, left.size)
            k = int(np.argmax(beta.max(axis=0) if problem.aggregate == "max" else beta.mean(axis=0)))
            j = left[k]
            col = A[:, :, j] * r[:, k, None]                               # (M, c)
            A -= col[:, :, None] * col[:, None, :]
            G -= y[:, :, k, None] * col[:, None, :]
            q = qn[:, :, k]
            picked.append(j)
            left = np.delete(left, k)
    return pos[np.array(picked[::-1], dtype=np.intp)]


def gain_order(problem: Problem, positions) -> np.ndarray:
    """Candidate positions by rank, strongest single link first: the aggregate of the
    single-link gains ``g_j² / (Φ_jj 2V_s)`` descending (ties: lowest position), so that the
    last ranks — the pools of deep nodes — hold the rods that correct least alone. The
    cheap ranking for pools too large for :func:`weakest_pool_order`."""
    sc = problem.scenarios
    pos = np.asarray(positions, dtype=np.intp)
    d = sc.diagonal()[:, pos]                                          # (M, n)
    live = d > noise_floor(sc)[:, None]
    gain = np.where(live[:, None, :], sc.g[:, :, pos] ** 2 / np.where(live, d, 1.0)[:, None, :],
                    0.0)                                               # (M, C, n)
    gain = sc.pool(gain, axis=1) / np.where(sc.twoV > 0, sc.twoV, np.inf)[:, :, None]
    gain = gain.reshape(-1, pos.size)
    score = gain.max(axis=0) if problem.aggregate == "max" else gain.mean(axis=0)
    return pos[np.lexsort((pos, -score))]


def feasible_rows(problem: Problem, chosen: np.ndarray) -> np.ndarray:
    """(n,) whether partial placements (n, u), −1 padded, respect ``max_per_component``."""
    if not problem.constrained:
        return np.ones(chosen.shape[0], dtype=bool)
    group, limit = problem.quota
    g = np.where(chosen >= 0, group[np.maximum(chosen, 0)], -1)
    counts = (g[:, :, None] == np.arange(limit.size)).sum(axis=1)
    return np.all(counts <= limit, axis=1)


#: the per-node arrays of each kind of item (the others are shared by its nodes)
NODE_FIELDS = {LARGE: ("ranks", "bound"), ENTER: ("chosen", "k", "bound"),
               SMALL: ("pairs", "bound")}


def item_size(item: dict) -> int:
    """Nodes in an item."""
    return int(item["bound"].size)


def split_item(item: dict, n: int) -> tuple[dict, dict]:
    """(the first ``n`` nodes of an item, the others), sharing what the nodes share."""
    fields = NODE_FIELDS[item["kind"]]
    return (dict(item, **{f: item[f][:n] for f in fields}),
            dict(item, **{f: item[f][n:] for f in fields}))


def open_bound(items, value: float) -> float:
    """The least bound over the open nodes of ``items``, and ``value`` (the incumbent)."""
    bounds = [float(item["bound"].min()) for item in items if item["bound"].size]
    return min([value] + bounds)


@dataclass
class Explored:
    """What one exploration of a subtree returns: the items still open (the last one next),
    the best leaf found below the incumbent (``best`` None if none) and the counters."""

    items: list
    best: np.ndarray | None
    value: float
    evaluations: int
    scenario_evaluations: int
    bounds: int
    leaves: int
    pruned: int
    nodes: int


class Tree:
    """The blocks, options, bounds and ranks of one problem, and the node operations.

    ``block_limit``: most options of an enumerated block; ``node_batch``: nodes per item;
    ``tol``: the pruning margin. Building it enumerates the blocks' subsets
    (``setup_evaluations`` objective evaluations) and factors the pooled rods' Φ.

    A problem that is not :func:`~placement.search.lower_bounds.separable` (random load sets,
    whose β pools several load columns, ``robust = "one-failure"``, force or stroke limits,
    the residual measure) gets no blocks and no Lagrangian bound: every candidate is one
    pooled block, branched rod by rod, and a node's bound is the plain pool bound
    (:class:`~placement.search.lower_bounds.PoolBound`, pooled over a random set's columns, with
    the lost-link bound under one-failure; :class:`~placement.search.lower_bounds.BoundedPoolBound`
    with limits).
    """

    def __init__(self, problem: Problem, block_limit: int, node_batch: int, tol: float):
        sc = problem.scenarios
        self.problem, self.u, self.node_batch, self.tol = problem, problem.u, node_batch, tol
        self.objective = problem.objective(chunk_bytes=LEAF_CHUNK_BYTES)
        self.plain = not separable(problem)
        if self.plain:
            blocks = [np.arange(sc.n_candidates, dtype=np.intp)]
            enumerated, pooled = [], blocks
        else:
            blocks = coupling_blocks(sc)
            enumerated, pooled = split_blocks(blocks, self.u, sc.n_scenarios, block_limit)
        self.n_blocks, self.largest_block = len(blocks), max(b.size for b in blocks)
        self.options = block_options(problem, enumerated, self.objective)
        self.setup_evaluations = self.objective.evaluations
        self.base = base_beta(sc)
        large = np.sort(np.concatenate(pooled)) if pooled else np.zeros(0, dtype=np.intp)
        self.large = (weakest_pool_order(problem, large) if large.size <= RANK_LIMIT
                      else gain_order(problem, large))
        pool_bound = PoolBound if sc.bounds is None else BoundedPoolBound
        self.pool = pool_bound(problem, self.large) if large.size else None
        best = np.array([self.options.gain[self.options.of_block(b)].max()
                         for b in range(self.options.n_blocks)])
        self.order = np.lexsort((np.arange(best.size), -best)).astype(np.intp)
        sizes = np.array([min(b.size, self.u) for b in self.options.blocks], dtype=np.intp)
        self.capacity = np.r_[np.cumsum(sizes[self.order][::-1])[::-1], 0].astype(np.intp)
        if self.plain:
            self.bound = None
            return
        lp = self.options if self.pool is None else _with_pool(self.options,
                                                               self.base - self.pool.root_betas())
        self.bound = lagrangian_bound(problem.aggregate, self.options, self.order, self.base,
                                      self.u, lp)

    # -- the root ---------------------------------------------------------------------
    def root_items(self) -> tuple[list, float]:
        """The root as one item, and its bound."""
        u = self.u
        chosen = np.full((1, u), -1, dtype=np.intp)
        if self.plain:
            bound = np.array([self.pool.root()])
            return [{"kind": LARGE, "ranks": np.zeros((1, 0), dtype=np.intp),
                     "bound": bound}], float(bound[0])
        if self.pool is not None:
            beta = self.pool.root_betas()[None, :]
            bound = self.bound(beta, 0, u)
            return [{"kind": LARGE, "ranks": np.zeros((1, 0), dtype=np.intp),
                     "bound": bound}], float(bound[0])
        bound = self.bound(self.base[None, :], 0, u)
        return [{"kind": ENTER, "chosen": chosen, "k": np.zeros(1, dtype=np.intp),
                 "bound": bound}], float(bound[0])

    # -- exploring ----------------------------------------------------------------------
    def explore(self, items: list, value: float, budget: int, deadline=None) -> Explored:
        """Depth first from ``items`` (the last one first) until they are done, ``budget``
        nodes have been processed or the wall clock (``time.time()``, comparable between
        the processes of a machine) has passed ``deadline``; leaves below ``value`` improve
        the incumbent."""
        objective = copy.copy(self.objective)            # own counters: tasks may be threads
        objective.evaluations = objective.scenario_evaluations = 0
        out = Explored(items=list(items), best=None, value=value, evaluations=0,
                       scenario_evaluations=0, bounds=0, leaves=0, pruned=0, nodes=0)
        while out.items and out.nodes < budget and (deadline is None
                                                     or time.time() < deadline):
            item = out.items.pop()
            if item_size(item) > budget - out.nodes:          # exactly ``budget`` nodes
                item, rest = split_item(item, budget - out.nodes)
                out.items.append(rest)
            out.items.extend(self._process(item, out, objective))
        out.evaluations, out.scenario_evaluations = (objective.evaluations,
                                                     objective.scenario_evaluations)
        return out

    def _process(self, item: dict, out: Explored, objective) -> list:
        kind = item["kind"]
        if kind == LARGE:
            return self._large(item, out, objective)
        if kind == ENTER:
            chosen, k = item["chosen"], item["k"]
            if k.size and k[0] > 0:
                X = np.sort(chosen[:, :k[0]], axis=1)
                beta = 1.0 - scenario_gains(objective.beta(X), self.problem.scenarios)
                beta = np.where(self.base > 0, beta, 0.0)
            else:
                beta = np.broadcast_to(self.base, (chosen.shape[0], self.base.size)).copy()
            return self._small(chosen, k, 0, beta, item["bound"], out, objective)
        parent = item["pairs"][:, 0]
        option = item["pairs"][:, 1]
        o = self.options
        chosen = item["parent_chosen"][parent].copy()
        k = item["parent_k"][parent]
        width = o.rods.shape[1]
        slots = k[:, None] + np.arange(width)[None, :]
        rods = o.rods[option]
        put = rods >= 0
        rows = np.broadcast_to(np.arange(chosen.shape[0])[:, None], put.shape)
        chosen[rows[put], slots[put]] = rods[put]
        beta = item["parent_beta"][parent] - o.gain[option]
        return self._small(chosen, k + o.size[option], int(item["level"]), beta,
                           item["bound"], out, objective)

    def _leaves(self, chosen: np.ndarray, out: Explored, objective) -> None:
        """Score complete placements with the objective; the first best improves ``out``."""
        X = np.sort(chosen, axis=1)
        values = objective(X)
        out.leaves += X.shape[0]
        i = int(np.argmin(values))
        if values[i] < out.value:
            out.value, out.best = float(values[i]), X[i]

    def _large(self, item: dict, out: Explored, objective) -> list:
        ranks, bound = item["ranks"], item["bound"]
        n, k = ranks.shape
        u = self.u
        out.nodes += n
        chosen = np.full((n, u), -1, dtype=np.intp)
        chosen[:, :k] = self.large[ranks]
        if k == u:
            self._leaves(chosen, out, objective)
            return []
        if k:
            own = (self.pool(ranks, out.value - self.tol) if self.plain else
                   self.bound(self.pool.betas(ranks), 0, u - k))
            bound = np.maximum(bound, own)
            out.bounds += n
        keep = bound < out.value - self.tol
        out.pruned += int(np.sum(~keep))
        idx = np.flatnonzero(keep)
        idx = idx[np.argsort(bound[idx], kind="stable")]
        ranks, chosen, bound = ranks[idx], chosen[idx], bound[idx]
        pushed = self._extend(ranks, bound)
        if self.capacity[0] >= u - k > 0 and idx.size:
            enter = {"kind": ENTER, "chosen": chosen, "k": np.full(idx.size, k, dtype=np.intp),
                     "bound": bound}
            pushed += [dict(enter, **{f: enter[f][s] for f in ("chosen", "k", "bound")})
                       for s in _chunks(idx.size, self.node_batch)[::-1]]
        return pushed

    def _extend(self, ranks: np.ndarray, bound: np.ndarray) -> list:
        """Items of the children that add one pooled rank above the last (bound: parent's)."""
        n, k = ranks.shape
        cL = self.large.size
        last = ranks[:, -1] if k else np.full(n, -1)
        hi = cL - 1 - max(self.u - k - 1 - int(self.capacity[0]), 0)   # room for the rest
        counts = np.maximum(hi - last, 0)
        rows = np.repeat(np.arange(n), counts)
        offsets = np.cumsum(counts) - counts
        j = np.arange(int(counts.sum())) - offsets[rows] + last[rows] + 1
        children = np.column_stack([ranks[rows], j]).astype(np.intp)
        cbound = bound[rows]
        if self.problem.constrained and children.size:
            chosen = np.full((children.shape[0], self.u), -1, dtype=np.intp)
            chosen[:, :k + 1] = self.large[children]
            ok = feasible_rows(self.problem, chosen)
            children, cbound = children[ok], cbound[ok]
        return [{"kind": LARGE, "ranks": children[s], "bound": cbound[s]}
                for s in _chunks(children.shape[0], self.node_batch)[::-1]]

    def _small(self, chosen, k, level: int, beta, bound, out: Explored, objective) -> list:
        """A batch of enumerated-phase nodes at ``level``: leaves scored, the rest bounded,
        pruned and expanded by the options of the next block."""
        u = self.u
        out.nodes += chosen.shape[0]
        ok = feasible_rows(self.problem, chosen)
        done = ok & (k == u)
        if np.any(done):
            self._leaves(chosen[done], out, objective)
        live = np.flatnonzero(ok & (k < u))
        out.pruned += int(np.sum(~ok))
        if not live.size:
            return []
        chosen, k, beta = chosen[live], k[live], beta[live]
        bound = np.maximum(bound[live], self.bound(beta, level, u - k))
        out.bounds += live.size
        keep = bound < out.value - self.tol
        out.pruned += int(np.sum(~keep))
        idx = np.flatnonzero(keep)
        idx = idx[np.argsort(bound[idx], kind="stable")]
        if not idx.size:
            return []
        chosen, k, beta, bound = chosen[idx], k[idx], beta[idx], bound[idx]
        opts = self.options.of_block(int(self.order[level]))
        size = self.options.size[opts]
        left = u - k
        fits = (size[None, :] <= left[:, None]) & (
            self.capacity[level + 1] >= left[:, None] - size[None, :])
        parent, which = np.nonzero(fits)
        pairs = np.column_stack([parent, opts[which]]).astype(np.intp)
        base = {"kind": SMALL, "level": np.array(level + 1), "parent_chosen": chosen,
                "parent_k": k, "parent_beta": beta}
        return [dict(base, pairs=pairs[s], bound=bound[parent[s]])
                for s in _chunks(pairs.shape[0], self.node_batch)[::-1]]


def _with_pool(options: BlockOptions, gains: np.ndarray) -> BlockOptions:
    """``options`` and one pseudo-block for every pooled rod together (its whole pool's
    gains, one slot): the table the linear relaxation sees."""
    n_s = gains.size
    b = options.n_blocks
    width = options.rods.shape[1]
    return BlockOptions(blocks=options.blocks + (np.zeros(0, dtype=np.intp),),
                        block=np.r_[options.block, b, b], size=np.r_[options.size, 0, 1],
                        rods=np.vstack([options.rods, np.full((2, width), -1, dtype=np.intp)]),
                        gain=np.vstack([options.gain, np.zeros(n_s), gains]),
                        exact=np.r_[options.exact, True, False])


def _chunks(n: int, size: int) -> list[slice]:
    return [slice(s, min(s + size, n)) for s in range(0, n, size)]
