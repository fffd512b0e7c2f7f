"""The tolerances and sizes of the box QP (:mod:`vgtcore.correction.bounded`), in one place."""

#: a Cholesky pivot not above this fraction of its own diagonal entry marks a dependent link
#: (the batched objective of :mod:`placement` imports both: the bounded and the unbounded
#: correction drop the same links)
PIVOT_TOL = 1e-10
#: a pivot below this fraction of the item's largest A_jj is round-off (a link with no effect)
NOISE_TOL = 1e-14
#: a pivot below −max(INDEFINITE_TOL, 1000 ε / ρ) · A_kk in the first (whole) factorization,
#: ρ the smallest kept pivot over its A_jj (round-off in a pivot grows as ε / ρ): A is
#: indefinite
INDEFINITE_TOL = 1e-8
#: a pivot below this fraction of its A_kk (dropped, or kept but nearly dependent, so that
#: the pivots after it carry round-off of ε / ρ): the item goes to the minimum-norm stage,
#: whose rank decision (eigenvalues of the scaled matrix) does not suffer from it
SUSPECT_TOL = 1e-6
#: relative eigenvalue cut-off of the null space in the minimum-norm stage
RANK_TOL = 1e-12
#: relative KKT tolerance of the convergence test (see :func:`vgtcore.correction.bounded.kkt_residual`)
KKT_TOL = 1e-12
#: projected-Newton passes (plus u // 2) before an open item turns to the primal method
NEWTON_PASSES = 6
#: items per chunk: at most CHUNK_ITEMS, and about CHUNK_ENTRIES entries of A (the working
#: set of a chunk stays in cache and its temporaries are reused, not page-faulted afresh)
CHUNK_ITEMS, CHUNK_ENTRIES = 8_192, 2**19
#: pass cap of the per-item fallback
FALLBACK_PASSES = 10_000
