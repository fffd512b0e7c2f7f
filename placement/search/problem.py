"""The placement problem: choose u active links among the candidates of a scenario set.

A :class:`Problem` asks for u active links among the c candidate rods of a
:class:`~placement.search.scenarios.ScenarioSet` that minimize the worst case
``max_s β_s(S)`` (or the mean) over the scenarios s = (configuration, load set) — the "most
unfavorable situation" of section 3 of the paper (eq 27 per scenario), optionally with at most
k links per component, and optionally robust to the failure of any one link
(``robust = "one-failure"``, :mod:`placement.search.objective.failures`). It also knows which
placements are feasible, draws random ones and
repairs rows that repeat a rod or break a quota: what every search method shares.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from placement.errors import PlacementError
from placement.search.objective.batched import AGGREGATES, Objective, check_combination
from placement.search.objective.failures import ROBUSTNESS
from placement.search.objective.measures import check_measure
from placement.search.scenarios import ScenarioSet


@dataclass(frozen=True, eq=False)
class Problem:
    """Choose ``u`` links among the candidates of ``scenarios``.

    ``aggregate``: ``"max"`` (worst case over the scenarios) or ``"mean"``;
    ``max_per_component``: at most this many links in any one component (an int), or a
    mapping component name → limit (components not named are free); rods in no component
    are never limited; ``robust``: ``"none"``, or ``"one-failure"`` — a placement is worth
    the worst over the loss of any one of its links (every method optimizes what
    :meth:`objective` returns, so every method honours it); ``measure``: what is aggregated,
    ``"ratio"`` (β) or ``"residual"`` (:mod:`placement.search.objective.measures`). Force and
    stroke limits come with the scenario set (``scenarios.bounds``).
    """

    scenarios: ScenarioSet
    u: int
    aggregate: str = "max"
    max_per_component: int | Mapping[str, int] | None = None
    robust: str = "none"
    measure: str = "ratio"

    def __post_init__(self):
        c, where = self.scenarios.n_candidates, self.scenarios.source
        if isinstance(self.u, bool) or not isinstance(self.u, (int, np.integer)):
            raise PlacementError(f"{where}: u must be an integer, got {self.u!r}")
        if not 1 <= self.u <= c:
            raise PlacementError(f"{where}: u = {self.u} active links is out of range: "
                                 f"choose 1 to {c} (the number of candidate rods)")
        if self.aggregate not in AGGREGATES:
            raise PlacementError(f"unknown aggregate {self.aggregate!r} (use {', '.join(AGGREGATES)})")
        if self.robust not in ROBUSTNESS:
            raise PlacementError(f"unknown robust {self.robust!r} (use {', '.join(ROBUSTNESS)})")
        check_measure(self.measure)
        check_combination(self.scenarios, self.robust, self.measure)
        if self.scenarios.n_scenarios == 0:
            raise PlacementError(f"{where}: the scenario set is empty")
        group, limit = self._quota_arrays()
        capacity = np.sum(group < 0) + np.sum(np.minimum(limit, np.bincount(group[group >= 0],
                                                                              minlength=limit.size)))
        if capacity < self.u:
            raise PlacementError(f"{where}: max_per_component allows at most {capacity} links, "
                                 f"fewer than u = {self.u}")

    @property
    def n_candidates(self) -> int:
        return self.scenarios.n_candidates

    def objective(self, **options) -> Objective:
        """A fresh :class:`Objective` (own counters) for this problem."""
        return Objective(self.scenarios, self.aggregate, robust=self.robust, measure=self.measure,
                         **options)

    # -- component quotas --------------------------------------------------------------
    @cached_property
    def quota(self) -> tuple[np.ndarray, np.ndarray]:
        """(group (c,) index of each candidate's limited component or −1, limits (n_groups,))."""
        return self._quota_arrays()

    def _quota_arrays(self):
        comps = self.scenarios.components
        names = [n for n in dict.fromkeys(comps) if n is not None]
        limits = self.max_per_component
        if limits is None:
            limited = {}
        elif isinstance(limits, Mapping):
            unknown = sorted(set(limits) - set(names))
            if unknown:
                raise PlacementError(f"{self.scenarios.source}: max_per_component names "
                                     f"unknown component {unknown[0]!r}")
            limited = {n: int(k) for n, k in limits.items()}
        else:
            limited = {n: int(limits) for n in names}
        if any(k < 0 for k in limited.values()):
            raise PlacementError("max_per_component limits must not be negative")
        order = list(limited)
        group = np.array([order.index(n) if n in limited else -1 for n in comps], dtype=np.intp)
        return group, np.array([limited[n] for n in order], dtype=np.intp)

    @property
    def constrained(self) -> bool:
        return bool(np.any(self.quota[0] >= 0))

    def feasible(self, X) -> np.ndarray:
        """(P,) whether each placement (P, k) respects ``max_per_component`` (any k ≤ u)."""
        X = np.asarray(X, dtype=np.intp)
        group, limit = self.quota
        if not self.constrained:
            return np.ones(X.shape[0], dtype=bool)
        g = group[X]                                                   # (P, k)
        counts = (g[:, :, None] == np.arange(limit.size)).sum(axis=1)  # (P, n_groups)
        return np.all(counts <= limit, axis=1)

    def allowed(self, chosen) -> np.ndarray:
        """Candidate positions that may be added to the partial placement ``chosen``."""
        chosen = np.asarray(chosen, dtype=np.intp)
        ok = np.ones(self.n_candidates, dtype=bool)
        ok[chosen] = False
        group, limit = self.quota
        if self.constrained:
            full = np.flatnonzero(np.bincount(group[chosen][group[chosen] >= 0],
                                              minlength=limit.size) >= limit)
            ok &= ~np.isin(group, full)
        return np.flatnonzero(ok)

    # -- random placements and repair --------------------------------------------------
    def random_placements(self, n: int, rng) -> np.ndarray:
        """``n`` uniformly random feasible placements (n, u), rows sorted."""
        keys = rng.random((n, self.n_candidates))
        X = np.argsort(keys, axis=1)[:, : self.u]
        return self.repair(X, rng)

    def repair(self, X, rng) -> np.ndarray:
        """Rows of X made into valid placements: distinct rods, quotas kept, sorted.

        Genes that repeat an earlier gene of their row or exceed a component's quota are
        replaced by random allowed candidates (``rng``: numpy Generator or RandomState).
        """
        X = np.sort(np.asarray(X, dtype=np.intp), axis=1)
        bad = np.any(X[:, 1:] == X[:, :-1], axis=1) | ~self.feasible(X)
        for p in np.flatnonzero(bad):
            X[p] = self._repair_row(X[p], rng)
        return np.sort(X, axis=1)

    def _repair_row(self, row, rng) -> np.ndarray:
        kept: list[int] = []
        for gene in row:
            if gene in self.allowed(kept):
                kept.append(int(gene))
        while len(kept) < self.u:
            pool = self.allowed(kept)
            kept.append(int(pool[random_integers(rng, pool.size)]))
        return np.array(kept, dtype=np.intp)


def random_integers(rng, n: int, size=None):
    """Random integers in [0, n) from a numpy Generator or a legacy RandomState."""
    return rng.integers(n, size=size) if hasattr(rng, "integers") else rng.randint(n, size=size)
