"""The batched worst-case objective: many placements on every scenario in one call.

For a placement S (u candidate positions) and scenario s = (m, l) the fast form of the
correction (docs/fast-form.md; eqs 22-27, 28-30 or 2-27 by objective kind) is

    q_s(S) = g_{s,S}ᵀ Φ_{m,SS}⁺ g_{s,S},    β_s(S) = 1 − q_s(S) / 2V_s     (eq 27)

and the placement objective aggregates β over the scenarios: the worst case max_s β_s(S)
(or the mean). :class:`Objective` evaluates a batch of P placements (a P×u integer array of
candidate positions) at once: it gathers the u×u blocks Φ_SS of every placement in every
configuration with the loads, ``W = [Φ_SS | g_Sᵀ]`` (u, u + L, P, M), and runs a
semidefinite Cholesky factorization ``Φ_SS = R Rᵀ`` vectorized over (P, M) — Python loops
only over the u columns — with the forward solves ``R y = g_S`` for all L loads folded in
(the load columns are eliminated with the rest), so that ``q = |y|²``.

Φ_SS is singular when links are dependent (two collinear rods between supports, more links
than precision-point DOFs, rods outside every component, a link named twice). The
factorization then meets a pivot that is zero up to round-off; that column lies in the span
of the previous ones and is dropped (its row of R is zero). Because g_S lies in range(Φ_SS)
(g_S = H_Sᵀ δ with δ = K⁻¹F, or Wᵀξδ_c), dropping dependent columns gives exactly the
least-squares value g_Sᵀ Φ_SS⁺ g_S — finite, never NaN.

A load set with random errors is a block of load columns (:mod:`placement.search.scenarios`):
q is computed per column and summed over the block before β, the pooled ratio of
expectations. With ``robust = "one-failure"`` the value of a placement is the worst over the
loss of any one of its links, from the same factorization by Schur complements
(:mod:`placement.search.objective.failures`).

With force or stroke limits (``ScenarioSet.bounds``) each link force is bounded and the
chunk's items whose unbounded forces leave the box are solved as box QPs
(:mod:`placement.search.objective.bounded`); without limits that path is never taken. The
aggregate applies to a *measure* of each scenario (:mod:`placement.search.objective.measures`): β
itself (``"ratio"``, the default) or the absolute residual (``"residual"``: J, or m for the
precision points).
Under ``one-failure`` with limits each placement with a link lost is a bounded correction of
its own (:mod:`placement.search.objective.composed`); with the residual measure the worst
failure is the one that leaves the largest aggregate residual.
With limits a random load set's β has no closed form: it is a seeded Monte Carlo estimate
(:mod:`placement.search.objective.sampled`).

Work is cut into chunks of placements so that memory stays bounded; results do not depend on
the chunking (every operation is elementwise per placement). A lazy scenario set
(:mod:`placement.search.lazy`) supplies the Φ_SS blocks from its column cache instead of the dense
array; the placements of a batch are visited in the order of
:meth:`~placement.search.lazy.LazyPhi.visit_order` (those whose blocks are resident first), and a
chunk that needs more column blocks than the cache holds is halved until it fits.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from placement.errors import PlacementError
from placement.search.objective import composed, sampled
from placement.search.objective.bounded import BindingItems, binding_items, forces_from_factor
from placement.search.objective.failures import DOWNDATE_TOL, ROBUSTNESS, drop_each, worst_failure
from placement.search.objective.measures import check_measure, measured
from placement.search.scenarios import ScenarioSet
from vgtcore.correction.bounded import NOISE_TOL, PIVOT_TOL

AGGREGATES = ("max", "mean")
#: memory bound of one chunk of placements (bytes)
CHUNK_BYTES = 2 * 2**20


def pivot_threshold(diag: np.ndarray, floor) -> np.ndarray:
    """Pivot k of a block is kept only above ``max(PIVOT_TOL · diag_k, floor)``.

    ``diag`` (u, ``*B``): the block's diagonal before elimination; ``floor`` (broadcast to B):
    ``NOISE_TOL`` times the largest Φ_jj of the configuration — a column that small is
    round-off (a rod with no influence on what is measured), not a link.
    """
    return np.maximum(PIVOT_TOL * diag, floor)


def semidefinite_reduction(W: np.ndarray, u: int, threshold: np.ndarray,
                           pivots: np.ndarray | None = None,
                           columns: list | None = None) -> np.ndarray:
    """``q = G A⁺ Gᵀ`` (diagonal) for a batch of PSD systems with G in range(A).

    ``W`` (u, u + L, ``*B``) holds the augmented rows ``[A | Gᵀ]``: A (u, u) symmetric positive
    semidefinite and G (L, u) the right-hand sides of L loads; it is overwritten. Semidefinite
    Cholesky, right-looking: for each column k, ``r = 1/√d_k`` (0 when the pivot d_k is not
    above ``threshold[k]``, (u, ``*B``), see :func:`pivot_threshold`: a dependent column is
    dropped), ``v = r W[k, k+1:]`` (the factor's column below the pivot, then the forward
    solve ``y_k`` of every load), ``q += y_k²`` and ``W[k+1:, k+1:] −= v vᵀ``.
    Returns q (L, ``*B``); ``pivots`` (u, ``*B``), when given, receives every d_k; ``columns``, when
    given, gets ``(r, v)`` of every pivot (what the back substitution of the forces needs,
    :mod:`placement.search.objective.bounded`).
    """
    q = np.zeros(W.shape[1:])[u:]
    with np.errstate(invalid="ignore", divide="ignore"):
        for k in range(u):
            d = W[k, k]
            if pivots is not None:
                pivots[k] = d
            r = np.where(d > threshold[k], 1.0 / np.sqrt(d), 0.0)
            v = W[k, k + 1:] * r
            if columns is not None:
                columns.append((r, v))
            q += v[u - k - 1:] ** 2
            if k + 1 < u:
                W[k + 1:, k + 1:] -= v[: u - k - 1, None] * v[None, :]
    return q


@dataclass(frozen=True)
class Evaluation:
    """Result of one batched evaluation of P placements on the M×L scenarios.

    ``values`` (P,) the aggregate objective; ``beta`` (P, M, L) per-scenario β (None unless
    asked for); ``worst`` (P,) the flat index m·L + l of the arg-worst scenario (by the
    measure). Under ``one-failure`` these are of the worst failure, whose index in each
    placement ``lost`` (P,) gives (None when intact). ``measured`` (P, M, L) the per-scenario
    measure the aggregate is taken of (β itself for the ratio; None unless asked for).
    """

    values: np.ndarray
    worst: np.ndarray
    beta: np.ndarray | None = None
    lost: np.ndarray | None = None
    measured: np.ndarray | None = None


class Objective:
    """The aggregate objective over a :class:`ScenarioSet`, evaluated in batches.

    ``aggregate``: ``"max"`` (worst case) or ``"mean"`` over all scenarios, of the
    ``measure``: ``"ratio"`` (β) or ``"residual"`` (:mod:`placement.search.objective.measures`);
    ``robust``: ``"none"``, or ``"one-failure"`` (the worst over the loss of any one link,
    :mod:`placement.search.objective.failures`). Counters: ``evaluations`` (placements evaluated on
    all scenarios), ``scenario_evaluations`` (placement × scenario pairs) and
    ``bounded_items`` (scenario evaluations in which a force limit bound, solved as a box QP).
    """

    def __init__(self, scenarios: ScenarioSet, aggregate: str = "max",
                 chunk_bytes: int = CHUNK_BYTES, robust: str = "none", measure: str = "ratio"):
        if aggregate not in AGGREGATES:
            raise PlacementError(f"unknown aggregate {aggregate!r} (use {', '.join(AGGREGATES)})")
        if robust not in ROBUSTNESS:
            raise PlacementError(f"unknown robust {robust!r} (use {', '.join(ROBUSTNESS)})")
        self.scenarios = scenarios
        self.aggregate = aggregate
        self.robust = robust
        self.measure = check_measure(measure)
        check_combination(scenarios, robust, self.measure)
        self._boundsT = (None if scenarios.bounds is None
                         else np.ascontiguousarray(scenarios.bounds.T))            # (c, M)
        self.bounded_items = 0
        self.chunk_bytes = int(chunk_bytes)
        self.n_candidates = scenarios.n_candidates
        self.M, self.L = scenarios.twoV.shape
        self.C = scenarios.n_columns
        # candidate axes first: a gathered entry W[i, j] is a contiguous (P, M) slab
        self._PhiT = (None if scenarios.lazy
                      else np.ascontiguousarray(scenarios.Phi.transpose(1, 2, 0)))  # (c, c, M)
        self._gT = np.ascontiguousarray(scenarios.g.transpose(2, 1, 0))       # (c, C, M)
        self._corrects = scenarios.twoV > 0
        self._twoV = np.where(self._corrects, scenarios.twoV, 1.0)
        self.floor = noise_floor(scenarios)                                    # (M,)
        self.evaluations = 0
        self.scenario_evaluations = 0

    # -- public ------------------------------------------------------------------------
    def __call__(self, X) -> np.ndarray:
        """Aggregate objective (P,) of the placements X (P, u)."""
        return self.evaluate(X).values

    def evaluate(self, X, per_scenario: bool = False, intact: bool = False) -> Evaluation:
        """Evaluate the placements X (P, u) of candidate positions on all scenarios
        (``intact``: with every link working, whatever ``robust`` says)."""
        X = self._check(X)
        P = X.shape[0]
        failing = self.robust == "one-failure" and not intact
        values = np.empty(P)
        worst = np.empty(P, dtype=np.intp)
        lost = np.empty(P, dtype=np.intp) if failing else None
        beta = np.empty((P, self.M, self.L)) if per_scenario else None
        meas = (beta if self.measure == "ratio" else np.empty_like(beta)) if per_scenario else None
        step = self.chunk_size(X.shape[1] * (2 if failing else 1))
        order = (self.scenarios.Phi.visit_order(X) if self._PhiT is None and X.shape[1] > 1
                 else np.arange(P))
        if self._boundsT is not None and failing:
            return Evaluation(*composed.bounded_failures(self, X, per_scenario))
        if self.scenarios.sampled:
            return Evaluation(*sampled.sampled_evaluate(self, X, per_scenario, KERNEL))
        if self._boundsT is not None:
            return self._evaluate_bounded(X, order, step, per_scenario)
        for start in range(0, P, step):
            part = order[start:start + step]
            b = self._chunk_beta(X[part], failing)
            if failing:
                values[part], lost[part], b, worst[part] = worst_failure(b, self.aggregate,
                                                                         self.measured)
                v = self.measured(b)
            else:
                v = self.measured(b)
                flat = v.reshape(v.shape[0], -1)
                values[part] = flat.max(axis=1) if self.aggregate == "max" else flat.mean(axis=1)
                worst[part] = flat.argmax(axis=1)
            if per_scenario:
                beta[part] = b
                meas[part] = v
        self.evaluations += P
        self.scenario_evaluations += P * self.M * self.L
        return Evaluation(values=values, worst=worst, beta=beta, lost=lost, measured=meas)

    def failure_values(self, S):
        """What the placement S (candidate positions) is worth intact and with each of its
        links lost: (intact value, its worst flat scenario, values (u,), worst scenarios (u,)),
        the aggregate over the scenarios; counted as two evaluations."""
        X = self._check(np.asarray(S)[None, :])
        intact = self.evaluate(X, intact=True)
        beta = self.measured(self.failures(X)[0]).reshape(X.shape[1], -1)
        values = beta.max(axis=1) if self.aggregate == "max" else beta.mean(axis=1)
        return float(intact.values[0]), int(intact.worst[0]), values, beta.argmax(axis=1)

    def failures(self, X) -> np.ndarray:
        """β (P, u, M, L) of the placements X (P, u) with each of their links lost in turn
        (link k of row p is ``X[p, k]``); counted as P evaluations."""
        X = self._check(X)
        out = (composed.lost_betas(self, X) if self._boundsT is not None else
               np.concatenate([self._chunk_beta(X[i:i + 1], True) for i in range(X.shape[0])]))
        self.evaluations += X.shape[0]
        self.scenario_evaluations += X.shape[0] * self.M * self.L
        return out

    def _evaluate_bounded(self, X, order, step, per_scenario: bool) -> Evaluation:
        """:meth:`evaluate` with limits: β of every chunk, the box QPs of all chunks solved
        together (:class:`~placement.search.objective.bounded.BindingItems`), then the aggregate.
        Unless ``per_scenario`` or the mean is asked for, only the QPs that can decide a
        placement's worst scenario are solved."""
        P = X.shape[0]
        beta = np.empty((P, self.M, self.L))
        pending = BindingItems(self._twoV)
        exact = per_scenario or self.aggregate != "max"
        for start in range(0, P, step):
            part = order[start:start + step]
            beta[part] = self._chunk_beta(X[part], False, exact, pending, part)
            if pending.full:
                self.bounded_items += pending.solve(beta)
        self.bounded_items += pending.solve(beta)
        meas = self.measured(beta)
        flat = meas.reshape(P, -1)
        values = flat.max(axis=1) if self.aggregate == "max" else flat.mean(axis=1)
        self.evaluations += P
        self.scenario_evaluations += P * self.M * self.L
        return Evaluation(values=values, worst=flat.argmax(axis=1),
                          beta=beta if per_scenario else None,
                          measured=meas if per_scenario else None)

    def measured(self, beta: np.ndarray) -> np.ndarray:
        """The measure (…, M, L) of per-scenario ratios ``beta`` (…, M, L)."""
        return measured(beta, self.scenarios.twoV, self.scenarios.objective, self.measure)

    def _item_measure(self, beta: np.ndarray, m: np.ndarray, l: np.ndarray) -> np.ndarray:
        """The measure of ratios ``beta`` in the scenarios (m, l) (index arrays beside it)."""
        return measured(beta, self.scenarios.twoV[m, l], self.scenarios.objective, self.measure)

    def drop_one(self, S) -> np.ndarray:
        """Aggregate objective (n,) of the n sets ``S`` without ``S[k]``, k = 0..n−1 (counted
        as n evaluations), from one factorization of Φ_SS per configuration.

        With Φ_SS positive definite, x = Φ_SS⁻¹ g_S the link forces of eq 25 up to sign and
        C = Φ_SS⁻¹, dropping link k lowers the reduction of eq 27 by its Schur complement:
        ``q(S \\ {k}) = q(S) − x_k² / C_kk``. A Φ_SS with a pivot at or below the dependent-link
        threshold (:func:`pivot_threshold`) is evaluated set by set instead.
        """
        S = self._check(np.asarray(S)[None, :])[0]
        n = S.size
        if n < 2:
            raise PlacementError(f"drop_one needs a set of at least two links, got {n}")
        if self.robust != "none":          # each smaller set is itself worth its worst failure
            return self(np.broadcast_to(S, (n, n))[~np.eye(n, dtype=bool)].reshape(n, n - 1))
        A = self._block(S)                                           # (M, n, n)
        threshold = pivot_threshold(np.diagonal(A, axis1=1, axis2=2).T, self.floor).T
        try:
            pivots = np.diagonal(np.linalg.cholesky(A), axis1=1, axis2=2) ** 2
        except np.linalg.LinAlgError:
            pivots = None
        if pivots is None or np.any(pivots <= threshold) or self._boundsT is not None:
            return self(np.broadcast_to(S, (n, n))[~np.eye(n, dtype=bool)].reshape(n, n - 1))
        C = np.linalg.inv(A)
        G = self.scenarios.g[:, :, S]                                # (M, C, n)
        x = np.einsum("mij,mlj->mli", C, G)
        q = np.einsum("mli,mli->ml", G, x)[:, :, None] - x ** 2 / np.diagonal(
            C, axis1=1, axis2=2)[:, None, :]                         # (M, C, n)
        q = self.scenarios.pool(q, axis=1)                           # (M, L, n)
        beta = np.where(self._corrects[:, :, None], 1.0 - q / self._twoV[:, :, None], 0.0)
        flat = self.measured(beta.transpose(2, 0, 1)).transpose(1, 2, 0).reshape(-1, n)
        self.evaluations += n
        self.scenario_evaluations += n * self.M * self.L
        return flat.max(axis=0) if self.aggregate == "max" else flat.mean(axis=0)

    def beta(self, X, intact: bool = False) -> np.ndarray:
        """Per-scenario β (P, M, L) of the placements X (P, u) (of the worst failure under
        ``one-failure``, unless ``intact``)."""
        return self.evaluate(X, per_scenario=True, intact=intact).beta

    def per_scenario(self, X) -> np.ndarray:
        """Per-scenario measure (P, M, L) of the placements X (P, u): what is aggregated."""
        return self.evaluate(X, per_scenario=True).measured

    def value(self, positions) -> float:
        """Aggregate objective of one placement (a sequence of candidate positions)."""
        return float(self(np.asarray(positions, dtype=np.intp)[None, :])[0])

    def chunk_size(self, u: int) -> int:
        """Placements per chunk so that the temporaries stay within ``chunk_bytes``."""
        blocks = 3 if self._boundsT is None else 1      # limits: copies, factor, forces too
        per = 8 * self.M * (blocks * u * (u + self.C) + 4 * self.C + 4)
        return max(1, int(self.chunk_bytes // per))

    # -- internals ---------------------------------------------------------------------
    def _check(self, X) -> np.ndarray:
        X = np.asarray(X)
        if X.ndim != 2 or not np.issubdtype(X.dtype, np.integer):
            raise PlacementError(f"placements must be a 2-D integer array (P, u), got "
                                 f"{X.dtype} of shape {X.shape}")
        if X.size and (X.min() < 0 or X.max() >= self.n_candidates):
            raise PlacementError(f"candidate positions must lie in 0..{self.n_candidates - 1}")
        return X.astype(np.intp, copy=False)

    def _block(self, S: np.ndarray) -> np.ndarray:
        """Φ_SS (M, n, n) of one set S (n,) in every configuration."""
        if self._PhiT is not None:
            return self._PhiT[S[:, None], S[None, :]].transpose(2, 0, 1)
        return self.scenarios.Phi.gather(S[:, None])[:, :, 0, :].transpose(2, 0, 1)

    def _chunk_beta(self, X: np.ndarray, failing: bool = False, exact: bool = True,
                    pending=None, rows=None) -> np.ndarray:
        """β (P, M, L) of one chunk — (P, u, M, L) with each link lost when ``failing`` —;
        halved while a lazy Φ cannot hold its column blocks. With limits, ``pending``
        collects the chunk's box QPs (``rows``: the placements' rows of the evaluation)."""
        if (self._PhiT is None and X.shape[0] > 1 and X.shape[1] > 1
                and not self.scenarios.Phi.fits(X.T)):
            half = X.shape[0] // 2
            parts = (slice(None, half), slice(half, None))
            return np.concatenate([self._chunk_beta(X[s], failing, exact, pending,
                                                    None if rows is None else rows[s])
                                   for s in parts])
        if failing:
            return self._failure_beta(X)
        if self._boundsT is not None:
            return self._bounded_beta(X, exact, pending, rows)
        return self._ratio(self._reduction(X)[0])

    def _gather(self, X: np.ndarray) -> np.ndarray:
        """``W = [Φ_SS | g_Sᵀ]`` (u, u + C, P, M) of placements X (P, u)."""
        cols = X.T                                                   # (u, P)
        u, P = cols.shape
        W = np.empty((u, u + self.C, P, self.M))
        if self._PhiT is not None:
            W[:, :u] = self._PhiT[cols[:, None, :], cols[None, :, :]]    # Φ_SS
        elif u == 1:
            W[0, 0] = self.scenarios.diagonal().T[cols[0]]               # no column needed
        else:
            W[:, :u] = self.scenarios.Phi.gather(cols)
        W[:, u:] = self._gT[cols].transpose(0, 2, 1, 3)              # g_Sᵀ
        return W

    def _reduction(self, X: np.ndarray, keep: bool = False):
        """(q (C, P, M), pivots (u, P, M), diagonal (u, P, M), W before elimination or None):
        the reduction of eq 27 of every load column (``keep``: with its inputs)."""
        W = self._gather(X)
        u = X.shape[1]
        kept = W.copy() if keep else None
        diag = W[np.arange(u), np.arange(u)]
        pivots = np.empty(diag.shape)
        q = semidefinite_reduction(W, u, pivot_threshold(diag, self.floor), pivots)
        return q, pivots, diag, kept

    def _ratio(self, q: np.ndarray) -> np.ndarray:
        """β (..., M, L) from column reductions q (C, ..., M): pooled per load set."""
        q = np.moveaxis(self.scenarios.pool(q, axis=0), 0, -1)      # (..., M, L)
        return np.where(self._corrects, 1.0 - q / self._twoV, 0.0)

    def _failure_beta(self, X: np.ndarray) -> np.ndarray:
        """β (P, u, M, L) of placements X (P, u) with link k lost, for every k: Schur
        complements of the intact factorization (:func:`~placement.search.objective.failures.drop_each`)
        where it is well conditioned, else the u smaller placements factored."""
        P, u = X.shape
        q, pivots, diag, W = self._reduction(X, keep=True)
        threshold = np.maximum(DOWNDATE_TOL * diag, self.floor)
        stable = np.all(pivots > threshold, axis=0)                      # (P, M)
        qk = drop_each(W[:, :u], W[:, u:], q, stable)                   # (u, C, P, M)
        redo = np.flatnonzero(~stable.all(axis=1)) if u > 1 else np.zeros(0, dtype=np.intp)
        if redo.size:
            rows = X[redo]
            smaller = np.stack([np.delete(rows, k, axis=1) for k in range(u)], axis=1)
            direct = self._reduction(smaller.reshape(-1, u - 1))[0]     # (C, n·u, M)
            qk[:, :, redo] = direct.reshape(-1, redo.size, u, self.M).transpose(2, 0, 1, 3)
        return self._ratio(qk.transpose(1, 2, 0, 3))                    # (P, u, M, L)

    def _bounded_beta(self, X: np.ndarray, exact: bool, pending=None, rows=None) -> np.ndarray:
        """β (P, M, L) with the link forces bounded (:mod:`placement.search.objective.bounded`):
        the unbounded reduction and its forces, and the box QPs where a bound binds — all of
        them when ``exact``, else those that can decide a placement's worst scenario (fixed
        load sets only: C = L) — added to ``pending``, or solved here when none is given."""
        W = self._gather(X)
        cols = X.T
        u, P = cols.shape
        threshold = pivot_threshold(W[np.arange(u), np.arange(u)], self.floor)
        Phi_SS, g_S = W[:, :u].copy(), W[:, u:].copy()
        columns = []
        q = semidefinite_reduction(W, u, threshold, columns=columns).transpose(1, 2, 0)
        beta = np.where(self._corrects, 1.0 - q / self._twoV, 0.0)
        f = forces_from_factor(columns, u)                           # (u, L, P, M)
        items = binding_items(beta, Phi_SS, g_S, f, self._boundsT[cols], self._twoV,
                              self._corrects, None if exact else self._item_measure)
        if pending is None:
            here = BindingItems(self._twoV)
            here.add(np.arange(P), *items)
            self.bounded_items += here.solve(beta)
        else:
            pending.add(rows, *items)
        return beta


def check_combination(scenarios: ScenarioSet, robust: str, measure: str) -> None:
    """Refuse, with one line, a scenario set with limits and random load sets that lacks
    the Gram matrices of its columns (:meth:`~placement.search.scenarios.ScenarioSet.check_bounded`).
    Limits with random load sets (:mod:`placement.search.objective.sampled`), and limits and
    the residual measure with ``one-failure`` (:mod:`placement.search.objective.composed`,
    :func:`~placement.search.objective.failures.worst_failure`), are supported."""
    if scenarios.bounds is not None:
        scenarios.check_bounded()


#: the factorization the Monte Carlo path of :mod:`placement.search.objective.sampled` uses
KERNEL = (semidefinite_reduction, pivot_threshold)


def noise_floor(scenarios: ScenarioSet) -> np.ndarray:
    """Per configuration (M,): ``NOISE_TOL · max_j Φ_jj``, the round-off floor of a pivot."""
    return NOISE_TOL * scenarios.diagonal().max(axis=1)
