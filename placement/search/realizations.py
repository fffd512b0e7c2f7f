"""The realizations of random load sets that the objective samples under force or stroke limits.

With limits the correction of each realization of a random load set is a box QP, whose value
is not a quadratic form of the errors: the pooled expectation ``β = E[v] / E[V]`` of the
unbounded correction (a sum over the load columns, in closed form) has no closed form any
more. The placement objective then estimates the same ratio by Monte Carlo
(:mod:`placement.search.objective.sampled`), from ``n`` seeded realizations of every random
load set, the same for every placement, configuration and process (common random numbers:
the search compares placements on one sample, and the answer does not depend on ``n_jobs``).

A random load set l of a scenario set is its mean column ``g_0`` and w error columns
``g_1 … g_w`` (:func:`~placement.search.scenarios.column_layout`: the independent errors, or
their principal components when there are more than the measure can see — an orthogonal
change of the standard normals, exact), so a realization is

    g(z) = g_0 + Σ_j z_j g_j,      2V(z) = xᵀ Γ x,  x = (1, z),      z ~ N(0, I_w),

with Γ (1 + w, 1 + w) the Gram matrix of the set's columns in the objective's measure (its
diagonal the 2V of each column; ``ScenarioSet.column_gram``). Realization i of set l draws
``z_i`` from ``default_rng(SeedSequence([seed, l]))``, realization by realization (an (n, w) array), so
the first n of a larger sample are the same realizations.

The estimate is the ratio of the sample means — the estimator of
:func:`vgtcore.correction.random_errors.monte_carlo` — ::

    β̂ = Σ_i 2v_i / Σ_i 2V_i = 1 − Σ_i q_i / Σ_i 2V_i,

q_i the reduction of realization i (``−2 q*``, the box QP's optimum). With one sample for all
placements it is, placement by placement, the β of a fixed problem — a set of n load columns
pooled as a random set's columns are — so adding a link never raises it (f = 0 stays
feasible in every realization) and every bound built on monotonicity holds for it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from threadpoolctl import threadpool_limits

from placement.errors import PlacementError

#: realizations per random load set when none are asked for (the default of a study's
#: ``[monte_carlo]`` table)
SAMPLES = 2000


@dataclass(frozen=True)
class MonteCarlo:
    """The sample of the estimate: ``samples`` realizations of every random load set (at
    least 2), drawn from ``seed`` (a non-negative integer)."""

    samples: int = SAMPLES
    seed: int = 0

    def __post_init__(self):
        if (isinstance(self.samples, bool) or not isinstance(self.samples, (int, np.integer))
                or self.samples < 2):
            raise PlacementError(f"monte carlo samples must be an integer >= 2, got "
                                 f"{self.samples!r}")
        if (isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer))
                or self.seed < 0):
            raise PlacementError(f"monte carlo seed must be a non-negative integer, got "
                                 f"{self.seed!r}")

    def record(self) -> dict:
        return {"samples": int(self.samples), "seed": int(self.seed)}


class Realizations:
    """The realized load columns of a scenario set's random load sets (module docstring).

    ``error_columns`` (L,): each set's error columns w_l (0: fixed); ``column_gram``: per
    set None (fixed) or Γ (M, 1 + w_l, 1 + w_l); ``twoV`` (M, L): 2V of the fixed sets;
    ``monte_carlo``: the sample. A fixed set keeps its one column; a random one becomes n
    realization columns. ``starts`` (L,): the first realized column of each set (C' in all);
    ``draws``: per set None or z (w_l, n); ``column_twoV`` (M, C'): 2V of every realized
    column; ``denominator`` (M, L): Σ_i 2V_i of each set (2V of a fixed one).
    """

    def __init__(self, error_columns, column_gram, twoV: np.ndarray, monte_carlo: MonteCarlo):
        self.monte_carlo = monte_carlo
        n = monte_carlo.samples
        self.widths = tuple(int(w) for w in error_columns)
        M, L = twoV.shape
        sizes = np.array([n if w else 1 for w in self.widths], dtype=np.intp)
        self.starts = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.intp)
        self.n_columns = int(sizes.sum())
        self.draws = []
        self.column_twoV = np.empty((M, self.n_columns))
        with threadpool_limits(limits=1, user_api="blas"):      # the same bits in every process
            for l, w in enumerate(self.widths):
                t = self.starts[l]
                if not w:
                    self.draws.append(None)
                    self.column_twoV[:, t] = twoV[:, l]
                    continue
                rng = np.random.default_rng(np.random.SeedSequence([monte_carlo.seed, l]))
                z = rng.standard_normal((n, w)).T                           # (w, n)
                x = np.vstack([np.ones((1, n)), z])                          # (1 + w, n)
                gram = np.asarray(column_gram[l])                            # (M, 1+w, 1+w)
                self.column_twoV[:, t:t + n] = np.einsum("man,an->mn", gram @ x, x)
                self.draws.append(z)
        self.denominator = np.add.reduceat(self.column_twoV, self.starts, axis=1)

    @property
    def samples(self) -> int:
        return self.monte_carlo.samples

    def realize(self, g: np.ndarray, column_starts: np.ndarray, first: int = 0,
                last: int | None = None) -> np.ndarray:
        """The realized columns ``first … last − 1`` (u, last − first, ``*B``; default all C')
        of load columns ``g`` (u, C, ``*B``) laid out with ``column_starts`` (L,) (each set's
        mean column, then its error columns): ``g_0 + Σ_j z_ij g_j`` for every realization i,
        summed column by column (elementwise, so that the bits do not depend on the batch
        nor on the range)."""
        last = self.n_columns if last is None else last
        out = np.empty((g.shape[0], last - first) + g.shape[2:])
        tail = (None,) * (g.ndim - 2)
        ends = np.r_[self.starts[1:], self.n_columns]
        for l, (w, z) in enumerate(zip(self.widths, self.draws)):
            lo, hi = max(first, self.starts[l]), min(last, ends[l])
            if lo >= hi:
                continue
            s, block = column_starts[l], out[:, lo - first:hi - first]
            if not w:
                block[:, 0] = g[:, s]
                continue
            i = slice(lo - self.starts[l], hi - self.starts[l])
            block[...] = g[:, s][:, None]
            for j in range(w):
                block += g[:, s + 1 + j][:, None] * z[j, i][(None, slice(None)) + tail]
        return out

    def pool(self, q: np.ndarray, axis: int = -1) -> np.ndarray:
        """Sums of ``q`` over each set's realized columns along ``axis`` (C' entries → L)."""
        return np.add.reduceat(q, self.starts, axis=axis)
