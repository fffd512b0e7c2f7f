"""Baselines: greedy forward selection, greedy + swap, and the best of N random sets.

* ``"greedy"`` (:class:`Greedy`) adds, u times, the link that lowers the objective most
  (:func:`~placement.search.methods.local.forward_selection`, a step each);
* ``"greedy+swap"`` (:class:`GreedySwap`) then runs the exchange descent until no single swap
  improves (a sweep a step): a swap-optimal placement, not in general the optimum;
* ``"random"`` (:class:`RandomSearch`) is the null baseline: the best of ``samples``
  uniformly random feasible placements (a batch of :data:`RANDOM_BATCH` a step), by default
  the GA's default evaluation budget.
"""

from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np

from placement.errors import PlacementError
from placement.search.driver import SearchMethod
from placement.search.methods.local import exchange_step, forward_step
from placement.search.options import check_options, option
from placement.search.resources import Demand
from placement.search.state import RunState

#: random placements evaluated per batch (a step) by :class:`RandomSearch`
RANDOM_BATCH = 8192
#: the GA's default evaluation budget, population × (generations + 1) = 60 × 151
DEFAULT_SAMPLES = 60 * 151


@dataclass(frozen=True)
class NoOptions:
    """A method without options."""


class Greedy(SearchMethod):
    """Forward selection, one link a step (deterministic; the seed is not used)."""

    name = "greedy"
    Options = NoOptions

    @classmethod
    def demand(cls, options, u, n_candidates, n_configurations, n_loads) -> Demand:
        """u additions, each trying every candidate (greedy+swap's sweeps come on top)."""
        return Demand(evaluations=u * n_candidates)

    def start(self, seed) -> RunState:
        return RunState()

    def advance(self, state: RunState) -> RunState:
        objective = self.counted(state)
        chosen, row = forward_step(self.problem, objective, state.best.tolist(), state.step + 1)
        best = np.array(sorted(chosen), dtype=np.intp)
        return state.advanced(objective, [row], best=best, value=row[1],
                              message=self.chosen_message(best),
                              data={"greedy": np.array(row[1])})

    def chosen_message(self, best) -> str:
        return f"{best.size} links chosen one by one" if best.size == self.problem.u else ""


class GreedySwap(Greedy):
    """Forward selection (u steps), then exchange sweeps until no single swap improves."""

    name = "greedy+swap"

    def advance(self, state: RunState) -> RunState:
        if state.best.size < self.problem.u:
            return super().advance(state)
        objective = self.counted(state)
        S, value, row, improved = exchange_step(self.problem, objective, state.best, state.value,
                                                state.step + 1)
        return state.advanced(objective, [row] if row is not None else [], best=S, value=value,
                              message="" if improved else "no single swap improves")

    def chosen_message(self, best) -> str:
        return ""

    def result_info(self, state, seq) -> dict:
        sweeps = state.history.shape[0] - self.problem.u          # exchange sweeps
        return {"greedy_objective": float(state.data["greedy"]), "swaps": max(sweeps - 1, 0)}


@dataclass(frozen=True)
class RandomOptions:
    """Options of the ``"random"`` method."""

    samples: int | None = option(None, "int", lower=1, optional=True,
                                 doc="random placements (default: the GA's default budget)")

    def __post_init__(self):
        check_options(self, "random", PlacementError)


class RandomSearch(SearchMethod):
    """Best of ``samples`` random feasible placements, a batch a step."""

    name = "random"
    Options = RandomOptions
    uses_seed = True

    def __init__(self, problem, options=None, n_jobs=None):
        super().__init__(problem, options, n_jobs)
        self.samples = _samples(self.options)

    @classmethod
    def demand(cls, options, u, n_candidates, n_configurations, n_loads) -> Demand:
        """The samples, as many evaluations, and the random keys of a batch (B × c doubles,
        and their order)."""
        n = _samples(options)
        batch = min(RANDOM_BATCH, n)
        return Demand(counts={"samples": n}, evaluations=n,
                      memory=(16 * batch * n_candidates,
                              f"a batch's random keys, {batch:,} × {n_candidates}"))

    def start(self, seed) -> RunState:
        rng = np.random.default_rng(seed)
        return RunState(data={"drawn": np.array(0), "rng": _generator_state(rng)})

    def advance(self, state: RunState) -> RunState:
        objective = self.counted(state)
        rng = np.random.default_rng()
        rng.bit_generator.state = json.loads(str(state.data["rng"]))
        drawn = int(state.data["drawn"])
        X = self.problem.random_placements(min(RANDOM_BATCH, self.samples - drawn), rng)
        values = objective(X)
        k = int(np.argmin(values))
        best, value = (X[k], float(values[k])) if values[k] < state.value else (state.best,
                                                                                 state.value)
        drawn += X.shape[0]
        row = (state.step + 1, value, float(values.mean()), objective.evaluations)
        return state.advanced(objective, [row], best=best, value=value,
                              message=f"{drawn:,} random placements evaluated"
                              if drawn >= self.samples else "",
                              data={**state.data, "drawn": np.array(drawn),
                                    "rng": _generator_state(rng)})

    def result_info(self, state, seq) -> dict:
        return {"samples": self.samples, "seed_entropy": seq.entropy}


def _samples(options: RandomOptions) -> int:
    return DEFAULT_SAMPLES if options.samples is None else options.samples


def _generator_state(rng) -> np.ndarray:
    """A numpy Generator's bit-generator state as a JSON string array (its integers exceed
    64 bits)."""
    return np.array(json.dumps(rng.bit_generator.state))
