"""Random rod errors: the expected correction in closed form, its Monte Carlo estimate, and
the statistics of the statics (:mod:`vgtcore.correction.load_columns` says how a random case becomes
load columns).

Each realization of the errors is corrected optimally by the links, which see the realized
distortion: ``f(z) = −A⁺ b(z)`` (eq 25) is linear in the errors z and the residual ``v(z)``
of eq 22 (or eq 29) quadratic. So with independent zero-mean errors

    E[V] = Σ_j V_j,   E[v] = Σ_j v_j,   β = E[v] / E[V]        (eq 27 in expectation)

over the load columns j (the mean load and one column per error at one standard deviation):
the value of a random case is a ratio of expectations — a pooled ratio — computed without
sampling. :func:`expected_correction` evaluates it with the direct formulas of eqs 19-30,
column by column; the placement search reaches the same number through the fast form
(``placement.search``). :func:`monte_carlo` estimates the same ratio from sampled
realizations (each corrected by the same direct formulas), with its standard error and a
quantile of the residual.

With force or stroke limits (:mod:`vgtcore.correction.limits`) each realization's correction
is a box QP (:mod:`vgtcore.correction.bounded`): ``v(z)`` is no longer quadratic in z, and
``E[v]`` has no closed form. :func:`monte_carlo` with ``limits`` then corrects every sampled
realization with the bounded forces, and its ratio of the sample means, with its standard
error, is the estimate; :func:`expected_correction` stays the unbounded closed form.
:func:`principal_columns` compresses a random case's error columns to as many as the measure can
see, exactly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as la

from ..errors import ModelError
from ..initial_strain import equivalent_forces
from .direct import influence_matrix
from .influence import Influence
from .kinds import ObjectiveKind, objective_kind
from .limits import Limits
from .load_columns import load_columns

#: realizations corrected at once by :func:`monte_carlo` (bounds its memory)
SAMPLE_BLOCK = 1024


def principal_columns(g: np.ndarray, gram: np.ndarray, width: int, rotation: bool = False):
    """The ``width`` principal columns of r error columns: (g' (width, c), E[2V]), and with
    ``rotation`` the (r, width) matrix R of the change, ``g' = Rᵀ g`` (the identity's first
    columns when the columns are kept as they are).

    ``g`` (r, c): the objective's g of each error column (eqs 26, 28-30); ``gram`` (r, r):
    the measure's Gram matrix of the columns (2V_ij, its diagonal 2V_j). With
    ``gram = V Λ Vᵀ`` the rotated columns ``g' = Vᵀ g`` describe the same errors (an
    orthogonal change of the independent standard normals), and the q of eq 27 summed over
    columns is invariant under it; column i of g' has 2V'_i = λ_i. A column with λ_i = 0
    leaves nothing to measure and has ``g'_i = 0`` (g lies in the range of the measure), so
    keeping the ``width`` largest — at least the rank of ``gram`` — is exact. Fewer columns
    than ``width`` are padded with zero columns, which add nothing to any q.
    """
    r, c = g.shape
    out = np.zeros((width, c))
    if r == 0:
        return (out, 0.0, np.zeros((0, width))) if rotation else (out, 0.0)
    total = float(np.trace(gram))
    if r <= width:
        out[:r] = g
        return (out, total, np.eye(r, width)) if rotation else (out, total)
    lam, V = la.eigh(0.5 * (gram + gram.T))
    keep = np.argsort(lam)[::-1][:width]
    R = V[:, keep]
    out[:] = R.T @ g
    return (out, total, R) if rotation else (out, total)


def principal_gram(gram: np.ndarray, R: np.ndarray) -> np.ndarray:
    """The Gram matrix (1 + w, 1 + w) of a mean column and its w principal error columns,
    from the Gram matrix ``gram`` (1 + r, 1 + r) of the mean and the r error columns and the
    change R (r, w) of :func:`principal_columns`: ``Tᵀ gram T``, ``T = diag(1, R)``. With
    it the measure of a realization ``x = (1, z)``, z ~ N(0, I_w) in the principal basis,
    is ``2V = xᵀ Γ x`` (:mod:`placement.search.realizations`)."""
    r, w = R.shape
    T = np.zeros((1 + r, 1 + w))
    T[0, 0] = 1.0
    T[1:, 1:] = R
    out = T.T @ gram @ T
    return 0.5 * (out + out.T)


@dataclass(frozen=True)
class ExpectedCorrection:
    """The expected correction of a (partly) random load (module docstring).

    ``objective``: the objective kind's name; ``energy_before`` E[V], ``energy_after`` E[v],
    ``beta`` = E[v] / E[V] (0 when E[V] = 0);
    ``forces`` / ``strokes`` (u,): of the mean load; ``force_std`` / ``stroke_std`` (u,):
    the standard deviations over the errors; ``errors``: the number of independent errors.
    """

    objective: str
    links: tuple[str, ...]
    beta: float
    energy_before: float
    energy_after: float
    forces: np.ndarray
    strokes: np.ndarray
    force_std: np.ndarray
    stroke_std: np.ndarray
    errors: int


@dataclass(frozen=True)
class MonteCarloEstimate:
    """A sampled estimate of the expected correction.

    ``beta`` = mean(v) / mean(V) over ``samples`` realizations, ``standard_error`` its delta
    method standard error; ``quantile`` (a level in (0, 1)): ``residual_quantile`` is that
    quantile of the residual v (J for energy), ``beta_quantile`` that of the realizations'
    own ratios v / V. ``bounds``: the links' force bounds (N) when the correction was
    bounded (None: unbounded); ``force_mean`` / ``force_std``: the sample mean and standard
    deviation of each link's force over the realizations.
    """

    samples: int
    beta: float
    standard_error: float
    quantile: float
    residual_quantile: float
    beta_quantile: float
    bounds: tuple | None = None
    force_mean: tuple = ()
    force_std: tuple = ()


def expected_correction(statics, cases: dict, links,
                        objective: str | ObjectiveKind = "energy") -> ExpectedCorrection:
    """E[v] / E[V] of the combination ``{case: factor}`` corrected by ``links`` (rod ids), by
    the direct formulas of eqs 19-30 on each load column; ``objective``: an objective kind
    or its name (:mod:`vgtcore.correction.kinds`)."""
    model = statics.model
    kind = objective_kind(objective)
    S = _links(model, links)
    cols = load_columns(model, cases)
    F = np.column_stack([cols.mean, cols.error_forces(model)])
    before, after, f = correct_fields(statics, statics.solve(F), S, kind)
    E_V, E_v = float(before.sum()), float(after.sum())
    k = statics.k[S]
    std = np.sqrt(np.sum(f[:, 1:] ** 2, axis=1))
    return ExpectedCorrection(kind.name, tuple(links), E_v / E_V if E_V > 0 else 0.0, E_V, E_v,
                              f[:, 0], f[:, 0] / k, std, std / k, cols.n_errors)


def monte_carlo(statics, cases: dict, links, objective: str | ObjectiveKind = "energy",
                samples: int = 2000, seed=0, quantile: float = 0.95,
                limits: Limits | None = None) -> MonteCarloEstimate:
    """The expected correction estimated from ``samples`` seeded realizations of the errors.

    Each realization draws the free elongations ``e⁰ = s ∘ z`` of the random cases (z standard
    normal, ``default_rng(seed)``), loads the truss with ``F_mean + H k e⁰`` (eq 1), solves it
    and corrects it optimally by the direct formulas (eqs 19-30) — with ``limits``
    (:class:`~vgtcore.correction.limits.Limits`) that limit a link, optimally within the
    links' force bounds (a box QP per realization, the bounded correction of
    :func:`vgtcore.correction.direct.correct`).
    """
    model = statics.model
    if not isinstance(samples, (int, np.integer)) or samples < 2:
        raise ModelError(f"{model.source}: monte carlo samples must be an integer >= 2, got {samples!r}")
    if not 0 < quantile < 1:
        raise ModelError(f"{model.source}: quantile must lie strictly between 0 and 1, got {quantile!r}")
    kind = objective_kind(objective)
    S = _links(model, links)
    bound = limits.bounds(model, S) if limits is not None and limits.limited(S) else None
    cols = load_columns(model, cases)
    spread = cols.error_elongations(model.n_rods)                     # (b, r)
    rng = np.random.default_rng(seed)
    V, v, f = np.empty(samples), np.empty(samples), np.empty((S.size, samples))
    for start in range(0, samples, SAMPLE_BLOCK):
        n = min(SAMPLE_BLOCK, samples - start)
        e0 = spread @ rng.standard_normal((cols.n_errors, n))          # (b, n)
        F = cols.mean[:, None] + equivalent_forces(model, e0)
        part = slice(start, start + n)
        V[part], v[part], f[:, part] = correct_fields(statics, statics.solve(F), S, kind, bound)
    mean_V = V.mean()
    ratio = v.mean() / mean_V if mean_V > 0 else 0.0
    error = float(np.std(v - ratio * V, ddof=1) / np.sqrt(samples) / mean_V) if mean_V > 0 else 0.0
    per = np.divide(v, V, out=np.zeros(samples), where=V > 0)
    return MonteCarloEstimate(int(samples), float(ratio), error, float(quantile),
                              float(np.quantile(v, quantile)), float(np.quantile(per, quantile)),
                              None if bound is None else tuple(bound.tolist()),
                              tuple(f.mean(axis=1).tolist()),
                              tuple(f.std(axis=1, ddof=1).tolist()))


def random_statics(statics, cases: dict):
    """(mean δ (N,), std δ (N,), mean N (b,), std N (b,)) of a (partly) random combination:
    the displacements and axial forces (``N = k (Hᵀδ − e⁰)``) of the mean load, and their
    standard deviations over the independent errors (root of the summed squares of the
    error columns)."""
    model = statics.model
    cols = load_columns(model, cases)
    D = statics.solve(np.column_stack([cols.mean, cols.error_forces(model)]))
    e0 = np.column_stack([cols.mean_elongations, cols.error_elongations(model.n_rods)])
    N = statics.axial_forces(D, e0)
    return (D[:, 0], np.sqrt(np.sum(D[:, 1:] ** 2, axis=1)), N[:, 0],
            np.sqrt(np.sum(N[:, 1:] ** 2, axis=1)))


def dominant_realization(statics, cases: dict,
                         objective: str | ObjectiveKind = "energy") -> np.ndarray:
    """A representative realization (N,) of a (partly) random combination: its mean load plus
    the error pattern that contributes most to E[2V], at one standard deviation — the error
    columns along the leading eigenvector of the measure's Gram matrix of the columns
    (:meth:`vgtcore.correction.influence.Influence.load_gram`). A fixed combination: its load."""
    model = statics.model
    cols = load_columns(model, cases)
    if not cols.random:
        return cols.mean
    errors = cols.error_forces(model)
    influence = Influence(statics, loads={f"e{j}": errors[:, j] for j in range(cols.n_errors)},
                          check=False)
    lam, V = la.eigh(influence.load_gram(objective, np.arange(cols.n_errors)))
    return cols.mean + errors @ V[:, -1]


def _links(model, links) -> np.ndarray:
    links = tuple(links)
    if not links or len(set(links)) != len(links):
        raise ModelError(f"{model.source}: give distinct active links, got {', '.join(links) or 'none'}")
    return model.rod_indices(links)


def correct_fields(statics, D: np.ndarray, S: np.ndarray, objective: str | ObjectiveKind,
                   bound=None):
    """(V (n,), v (n,), f (u, n)) of n displacement fields D (N, n) corrected by the links of
    model rod indices S: the direct formulas of eqs 19-30 (as :func:`vgtcore.correction.direct.correct`
    has them), every field at once (U, A and the least-squares problem shared), by the
    objective kind (or its name) ``objective``
    (:meth:`~vgtcore.correction.kinds.ObjectiveKind.correct_fields`); ``bound`` (u,): the
    link force bounds (the bounded correction of each field), None: unbounded."""
    kind = objective_kind(objective)
    kind.check_model(statics.model)
    return kind.correct_fields(statics, D, S, influence_matrix(statics, S), bound)  # eq 20
