"""Scenario precompute: the quadratic forms of every (configuration m, load set l).

A placement problem is posed over scenarios s = (m, l): configuration m is the full model at
one position (same topology, other node coordinates), load set l a force vector. In each
configuration the stiffness matrix is factorized once (eq 1) and the chosen objective kind —
whole-structure energy (eqs 22-27), precision points (eqs 28-30) or component-wise energy
(eqs 2-27) — is reduced to its fast form (:class:`vgtcore.correction.influence.QuadraticForm`)

    β_{m,l}(S) = 1 − g_{m,l,S}ᵀ Φ_{m,SS}⁺ g_{m,l,S} / 2V_{m,l}

over the candidate rods. :class:`ScenarioSet` stacks them: ``Phi`` (M, c, c), ``g`` (M, C, c),
``twoV`` (M, L), and with force or stroke limits (:mod:`vgtcore.correction.limits`) the bound of every
candidate's force in every configuration, ``bounds`` (M, c): ``min(max_force, k_m ·
max_stroke)`` with the candidate's stiffness k_m = E A / l at configuration m. It is all that
the placement methods consume: plain arrays and labels, picklable and cheap to ship to
parallel workers.

Load columns: a load set is a block of columns of ``g``. A fixed load set is one column. A
load set with random rod errors (:mod:`vgtcore.correction.load_columns`) is its mean column followed by
its error columns, compressed exactly to at most as many as the objective's measure can see
(:func:`column_layout`, :func:`vgtcore.correction.random_errors.principal_columns`); its β is the pooled
ratio ``1 − Σ_j q_j / 2V`` over the block, with 2V the expected measure E[2V]
(:meth:`ScenarioSet.pool`), which is ``E[v] / E[V]`` with each realization corrected
optimally. With force or stroke limits that expectation has no closed form: the set keeps
the Gram matrices of each random set's columns (``column_gram``) and the sample
(``monte_carlo``), of which :mod:`placement.search.realizations` makes the realizations the
objective estimates β on (:attr:`ScenarioSet.sampled`).

Storage: Φ is M·c² doubles. When that would take more than half of the free memory,
``storage="auto"`` (the default) builds a lazy set instead (:class:`placement.search.lazy.LazyPhi`:
per configuration the factors and Φ_jj, columns computed in blocks when a placement needs
them, cached) and says so with a :class:`ScenarioStorageWarning`; ``"dense"`` and ``"lazy"`` force
one form. Values agree to round-off; the methods that read the whole Φ (``bnb``) need the
dense form.

Configurations are computed in parallel with joblib (:func:`placement.parallel.parallel_map`),
a few chunks of configurations per worker (:data:`TASKS_PER_WORKER`): one configuration of a
small model is a millisecond of work, less than what a process pool spends to ship a task.
Workers only read their arguments.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from placement.errors import PlacementError
from placement.parallel import effective_jobs, one_blas_thread, parallel_map
from placement.search.lazy import LazyPhi, available_memory, diagonal_blocks
from placement.search.realizations import MonteCarlo, Realizations
from vgtcore.correction.bounded import box_qp
from vgtcore.correction.influence import Influence, QuadraticForm
from vgtcore.correction.initial_residual import check_initial_residual, load_set_vector
from vgtcore.correction.kinds import ObjectiveKind, objective_kind
from vgtcore.correction.limits import Limits
from vgtcore.correction.load_columns import load_columns
from vgtcore.correction.random_errors import principal_columns, principal_gram
from vgtcore.errors import ModelError, NothingToCorrect, VGTError
from vgtcore.model import Model
from vgtcore.statics import Statics

#: chunks of configurations per worker in :func:`build_scenarios` (more than one, so that
#: configurations of unequal cost still keep every worker busy)
TASKS_PER_WORKER = 4
STORAGES = ("auto", "dense", "lazy")



class ScenarioStorageWarning(UserWarning):
    """The scenario set is lazy because the dense Φ would not fit in memory."""


@dataclass(frozen=True, eq=False)
class ScenarioSet:
    """The quadratic forms of M configurations × L load sets over c candidate rods.

    ``objective``: the objective kind's name (:mod:`vgtcore.correction.kinds`).
    ``Phi`` (M, c, c), ``g`` (M, C, c), ``twoV`` (M, L): the form of
    :class:`~vgtcore.correction.influence.QuadraticForm` per configuration; ``Phi`` is an array or a
    :class:`~placement.search.lazy.LazyPhi` (``lazy``). Labels: ``configurations``
    (M names), ``loads`` (L names), ``candidates`` (c rod ids, model order),
    ``rod_indices`` (c model rod indices), ``components`` (c component names or None).
    ``error_columns`` (L,): the error columns of each load set (None: none anywhere); set l
    holds the columns ``column_starts[l]`` … of g: its mean column, then its error columns,
    so that C = L + Σ error_columns (module docstring).
    ``bounds`` (M, c): the bound b_{m,j} (N) of each candidate's force in each configuration
    (inf: no limit), None when no candidate has a limit (the unbounded correction).
    With limits and random load sets (:attr:`sampled`) the objective estimates each random
    set's β by Monte Carlo (:mod:`placement.search.realizations`): ``column_gram`` holds, per
    load set, None (fixed) or the Gram matrix Γ (M, 1 + w, 1 + w) of its mean and error
    columns in the objective's measure, and ``monte_carlo`` the sample
    (:class:`~placement.search.realizations.MonteCarlo`; None: its defaults).
    """

    objective: str
    Phi: np.ndarray | LazyPhi
    g: np.ndarray
    twoV: np.ndarray
    configurations: tuple[str, ...]
    loads: tuple[str, ...]
    candidates: tuple[str, ...]
    rod_indices: np.ndarray
    components: tuple[str | None, ...]
    source: str = "<model>"
    error_columns: tuple[int, ...] | None = None
    bounds: np.ndarray | None = None
    column_gram: tuple | None = None
    monte_carlo: MonteCarlo | None = None

    @property
    def random(self) -> bool:
        """Whether some load set holds random errors (more than one column)."""
        return self.error_columns is not None and any(self.error_columns)

    @property
    def n_columns(self) -> int:
        """C: the load columns of g."""
        return self.g.shape[1]

    @property
    def column_starts(self) -> np.ndarray:
        """(L,) the first column (the mean) of each load set's block."""
        widths = np.ones(self.n_loads, dtype=np.intp)
        if self.error_columns is not None:
            widths += np.asarray(self.error_columns, dtype=np.intp)
        return np.concatenate([[0], np.cumsum(widths)[:-1]]).astype(np.intp)

    def pool(self, q: np.ndarray, axis: int = -1) -> np.ndarray:
        """Sums of ``q`` over each load set's columns along ``axis`` (C entries → L)."""
        if not self.random:
            return q
        return np.add.reduceat(q, self.column_starts, axis=axis)

    @property
    def sampled(self) -> bool:
        """Whether the objective estimates β by Monte Carlo: force or stroke limits with a
        random load set (each realization's bounded correction is a box QP, and their
        expectation has no closed form; :mod:`placement.search.realizations`)."""
        return self.bounds is not None and self.random

    def check_bounded(self) -> None:
        """Refuse a set with limits and random load sets that lacks what its realizations
        are made of (``column_gram``: built without limits, the bounds added later)."""
        if self.sampled and self.column_gram is None:
            raise PlacementError(f"{self.source}: force/stroke limits with random load sets "
                                 f"need the Gram matrices of the sets' columns: build the "
                                 f"scenario set with the limits (build_scenarios(limits=...))")

    @cached_property
    def realizations(self) -> Realizations:
        """The realized load columns of the random sets (:attr:`sampled` sets only), the
        same for every placement and process."""
        self.check_bounded()
        if not self.sampled:
            raise PlacementError(f"{self.source}: only a scenario set with limits and random "
                                 f"load sets is sampled")
        return Realizations(self.error_columns, self.column_gram, self.twoV,
                            self.monte_carlo or MonteCarlo())

    def __getstate__(self):
        state = dict(self.__dict__)
        state.pop("realizations", None)                 # made again, the same, where needed
        return state

    def __setstate__(self, state):
        self.__dict__.update(state)

    @property
    def n_configurations(self) -> int:
        return len(self.configurations)

    @property
    def n_loads(self) -> int:
        return len(self.loads)

    @property
    def n_scenarios(self) -> int:
        return self.n_configurations * self.n_loads

    @property
    def n_candidates(self) -> int:
        return len(self.candidates)

    @property
    def labels(self) -> list[tuple[str, str]]:
        """(configuration, load) of every scenario, configuration-major (the flat order)."""
        return [(m, l) for m in self.configurations for l in self.loads]

    @property
    def lazy(self) -> bool:
        """Whether Φ is computed on demand (:class:`~placement.search.lazy.LazyPhi`)."""
        return isinstance(self.Phi, LazyPhi)

    def diagonal(self) -> np.ndarray:
        """Φ_jj (M, c) of every configuration."""
        return self.Phi.diagonal() if self.lazy else np.diagonal(self.Phi, axis1=1, axis2=2)

    def block(self, m: int, S) -> np.ndarray:
        """Φ_{m,SS} (u, u): configuration ``m`` (an index), candidate positions S."""
        S = np.asarray(S, dtype=np.intp)
        return self.Phi.submatrix(m, S) if self.lazy else self.Phi[m][np.ix_(S, S)]

    def column_forces(self, m: int, S) -> np.ndarray:
        """Link forces ``f = −Φ_SS⁺ g_S`` (C, u) of each load column (eq 25), configuration m;
        with limits (fixed load sets only) the minimum-norm optimum within
        ``|f| ≤ bounds[m, S]`` (:func:`vgtcore.correction.bounded.box_qp`)."""
        S = np.asarray(S, dtype=np.intp)
        if self.bounds is not None:
            if self.random:
                raise PlacementError(f"{self.source}: with limits the forces of a random set's "
                                     f"error columns mean nothing (the bounded forces are not "
                                     f"linear in the errors): use forces(m, S) and "
                                     f"force_deviations(m, S)")
            return box_qp(self.block(m, S), self.g[m][:, S], self.bounds[m, S]).forces
        form = QuadraticForm(self.block(m, S), self.g[m][:, S], np.zeros(self.n_columns))
        return form.forces(np.arange(S.size))

    def forces(self, m: int, S) -> np.ndarray:
        """Link forces ``f = −Φ_SS⁺ g_S`` (L, u) of placement S in configuration m (eq 25):
        of each load set's mean load (with limits the bounded optimum of that load)."""
        if self.sampled:
            S = np.asarray(S, dtype=np.intp)
            return box_qp(self.block(m, S), self.g[m][self.column_starts][:, S],
                          self.bounds[m, S]).forces
        return self.column_forces(m, S)[self.column_starts]

    def force_deviations(self, m: int, S) -> np.ndarray:
        """Standard deviations (L, u) of the link forces over each load set's random errors
        (the forces are linear in the errors: the root of their squares summed over the
        error columns); zero for fixed load sets. With limits (:attr:`sampled`) the bounded
        forces are not linear in the errors: the sample standard deviation of the bounded
        forces over the objective's realizations (a Monte Carlo estimate)."""
        if self.sampled:
            return self._sampled_deviations(m, np.asarray(S, dtype=np.intp))
        f2 = self.column_forces(m, S) ** 2
        f2[self.column_starts] = 0.0
        return np.sqrt(self.pool(f2, axis=0))

    def _sampled_deviations(self, m: int, S: np.ndarray) -> np.ndarray:
        real = self.realizations
        G = real.realize(self.g[m][:, S].T, self.column_starts)              # (u, C')
        f = box_qp(self.block(m, S), G.T, self.bounds[m, S]).forces         # (C', u)
        out = np.zeros((self.n_loads, S.size))
        for l, w in enumerate(real.widths):
            if w:
                t = real.starts[l]
                out[l] = np.std(f[t:t + real.samples], axis=0, ddof=1)
        return out

    @property
    def nbytes(self) -> int:
        """Bytes held by the arrays of the scenario set (a lazy Φ: its full cache)."""
        extra = 0 if self.bounds is None else self.bounds.nbytes
        extra += sum(x.nbytes for x in self.column_gram or () if x is not None)
        return int(self.Phi.nbytes + self.g.nbytes + self.twoV.nbytes + self.rod_indices.nbytes
                   + extra)

    @property
    def memory(self) -> str:
        """``nbytes`` as a human-readable string (``"1.4 MB"``)."""
        return human_bytes(self.nbytes)

    def form(self, m: int) -> QuadraticForm:
        """The :class:`QuadraticForm` of configuration ``m`` (an index); dense sets only."""
        if self.lazy:
            raise PlacementError(f"{self.source}: the scenario set is lazy (Φ on demand): use "
                                 f"block(m, S) or forces(m, S) instead of form(m)")
        if self.random:
            raise PlacementError(f"{self.source}: random load sets pool several columns, which "
                                 f"a QuadraticForm has one each: use column_forces(m, S)")
        return QuadraticForm(self.Phi[m], self.g[m], self.twoV[m])

    def positions(self, rod_ids) -> np.ndarray:
        """Candidate positions (0-based, into ``candidates``) of the given rod ids."""
        index = {r: i for i, r in enumerate(self.candidates)}
        out = []
        for r in rod_ids:
            if r not in index:
                raise PlacementError(f"{self.source}: rod {r!r} is not a candidate for active links")
            out.append(index[r])
        return np.array(out, dtype=np.intp)

    def describe(self) -> str:
        storage = (f"Φ on demand, cache up to {self.memory}" if self.lazy else self.memory)
        limits = ("" if self.bounds is None else
                  f", link forces bounded ({int(np.isfinite(self.bounds).any(axis=0).sum())} "
                  f"candidates with a limit)")
        if self.sampled:
            mc = self.monte_carlo or MonteCarlo()
            limits += (f", random sets estimated by Monte Carlo ({mc.samples} realizations, "
                       f"seed {mc.seed})")
        return (f"{self.objective} objective: {self.n_configurations} configuration(s) × "
                f"{self.n_loads} load set(s), {self.n_candidates} candidate rods, {storage}"
                f"{limits}")


def human_bytes(n: int) -> str:
    value = float(n)
    for unit in ("B", "kB", "MB", "GB"):
        if value < 1000 or unit == "GB":
            return f"{value:.0f} {unit}" if unit == "B" else f"{value:.1f} {unit}"
        value /= 1000
    raise AssertionError("unreachable")  # pragma: no cover


def candidate_rods(model: Model, candidates=None, exclude=None) -> np.ndarray:
    """Model indices (ascending) of the candidate rods.

    Default: every rod of kind ``"rod"``; ``candidates``: a list of rod ids; ``exclude``: rod
    ids removed from either. Unknown or repeated ids raise :class:`ModelError`.
    """
    if candidates is None:
        chosen = model.rods_of_kind("rod")
    else:
        ids = list(candidates)
        _no_repeats(model, ids, "candidates")
        chosen = np.sort(model.rod_indices(ids))
    if exclude:
        ids = list(exclude)
        _no_repeats(model, ids, "exclude")
        chosen = np.setdiff1d(chosen, model.rod_indices(ids))
    if chosen.size == 0:
        raise PlacementError(f"{model.source}: no candidate rods for active links")
    return chosen.astype(np.intp)


def _no_repeats(model, ids, what):
    seen = set()
    for r in ids:
        if r in seen:
            raise ModelError(f"{model.source}: rod {r!r} is named twice in {what}")
        seen.add(r)


def configuration_models(model: Model, configurations=None) -> dict[str, Model]:
    """``{name: Model}`` from ``None`` (the model itself, named ``"m0"``), a sequence of
    Models or (n_nodes, dim) coordinate arrays (named ``m0, m1, …``) or a mapping of names to
    either."""
    if configurations is None:
        return {"m0": model}
    if isinstance(configurations, Mapping):
        items = list(configurations.items())
    else:
        items = [(f"m{i}", c) for i, c in enumerate(configurations)]
    if not items:
        raise PlacementError(f"{model.source}: no configurations given")
    out = {}
    for name, conf in items:
        if isinstance(conf, Model):
            if (conf.n_nodes != model.n_nodes or conf.n_rods != model.n_rods
                    or not np.array_equal(conf.rod_nodes, model.rod_nodes)):
                raise PlacementError(f"configuration {name!r}: its topology differs from "
                                     f"{model.source}")
            out[str(name)] = conf
        else:
            try:
                out[str(name)] = model.with_coords(conf)
            except ModelError as exc:
                raise ModelError(f"configuration {name!r}: {exc}") from None
    return out


def load_sets(model: Model, loads=None) -> dict:
    """``{name: spec}``. A spec is a load-case name, a sequence of names (summed), a
    combination ``{case: factor}``, or a force vector (length N or (n_nodes, dim)); case specs
    come back as ``{case: factor}``, vectors as flat arrays. Default: every load case."""
    if loads is None:
        loads = list(model.load_names)
    if not isinstance(loads, Mapping):
        loads = {name: name for name in loads}
    if not loads:
        raise PlacementError(f"{model.source}: the scenario set is empty: no load cases")
    out = {}
    for name, spec in loads.items():
        if isinstance(spec, str):
            spec = {spec: 1.0}
        elif _is_case_list(spec):
            spec = dict.fromkeys(spec, 1.0)
        if isinstance(spec, Mapping):
            for case, factor in spec.items():
                model.load_case(case)
                if not np.isfinite(factor):
                    raise ModelError(f"{model.source}: load set {name!r}: factor of {case!r} "
                                     f"must be finite, got {factor!r}")
            spec = {str(case): float(factor) for case, factor in spec.items()}
        else:
            spec = np.asarray(spec, dtype=float).reshape(-1)
            if spec.size != model.n_dofs or not np.all(np.isfinite(spec)):
                raise ModelError(f"{model.source}: load set {name!r}: needs {model.n_dofs} "
                                 f"finite numbers, got {spec.size}")
        out[str(name)] = spec
    return out


def _is_case_list(spec) -> bool:
    return isinstance(spec, (list, tuple)) and len(spec) > 0 and all(isinstance(s, str) for s in spec)


def _columns(model: Model, name: str, spec) -> tuple[np.ndarray, np.ndarray]:
    """(mean load (N,), error columns (N, r)) of a load-set spec at this configuration
    (self-weight and initial strains recomputed at its geometry, :mod:`vgtcore.correction.load_columns`);
    sets that leave nothing to correct (cases that cancel, a random part without variance,
    no force on a free DOF) are refused (:func:`vgtcore.correction.initial_residual.load_set_vector`)."""
    if not isinstance(spec, dict):
        return spec, np.zeros((spec.size, 0))
    mean = load_set_vector(model, name, spec)
    cols = load_columns(model, spec)
    if not cols.random:                  # no error columns: no rod vectors to assemble
        return mean, np.zeros((mean.size, 0))
    return mean, cols.error_forces(model)


def _check_pooled(model: Model, kind: ObjectiveKind, names, influence, twoV: np.ndarray,
                  sets: np.ndarray, firsts) -> None:
    """A load set pooled from columns (random errors) leaves something to correct: its E[2V]
    is finite and positive; a fixed set among them has the checks of a single load
    (:func:`vgtcore.correction.initial_residual.check_initial_residual`)."""
    for name, total, (first, width) in zip(names, sets, firsts):
        if width == 0:
            check_initial_residual(model, kind, [name], influence.F[:, first:first + 1],
                                   influence.delta[:, first:first + 1],
                                   twoV[first:first + 1])
        elif not np.isfinite(total):
            raise NothingToCorrect(f"{model.source}: load set {name!r}: its expected initial "
                                   f"residual overflows (E[2V] = {total}): check the model's "
                                   f"units")
        elif not total > 0:
            raise NothingToCorrect(f"{model.source}: load set {name!r}: its expected initial "
                                   f"residual is zero (E[2V] = {total:.3g}): nothing to correct")


def column_layout(model: Model, loads: dict, objective: str | ObjectiveKind) -> tuple[int, ...]:
    """The error columns kept for each load set (0 for a fixed one): its independent errors,
    at most the rank of the objective kind's measure — the free DOFs (energy, component: the
    measure is a function of δ), the corrected DOFs (points;
    :meth:`~vgtcore.correction.kinds.ObjectiveKind.measure_rank`) — so that the compression of
    :func:`vgtcore.correction.random_errors.principal_columns` is exact. The same for every configuration
    (it depends on the topology, the supports and the spec only)."""
    rank = objective_kind(objective).measure_rank(model)
    return tuple(min(load_columns(model, spec).n_errors, rank) if isinstance(spec, dict) else 0
                 for spec in loads.values())


def _configuration_form(name: str, model: Model, candidates: np.ndarray, loads: dict,
                        kind: ObjectiveKind, lazy: bool, layout: tuple[int, ...],
                        grams: bool = False):
    """(Phi, g (C, c), twoV (L,)) of one configuration — Φ_jj (c,) instead of Φ when ``lazy``,
    computed block by block as :class:`~placement.search.lazy.LazyPhi` does (a joblib task:
    reads its arguments only). Load set l is its mean column then its error columns,
    compressed to ``layout[l]`` (:func:`column_layout`). ``grams``: a fourth item, per load
    set None (fixed) or the Gram matrix (1 + w, 1 + w) of its mean and kept error columns
    in the measure (:func:`vgtcore.correction.random_errors.principal_gram`)."""
    try:
        statics = Statics(model)
        parts = [_columns(model, l, spec) for l, spec in loads.items()]
        forces = {}
        for l, (mean, errors) in zip(loads, parts):
            forces[l] = mean
            forces.update({f"{l}#{j}": errors[:, j] for j in range(errors.shape[1])})
        pooled = any(errors.shape[1] for _, errors in parts)
        influence = Influence(statics, candidates, forces, check=not pooled)
        if lazy:
            Phi = diagonal = diagonal_blocks(influence.columns(kind))
            g, twoV = influence.load_terms(kind, diagonal)
        else:
            form = influence.form(kind)
            Phi, g, twoV = form.Phi, form.g, form.twoV
        if not pooled:
            return (Phi, g, twoV, [None] * len(parts)) if grams else (Phi, g, twoV)
        blocks, sets, first, firsts, gram = [], np.empty(len(parts)), 0, [], []
        for l, ((_, errors), width) in enumerate(zip(parts, layout)):
            J = np.arange(first + 1, first + 1 + errors.shape[1])
            kept, total, R = principal_columns(g[J], influence.load_gram(kind, J), width,
                                               rotation=True)
            if grams:
                gram.append(principal_gram(influence.load_gram(kind, np.r_[first, J]), R)
                            if J.size else None)
            blocks += [g[first:first + 1], kept]
            sets[l] = twoV[first] + total
            firsts.append((first, J.size))
            first = J[-1] + 1 if J.size else first + 1
        _check_pooled(model, kind, tuple(loads), influence, twoV, sets, firsts)
    except VGTError as exc:
        raise type(exc)(f"configuration {name!r}: {exc}") from None
    if grams:
        return Phi, np.concatenate(blocks), sets, gram
    return Phi, np.concatenate(blocks), sets


def _configuration_forms(names, models, candidates: np.ndarray, loads: dict,
                         kind: ObjectiveKind, lazy: bool = False, layout: tuple[int, ...] = (),
                         grams: bool = False):
    """(Phi or Φ_jj, g, twoV) of several configurations, stacked (one joblib task); with
    ``grams`` a fourth item, per load set None or its Gram matrices stacked (M, 1+w, 1+w).

    BLAS runs on one thread here, in the main process as in every worker: a multi-threaded
    matrix product sums in another order, and the results must not depend on n_jobs.
    """
    layout = layout or (0,) * len(loads)
    with one_blas_thread():
        parts = [_configuration_form(n, m, candidates, loads, kind, lazy, layout, grams)
                 for n, m in zip(names, models)]
    out = tuple(np.stack(arrays) for arrays in zip(*(p[:3] for p in parts)))
    if grams:
        out += (stack_grams([p[3] for p in parts]),)
    return out


def stack_grams(per_configuration) -> tuple:
    """Per load set, None (fixed) or its Gram matrices of every configuration stacked
    (M, 1+w, 1+w), from a sequence (one per configuration or chunk) of per-set tuples,
    each of single matrices (1+w, 1+w) or of stacks (m, 1+w, 1+w)."""
    sets = list(zip(*per_configuration))
    return tuple(None if first is None else
                 (np.stack(items) if np.ndim(first) == 2 else np.concatenate(items))
                 for first, items in ((s[0], s) for s in sets))


def dense_bytes(n_configurations: int, n_candidates: int, n_loads: int) -> int:
    """Bytes of a dense scenario set: Φ (M c²), g (M L c) and 2V (M L) doubles."""
    return 8 * n_configurations * (n_candidates ** 2 + n_loads * n_candidates + n_loads)


def choose_storage(storage: str, n_configurations: int, n_candidates: int, n_loads: int,
                   source: str) -> str:
    """``"dense"`` or ``"lazy"``: the form of Φ for a requested ``storage`` (module docstring).

    Decided before any work, against the free memory: ``"auto"`` turns lazy, with a
    :class:`ScenarioStorageWarning`, when the dense set would take more than half of it;
    a forced ``"dense"`` that would not fit, or a set whose per-candidate arrays alone
    (Φ_jj, g: M (L + 1) c doubles) would not, is refused with a :class:`PlacementError`.
    """
    if storage not in STORAGES:
        raise PlacementError(f"{source}: unknown scenario storage {storage!r} "
                             f"(use {', '.join(STORAGES)})")
    dense = dense_bytes(n_configurations, n_candidates, n_loads)
    lean = 8 * n_configurations * ((n_loads + 1) * n_candidates + n_loads)
    free = available_memory()
    fits = not free or dense <= free // 2
    if free and (lean > free // 2 or (storage == "dense" and not fits)):
        what = "even computed on demand" if lean > free // 2 else "dense"
        raise PlacementError(
            f"{source}: the scenario set would take {human_bytes(lean if what != 'dense' else dense)} "
            f"{what} ({n_configurations} configurations × {n_candidates} candidates), more "
            f"than half of the {human_bytes(free)} free: use fewer candidates "
            f"(candidates / exclude) or fewer configurations"
            + ("" if what != "dense" else ", or the lazy storage"))
    if storage != "auto":
        return storage
    if fits:
        return "dense"
    warnings.warn(ScenarioStorageWarning(
        f"{source}: a dense scenario set would take {human_bytes(dense)} ({n_configurations} "
        f"configurations × {n_candidates}² candidate pairs), more than half of the "
        f"{human_bytes(free)} free: Φ is computed on demand instead, in cached column blocks"),
        stacklevel=3)
    return "lazy"


def candidate_bounds(models, rods: np.ndarray, limits: Limits) -> np.ndarray | None:
    """``bounds`` (M, c) of a scenario set: each candidate's force bound at each
    configuration (``models``: the M configuration models; ``rods``: the c candidate rod
    indices); None when no candidate has a limit."""
    if not limits.limited(rods):
        return None
    return np.stack([limits.bounds(m, rods) for m in models])


def build_scenarios(model: Model, configurations=None, loads=None, objective: str = "energy",
                    candidates=None, exclude=None, n_jobs=None, storage: str = "auto",
                    cache_bytes: int | None = None, limits: Limits | None = None,
                    monte_carlo: MonteCarlo | None = None,
                    grams: bool | None = None) -> ScenarioSet:
    """Precompute the scenario set of ``model`` (see the module docstring).

    ``configurations``: see :func:`configuration_models`; ``loads``: see :func:`load_sets`;
    ``objective``: the objective kind, ``"energy"``, ``"points"`` or ``"component"``
    (:mod:`vgtcore.correction.kinds`; the name or the kind); ``candidates`` /
    ``exclude``: see :func:`candidate_rods`; ``n_jobs``: joblib workers (default: all cores);
    ``storage``: ``"auto"``, ``"dense"`` or ``"lazy"`` (:func:`choose_storage`);
    ``cache_bytes``: a lazy set's block cache (default: a quarter of the free memory, see
    :class:`~placement.search.lazy.LazyPhi`); ``limits``: the force and stroke limits
    (:class:`~vgtcore.correction.limits.Limits`, default: the model's own); ``monte_carlo``:
    the sample of the estimate of a random set's β under limits
    (:class:`~placement.search.realizations.MonteCarlo`, default its defaults); ``grams``:
    whether to keep the Gram matrices of the random sets' columns (``column_gram``; default:
    when a candidate has a limit and a load set is random).
    A configuration whose K is singular raises
    :class:`~vgtcore.errors.SingularStructureError` naming it; a scenario that leaves
    nothing to correct (a load set whose cases cancel, no force on a free DOF, precision
    points that do not move) :class:`~vgtcore.errors.NothingToCorrect` naming it.
    """
    kind = objective_kind(objective)
    rods = candidate_rods(model, candidates, exclude)
    confs = configuration_models(model, configurations)
    sets = load_sets(model, loads)
    names, models = list(confs), list(confs.values())
    layout = column_layout(model, sets, kind)
    lazy = choose_storage(storage, len(names), rods.size, len(sets) + sum(layout),
                          model.source) == "lazy"
    limits = Limits.of(model) if limits is None else limits
    if grams is None:
        grams = any(layout) and limits.limited(rods)
    tasks = min(len(names), TASKS_PER_WORKER * effective_jobs(n_jobs, len(names)))
    chunks = np.array_split(np.arange(len(names)), tasks)
    parts = parallel_map(_configuration_forms,
                         [([names[i] for i in c], [models[i] for i in c], rods, sets, kind,
                           lazy, layout, grams) for c in chunks], n_jobs=n_jobs)
    Phi, g, twoV = (np.concatenate(arrays) for arrays in zip(*(p[:3] for p in parts)))
    gram = stack_grams([p[3] for p in parts]) if grams else None
    if lazy:
        Phi = LazyPhi(models, rods, kind.name, Phi, cache_bytes)
    bounds = candidate_bounds(models, rods, limits)
    return ScenarioSet(objective=kind.name, Phi=Phi, g=g, twoV=twoV,
                       configurations=tuple(confs), loads=tuple(sets),
                       candidates=tuple(model.rod_ids[i] for i in rods), rod_indices=rods,
                       components=tuple(model.component[i] for i in rods), source=model.source,
                       error_columns=layout if any(layout) else None,
                       bounds=bounds, column_gram=gram if any(layout) else None,
                       monte_carlo=monte_carlo)
