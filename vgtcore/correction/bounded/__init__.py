"""Bounded link forces: the correction of eqs 22-30 with force limits, as a batched box QP.

The fast form of the correction (:mod:`vgtcore.correction.influence`) reduces every objective to a
quadratic form ``(Φ, g, 2V)``: for a placement S of u links in one scenario, with
``A = Φ_SS`` (u×u, symmetric positive semidefinite: the member flexibility of the links) and
``b = g_S`` (the rod elongations under the load), the residual energy after link forces f is

    r(f) = V + q(f),     q(f) = ½ fᵀ A f + bᵀ f,     V = twoV / 2 > 0,

the energy objective of eqs 22-27 (``v = r(f*)``, ``β = v / V``, eq 27; unbounded:
``f = −Φ_SS⁺ g_S`` of eq 25 and ``β = 1 − g_Sᵀ Φ_SS⁺ g_S / 2V``). The precision-point
objective of eqs 28-30 has the same form with ``Φ^c = Wᵀ ξ W``, ``g^c = Wᵀ ξ δ_c`` and
``2V_m = δ_cᵀ ξ δ_c`` (the ½ that eq 30 drops cancels in β_m), and so has the component
objective (eqs 2-27, block-diagonal Φ^e); so one solver serves them all, per load set. A real
actuator has a force capacity: link j may only push or pull up to ``c_j`` (``c_j = k_j e_j,max`` for
a stroke limit), and the correction becomes the box-constrained QP

    minimize q(f)   subject to   −c ≤ f ≤ c      (c ≥ 0; an entry may be +inf: no limit).

:func:`box_qp` solves it for a whole batch of (placement, scenario) pairs at once and
:func:`bounded_beta` turns the optimum into β = (V + q*) / V.

**Method** (vectorized over the batch: Python loops only over passes and over the u
columns, never over items; arrays are held batch-last, ``(u, u, n)``, so that each column
operation is one contiguous slab of the batch, and the batch is cut into chunks of at most
8 192 items that stay in cache). An active-set method on faces of the box. The state of an
item is a working set of bounds s ∈ {−1, 0, +1}^u (0: free; ``c_j = 0`` pins ``f_j = 0`` for
good). Every pass, on the items not yet converged:

1. *face solve* — with B the working bounds (``f_B = s_B c_B``) and F the free links, solve
   ``A_FF p_F = −(b_F + A_FB f_B)`` by a semidefinite Cholesky factorization of the masked
   matrix (A on F×F, identity on the B rows; packed lower triangle, forward solve folded in):
   a pivot not above ``PIVOT_TOL · A_kk`` (or the round-off floor ``NOISE_TOL · max_j A_jj``)
   marks a link dependent on the previous ones (two collinear rods in a chain, a link named
   twice); its column is dropped and its force is 0 — the test of the batched objective
   (:mod:`placement`). Because the right-hand side lies in range(A_FF) whenever b lies in
   range(A) (b = g_S = H_Sᵀ δ does), p is an exact minimizer of q on the face;
2. *multipliers* — the gradient ``γ = A p + b`` gives the multiplier of each working bound:
   a bound at +c with γ_j > 0 or at −c with γ_j < 0 has the wrong sign (releasing it lowers
   q). The item is converged when p is feasible and no multiplier has the wrong sign: the
   KKT conditions (stationarity on the free set, multiplier signs on the active bounds,
   feasibility) hold to the relative tolerance ``tol`` (see :func:`kkt_residual`);
3. *update* — for the first ``6 + u // 2`` passes, a projected-Newton (primal-dual active
   set) update: release every wrong-signed bound and add every bound that p violates, at
   once. That converges in 2-5 passes on almost every item, but it is not monotone and can
   cycle; an item still open after those passes turns, from the feasible point clip(p), to
   the *primal active-set method*: if p leaves the box, step from f towards p as far as the
   box allows and add the blocking bound(s) (q decreases, p minimizing the convex q on the
   face); if p is feasible, f = p and the worst wrong-signed bound is released. Monotone in
   q, so it ends (no cycling short of exact degeneracy).

Pass 1 has no working bound, so it is the unbounded solve of eq 25: an item none of whose
limits binds (all of them, with ``bound = inf``) ends there with ``f = −A⁻¹b``. A pass costs
about one unbounded solve on the items still open (``studies/benchmarks/bounded_throughput.py``
times it against ``np.linalg.solve`` on VGT placements; its CSV has the ratios).

The passes are capped (``4u + 10`` by default). An item that has not converged within the
cap, or whose face system turned out inconsistent (b with a component outside range(A):
q then decreases without limit along a null direction of A_FF), is finished by an *exact
per-item fallback*: the primal active-set loop on that item alone, with minimum-norm face
solves by eigenvalues of the Jacobi-scaled face ``D A_FF D`` (D = diag(A)^−½, so the rank
decision does not depend on the units of the links), Bland's rule (release the violator of
smallest index) against cycling, and a descent step along the null space on an
inconsistent face — raising :class:`BoxQPError` when no bound stops it (q unbounded
below). Should a working set come back all the same (only ill-conditioning can do that),
the item gets the best feasible point met, its ``kkt`` says how good, and it is counted in
``BoxQPResult.inexact``.

How often each path runs, counted over the 28 785 items that ``tests/correction/test_bounded.py``
solves (u = 1…16, 4 258 of them singular, bounds from loose to 2 % of the unbounded force,
link units spread over 10^±2.5): the vectorized passes finish every item except where a
test asks for the fallback — 58 items under ``max_passes=1``, and 2 with b outside range(A)
(a zero A; two collinear links under opposite elongations) — and ``inexact`` is never
counted. Full-rank items end within the projected-Newton passes (at most 8 passes at
u = 16); singular ones take up to 43 passes (u = 16, cap 74), because the face solutions of
a singular face jump between the bases that the dropped columns leave. In the benchmark
(VGT data, ``studies/benchmarks/bounded_throughput.py``) items end in at most 4 passes and
the fallback never runs.

**Minimum norm.** The optimal value q* is unique, and so is the gradient γ* at the optimum;
where A (over the links not pinned) is singular the optimal forces are not. Every optimum
keeps the links with γ*_j ≠ 0 at their bound (``−sign(γ*_j) c_j``), and the others, Z, may
move in ``null(A_ZZ)`` within the box. :func:`box_qp` returns the *minimum-norm* optimum,
exactly, not by a Tikhonov continuation: a second stage, run on the items whose first face
solve dropped a pivot (or kept one below ``SUSPECT_TOL``), projects the origin onto the
optimal set ``{f_Z ∈ f*_Z + null(A_ZZ)} ∩ box`` — a least-distance problem. N, an
orthonormal basis of ``null(A_ZZ)``, comes from the eigenvectors of the Jacobi-scaled
``D A_ZZ D`` with eigenvalues ≤ ``RANK_TOL`` times the largest (as
:class:`~vgtcore.correction.influence.QuadraticForm`, but scale-free), times D and orthonormalized by QR;
with ``P = N Nᵀ`` the point of the optimal set nearest the origin is ``x0 = f* − P f*`` plus
a correction ``P_{:,W} y`` along the bounds W it meets. A primal active-set loop over W
(same passes, masks and semidefinite Cholesky, on ``P_WW y = s_W c_W − x0_W``; a bound at +c
with y_j > 0, at −c with y_j < 0 is released) finds it; when x0 lies in the box — the usual
case — that is one pass, the minimum-norm step in the null space of the free set. Items not
finished within the cap fall back to the Lawson–Hanson reduction of the least-distance
problem to non-negative least squares (``scipy.optimize.nnls``), per item. Last, the point
is polished: the minimum-norm optimum is the minimum-norm solution of its own face, so that
face is solved once more (``x_F = −A_FF⁺ (b_F + A_FB x_B)``, scaled eigenvalues) to remove
what round-off let into range(A). The moves stay in null(A_ZZ), so q, γ and the KKT
conditions are unchanged; with infinite bounds the result is ``−A⁺b`` (eq 25).

Inputs are checked: NaN or infinite A or b, NaN or negative bounds, shapes that do not
broadcast, a non-symmetric or indefinite A raise :class:`BoxQPError` (a ``ValueError``)
with one line. The result is never NaN.

**Modules.** :mod:`~vgtcore.correction.bounded.solver` (the public functions and the chunks),
:mod:`~vgtcore.correction.bounded.layout` (input checks, batch-last layout),
:mod:`~vgtcore.correction.bounded.kernels` (the batched face solve, the KKT scale and tests, the step to
the box), :mod:`~vgtcore.correction.bounded.active_set` (the vectorized passes),
:mod:`~vgtcore.correction.bounded.fallback` (the per-item loop),
:mod:`~vgtcore.correction.bounded.min_norm` (the minimum-norm stage),
:mod:`~vgtcore.correction.bounded.values` (:func:`box_qp_values`: the optimal values alone,
batch-last, from a given working set: the placement objective's path) and
:mod:`~vgtcore.correction.bounded.tolerances`.
"""

from .errors import BoxQPError
from .solver import BoxQPResult, bounded_beta, box_qp, kkt_residual
from .tolerances import (
                         CHUNK_ENTRIES,
                         CHUNK_ITEMS,
                         FALLBACK_PASSES,
                         INDEFINITE_TOL,
                         KKT_TOL,
                         NEWTON_PASSES,
                         NOISE_TOL,
                         PIVOT_TOL,
                         RANK_TOL,
                         SUSPECT_TOL,
)
from .values import box_qp_values

__all__ = ["BoxQPError", "BoxQPResult", "bounded_beta", "box_qp", "box_qp_values", "kkt_residual",
           "CHUNK_ENTRIES", "CHUNK_ITEMS", "FALLBACK_PASSES", "INDEFINITE_TOL", "KKT_TOL",
           "NEWTON_PASSES", "NOISE_TOL", "PIVOT_TOL", "RANK_TOL", "SUSPECT_TOL"]
