"""Certified branch-and-bound: the optimum, proven, or the best lower bound within limits.

:class:`BranchAndBound` searches the tree of :mod:`placement.search.methods.bnb_tree`: the
candidates split into coupled blocks (rods that share no self-stress do not interact, eq 27
is additive over blocks), small blocks are decided subset by subset with exact gains and the
Lagrangian bound over the scenarios, large blocks rod by rod with the monotone pool bound
(:mod:`placement.search.lower_bounds`; ``docs/bounds.md`` says why each bound is valid). A node is
pruned unless its bound is below the incumbent by more than ``tol``, so when the tree is
exhausted no placement beats the returned one by more than ``tol`` (plus round-off) and the
result's gap is 0.

**Rounds.** A step is one round: ``subtrees`` open items — the newest ones (``order =
"depth"``, depth first) or those of least bound (``"best"``, which raises the reported bound
fastest when a limit ends the search) — are explored depth first, each for at most
``round_nodes`` nodes, as independent tasks (joblib, in parallel
when ``n_jobs`` allows), each pruning against the incumbent of the round's start and its own
leaves. Their incumbents are merged in task order (the first wins ties) and what they left
open goes back on the stack in task order. The tasks, their budgets and their inputs do not
depend on ``n_jobs`` or the backend, so neither does the result; the incumbent is shared only
between rounds. The state — the stack, the incumbent, the counters, the elapsed time — is
plain arrays, so a round is a checkpoint like any other step.

**Limits.** ``node_limit`` (nodes processed) and ``time_limit`` (seconds: the setup — block
tables, ranking, factorization — and the incumbent, then every round, counted over resumed
runs too) end the search early; the result then reports the best set found and the
least bound over the open nodes as its ``lower_bound``. A node limit is deterministic; a time
limit depends on the machine.

**Random load sets and one-failure.** The blocks and the Lagrangian bound are used only for
problems that are :func:`~placement.search.lower_bounds.separable`; with random load sets (β
pools several load columns) or ``robust = "one-failure"`` the tree has one pooled block of
every candidate and each node is bounded by the plain pool bound — q pooled over a random
set's columns, and under one-failure the largest of ``aggregate β(C ∪ R)`` and
``aggregate β((C \\ {k}) ∪ R)`` over the links k of C (``docs/bounds.md``).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np

from placement.errors import PlacementError
from placement.parallel import parallel_map
from placement.search.driver import SearchMethod
from placement.search.lower_bounds import relative_gap
from placement.search.methods.bnb_tree import Tree, open_bound
from placement.search.methods.local import exchange, forward_selection
from placement.search.options import check_options, option
from placement.search.resources import Demand
from placement.search.result import make_result
from placement.search.state import RunState

#: a node is pruned unless its bound is below the incumbent by more than this margin
BOUND_TOL = 1e-12
#: nodes per item of the stack
NODE_BATCH = 2048
#: nodes a subtree task explores per round
ROUND_NODES = 200_000
#: subtree tasks per round
SUBTREES = 8
#: the orders in which rounds take the open items
ORDERS = ("depth", "best")
#: history columns of branch-and-bound
HISTORY = ("iteration", "best", "mean", "evaluations", "bounds", "leaves", "lower_bound")


@dataclass(frozen=True)
class BnbOptions:
    """Options of the ``"bnb"`` method."""

    node_batch: int = option(NODE_BATCH, "int", lower=1, doc="nodes per batch of bounds")
    tol: float = option(BOUND_TOL, "float", lower=0.0,
                        doc="prune unless the bound is below the incumbent by more than this")
    block_options: int = option(4096, "int", lower=1,
                                doc="most subsets of one coupled block that are enumerated "
                                    "(larger blocks are branched rod by rod)")
    order: str = option("depth", "choice", choices=ORDERS,
                        doc="which open items a round explores: the newest (depth) or those "
                            "of least bound (best)")
    subtrees: int = option(SUBTREES, "int", lower=1, doc="subtree tasks per round")
    round_nodes: int = option(ROUND_NODES, "int", lower=1,
                              doc="nodes each subtree task explores per round")
    node_limit: int = option(0, "int", lower=0,
                             doc="stop after this many nodes with the best bound so far "
                                 "(0: no limit)")
    time_limit: float = option(0.0, "float", lower=0.0,
                               doc="stop after this many seconds with the best bound so far "
                                   "(0: no limit)")

    def __post_init__(self):
        check_options(self, "bnb", PlacementError)


@dataclass(frozen=True, eq=False)
class BnbState(RunState):
    """A :class:`RunState` whose ``stack`` holds the open items (the last one next): dicts
    of node arrays (:mod:`~placement.search.methods.bnb_tree`)."""

    stack: tuple = ()

    def to_arrays(self):
        out = {**super().to_arrays(), "stack_size": np.array(len(self.stack))}
        for i, item in enumerate(self.stack):
            out.update({f"stack{i}_{key}": np.asarray(v) for key, v in item.items()})
        return out

    @classmethod
    def from_arrays(cls, d):
        base = RunState.from_arrays({k: v for k, v in d.items() if not k.startswith("stack")})
        stack = []
        for i in range(int(d["stack_size"])):
            prefix = f"stack{i}_"
            item = {k[len(prefix):]: np.array(v) for k, v in d.items() if k.startswith(prefix)}
            item["kind"] = int(item["kind"])
            stack.append(item)
        return cls(**{f: getattr(base, f) for f in base.__dataclass_fields__}, stack=tuple(stack))


def _explore(tree: Tree, items: list, value: float, budget: int, deadline):
    """One subtree task (module level, for joblib workers)."""
    return tree.explore(items, value, budget, deadline)


class BranchAndBound(SearchMethod):
    """Certified optimum by branch-and-bound (deterministic; the seed is not used).

    Incumbent from greedy + swap; bounds and tree from :class:`~.bnb_tree.Tree`. ``info``:
    ``nodes`` (processed), ``bounds``, ``leaves``, ``pruned``, ``incumbent`` (the start
    value), ``root_bound``, ``certified``, ``placements``, ``blocks`` (coupled blocks),
    ``largest_block``, ``options`` (enumerated subsets), ``pooled`` (rods branched one by
    one), ``rounds``.
    """

    name = "bnb"
    Options = BnbOptions

    @classmethod
    def demand(cls, options, u, n_candidates, n_configurations, n_loads) -> Demand:
        """The factor of Φ in rank order: about three arrays of Φ's size (M c² doubles)."""
        return Demand(memory=(24 * n_configurations * n_candidates ** 2,
                              f"the factor of Φ, {n_configurations} × {n_candidates}²"))

    def __init__(self, problem, options=None, n_jobs=None):
        if problem.scenarios.lazy:
            raise PlacementError(f"{problem.scenarios.source}: bnb factors the whole Φ of every "
                                 f"configuration and the scenario set is lazy (Φ on demand): "
                                 f"use ga, greedy+swap or random, or build it with "
                                 f"storage='dense'")
        super().__init__(problem, options, n_jobs)
        o = self.options
        built = time.perf_counter()
        self.tree = Tree(problem, o.block_options, o.node_batch, o.tol)
        self.setup_seconds = time.perf_counter() - built

    def start(self, seed) -> BnbState:
        started = time.perf_counter()
        objective = self.counted(RunState())
        objective.evaluations = self.tree.setup_evaluations
        S, _ = forward_selection(self.problem, objective)
        S, value, _ = exchange(self.problem, objective, S)
        items, root = self.tree.root_items()
        stack = tuple(items) if root < value - self.options.tol else ()
        data = {"incumbent": np.array(value), "root_bound": np.array(root),
                "bounds": np.array(0), "leaves": np.array(0), "pruned": np.array(0),
                "nodes": np.array(0),
                "seconds": np.array(self.setup_seconds + time.perf_counter() - started)}
        state = BnbState(best=np.sort(S), value=value, evaluations=objective.evaluations,
                         scenario_evaluations=objective.scenario_evaluations,
                         history=np.zeros((0, len(HISTORY))), data=data, stack=stack)
        return replace(state, message=self._message(state))

    def advance(self, state: BnbState) -> BnbState:
        started = time.perf_counter()
        o, data = self.options, dict(state.data)
        tops, rest = self._take(state.stack)
        n_tasks = len(tops)
        budgets = [o.round_nodes] * n_tasks
        if o.node_limit:                   # the limit shared out exactly, first tasks first
            left = o.node_limit - int(data["nodes"])
            budgets = [min(o.round_nodes, left // n_tasks + (i < left % n_tasks))
                       for i in range(n_tasks)]
        deadline = (time.time() + o.time_limit - float(data["seconds"]) if o.time_limit
                    else None)                     # one for every task, queued ones too
        parts = parallel_map(_explore, [(self.tree, [item], state.value, budget, deadline)
                                        for item, budget in zip(tops, budgets)],
                             n_jobs=self.n_jobs)
        objective = self.counted(state)
        best, value, stack = state.best, state.value, list(rest)
        for part in reversed(parts):
            stack.extend(part.items)
        for part in parts:
            if part.best is not None and part.value < value:
                best, value = part.best, part.value
            objective.evaluations += part.evaluations
            objective.scenario_evaluations += part.scenario_evaluations
            for key in ("bounds", "leaves", "pruned", "nodes"):
                data[key] = np.array(int(data[key]) + getattr(part, key))
        data["seconds"] = np.array(float(data["seconds"]) + time.perf_counter() - started)
        lower = open_bound(stack, value)
        rows = [(state.step + 1, value, np.nan, objective.evaluations, int(data["bounds"]),
                 int(data["leaves"]), lower)]
        nxt = replace(state.advanced(objective, rows, best=best, value=value, data=data),
                      stack=tuple(stack))
        return replace(nxt, message=self._message(nxt))

    def _take(self, stack: tuple) -> tuple[list, list]:
        """(the items this round explores, first task first; the items left, in order):
        the newest ones (``order = "depth"``) or those of least bound (``"best"``, ties to
        the newer)."""
        n = min(self.options.subtrees, len(stack))
        if self.options.order == "depth":
            return list(stack[::-1][:n]), list(stack[:len(stack) - n])
        least = np.array([float(item["bound"].min()) for item in stack])
        pick = np.lexsort((-np.arange(len(stack)), least))[:n]
        chosen = set(pick.tolist())
        return [stack[i] for i in pick], [item for i, item in enumerate(stack) if i not in chosen]

    def lower_bound(self, state: BnbState) -> float:
        """The incumbent's value once the tree is exhausted, else the least open bound."""
        return state.value if not state.stack else open_bound(state.stack, state.value)

    def _message(self, state: BnbState) -> str:
        d, o = state.data, self.options
        nodes = int(d["nodes"])
        if not state.stack:
            return (f"certified optimum ({nodes:,} nodes, {int(d['leaves']):,} of "
                    f"{math.comb(self.problem.n_candidates, self.problem.u):,} placements "
                    f"evaluated)")
        gap = relative_gap(state.value, self.lower_bound(state))
        if o.node_limit and nodes >= o.node_limit:
            return f"node limit reached ({nodes:,} nodes): gap {gap:.3g}"
        if o.time_limit and float(d["seconds"]) >= o.time_limit:
            return (f"time limit reached ({float(d['seconds']):.1f} s, {nodes:,} nodes): "
                    f"gap {gap:.3g}")
        return ""

    def state_from_arrays(self, arrays) -> BnbState:
        return BnbState.from_arrays(arrays)

    def finish(self, runs, seq, started):
        state = runs[0].state
        d = {k: v.item() for k, v in state.data.items()}
        t = self.tree
        info = {"nodes": d["nodes"], "bounds": d["bounds"], "leaves": d["leaves"],
                "pruned": d["pruned"], "incumbent": d["incumbent"], "root_bound": d["root_bound"],
                "certified": not state.stack, "rounds": state.step,
                "placements": math.comb(self.problem.n_candidates, self.problem.u),
                "blocks": t.n_blocks, "largest_block": t.largest_block,
                "options": int(t.options.size.size), "pooled": int(t.large.size)}
        history = state.history_frame(HISTORY, integer=("iteration", "evaluations", "bounds",
                                                        "leaves"))
        return make_result(self.problem, self.name, state.best, self.counted(state), started,
                           history, info=info, message=state.message,
                           lower_bound=self.lower_bound(state))
