"""Compensation tables: the strokes a controller applies, in every configuration and between.

The active links are driven in operation: in configuration q under load set l the controller
applies the strokes ``e`` of the best placement S_u (the free elongations of eqs 25-27). With
``[compensation]`` in a study (:class:`~placement.campaign.study.types.CompensationOptions`)
a campaign, after its search (and refinement), computes for the best placement of every u
(best over the methods, the first in study order on ties):

1. **the table** — at every configuration of the set (the sampled ones and those a
   refinement added) and every fixed load set, the exact correction
   (:func:`vgtcore.correct`, the study's objective kind and force/stroke limits): the force f
   and stroke e of every link, β, and the total axial load each link's actuator carries
   (:func:`vgtcore.member_checks`, the strokes applied as free elongations). Per chunk of
   :data:`TABLE_CHUNK` configurations, one factorization of K each; a random load set is left
   out (its errors have zero mean: its strokes are random too) and the summary says so;
2. **the interpolant** of the strokes over the actuator box
   (:mod:`placement.campaign.phases.interpolant`): on the design's settings for the grid
   interpolants, on every configuration of the set for the thin-plate spline;
3. **its error** — on a fresh scrambled Sobol' sample of the box
   (:meth:`~placement.campaign.study.types.CompensationOptions.check_points` points, seed
   ``SeedSequence([seed, 3])``, the design's seed being ``seed``; chained from the point
   nearest the model's own lengths and solved in chunks of :data:`CHECK_CHUNK`, each a
   warm-started chain, so the answers do not depend on n_jobs): at every point the
   configuration is solved (the direct problem, :class:`~placement.campaign.phases.workspace.Workspace`),
   and per u and load set the exact correction is computed beside the state of the
   interpolated strokes (:func:`vgtcore.correction.applied.apply_strokes`: the strokes as free
   elongations, its residual in the objective kind's terms). Reported per u: the worst and
   mean of ``β_interpolated − β_exact`` and of ``|e_interpolated − e_exact|``. A point that
   cannot be assembled (out of reach, a singular position) or has nothing to correct is
   skipped and counted.

Both steps are checkpointed per chunk (``compensation_<k>.npz``,
``compensation_check_<k>.npz``), so ``--resume`` ends with the same numbers.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from placement import parallel
from placement.campaign.phases.configurations import SOLVED, SolvedConfigurations
from placement.campaign.phases.interpolant import GRID_KINDS, StrokeInterpolant, resolve
from placement.campaign.phases.workspace import Unusable, Workspace
from placement.campaign.study.compensation import grid_levels, random_load_sets
from placement.campaign.study.designs import chain, unit_design
from placement.campaign.study.types import Study
from placement.errors import PlacementError
from placement.search import SearchResult
from vgtcore.correction.applied import apply_strokes
from vgtcore.correction.direct import correct
from vgtcore.errors import NothingToCorrect, SingularStructureError
from vgtcore.member_checks import member_checks
from vgtcore.statics import Statics

#: configurations per chunk of the table, check points per chunk of the check (fixed, so
#: that a run resumed with another n_jobs finds the same chunks and the same chains)
TABLE_CHUNK, CHECK_CHUNK = 8, 32
#: the seed stream of the check sample (refinement's check and probes use 1 and 2)
CHECK_STREAM = 3
#: the arrays of a table chunk per u (forces, strokes, link loads (n, L, u); β (n, L))
TABLE_ARRAYS = ("force", "stroke", "link_load", "beta")
#: the arrays of a check chunk per u (β (n, L); strokes (n, L, u))
CHECK_ARRAYS = ("beta_exact", "beta_interpolated", "stroke_exact", "stroke_interpolated")


@dataclass(eq=False)
class Compensation:
    """What the compensation phase computed (module docstring).

    ``best`` u → the best :class:`~placement.search.SearchResult`; ``loads`` the fixed load
    sets of the table, ``left_out`` {random load set: why}; per configuration (M) of the set
    its ``names``, ``sources`` (``"direct"``: a setting of the design; ``"refined"``: added by
    a refinement) and ``lengths`` (M, d) of the box's actuators (the design's setting, or
    the lengths found); ``table`` u → {``force``, ``stroke``, ``link_load`` (M, L, u),
    ``beta`` (M, L)}; ``interpolant`` the kind used (``requested``: the study's); ``check``
    the sample's ``lengths`` (n, d), ``usable`` (n,) and u → {``beta_exact``,
    ``beta_interpolated`` (n, L), ``stroke_exact``, ``stroke_interpolated`` (n, L, u)}, NaN
    where unusable."""

    study: Study
    best: dict
    loads: tuple[str, ...]
    left_out: dict
    names: tuple[str, ...]
    sources: tuple[str, ...]
    lengths: np.ndarray
    table: dict
    interpolant: str
    requested: str
    points: int
    check: dict = field(default_factory=dict)
    seconds: dict = field(default_factory=dict)

    def interpolant_rows(self) -> np.ndarray:
        """The configurations (indices) the interpolant is built on: the design's for a grid
        interpolant, every one for the thin-plate spline."""
        if self.interpolant in GRID_KINDS:
            return np.flatnonzero(np.array(self.sources) == "direct")
        return np.arange(len(self.names))


def compensate(study: Study, configs: SolvedConfigurations, results: list[SearchResult],
               ckpt, n_jobs, bar) -> Compensation:
    """The table, the interpolant and its check (module docstring)."""
    started = time.perf_counter()
    best = _best(results)
    fixed = [ls for ls in study.loads if ls.name not in random_load_sets(study.loads,
                                                                         study.model)]
    left_out = dict.fromkeys(random_load_sets(study.loads, study.model),
                             "random: its errors have zero mean, so its strokes are random too "
                             "(random_errors.csv gives their standard deviations)")
    names, sources, lengths = _settings(study, configs)
    design = [k for k, s in enumerate(sources) if s == "direct"]
    kind = resolve(study.compensation.interpolant, grid_levels(study.configurations) is not None,
                   lengths[design])
    comp = Compensation(study, best, tuple(ls.name for ls in fixed), left_out, names,
                        sources, lengths, {}, kind, study.compensation.interpolant,
                        study.compensation.check_points())
    comp.table = _table(study, configs, comp, fixed, ckpt, n_jobs, bar)
    comp.seconds["table"] = time.perf_counter() - started
    started = time.perf_counter()
    interpolants = {u: interpolant(comp, u) for u in sorted(best)}
    comp.check = _check(study, comp, fixed, interpolants, ckpt, n_jobs, bar)
    comp.seconds["check"] = time.perf_counter() - started
    return comp


def interpolant(comp: Compensation, u: int) -> StrokeInterpolant:
    """The interpolant of u's strokes, columns (load set, link) load set major; a
    :class:`~placement.errors.PlacementError` naming the study when the configurations
    assembled cannot carry it (too few, or all on a line for the thin-plate spline)."""
    rows = comp.interpolant_rows()
    e = comp.table[u]["stroke"][rows]
    box = comp.study.configurations.box
    try:
        return StrokeInterpolant(comp.interpolant, box.lower, box.upper, comp.lengths[rows],
                                 e.reshape(len(rows), -1))
    except (ValueError, np.linalg.LinAlgError) as exc:
        raise PlacementError(f"{comp.study.path}: compensation: the {comp.interpolant} "
                             f"interpolant cannot be built on the {len(rows)} configurations "
                             f"assembled ({' '.join(str(exc).split())})") from None


def _best(results: list[SearchResult]) -> dict:
    """u -> the best search result at u (the first in study order on ties)."""
    out = {}
    for r in results:
        if r.method != "reference" and (r.u not in out or r.objective < out[r.u].objective):
            out[r.u] = r
    return out


def _settings(study: Study, configs: SolvedConfigurations):
    """(names, sources, lengths (M, d)) of the solved configurations: a design setting's
    lengths as the design asked for them, a refined configuration's as found."""
    box, spec = study.configurations.box, study.configurations
    unit = study.model.units.length
    names, sources, lengths = [], [], []
    for j, row in configs.table.iterrows():
        if row["status"] != SOLVED:
            continue
        names.append(row["configuration"])
        if j < len(spec.settings) and row["source"] == "direct":
            setting = spec.settings[j]
            sources.append("direct")
        else:
            setting = {a: row[f"length_{a}_{unit}"] for a in box.actuators}
            sources.append("refined")
        lengths.append([float(setting[a]) for a in box.actuators])
    if tuple(names) != configs.names:
        raise AssertionError("the configurations table and its names disagree")
    return tuple(names), tuple(sources), np.array(lengths, dtype=float).reshape(-1, box.dim)


def _placements(comp: Compensation) -> list[tuple[int, tuple[str, ...]]]:
    return [(u, tuple(comp.best[u].links)) for u in sorted(comp.best)]


def _limits(study: Study):
    return study.limits.resolved if study.limits is not None else None


def _table(study: Study, configs: SolvedConfigurations, comp: Compensation, fixed, ckpt,
           n_jobs, bar) -> dict:
    """u -> the table's arrays over every configuration, from chunks of
    :data:`TABLE_CHUNK` (each saved when done; a saved one is read back)."""
    M, L = len(comp.names), len(fixed)
    placements = _placements(comp)
    chunks = [slice(s, min(s + TABLE_CHUNK, M)) for s in range(0, M, TABLE_CHUNK)]
    names = [f"compensation_{k:04d}" for k in range(len(chunks))]

    def expect(n):
        return {f"{a}_u{u}": ("f8", (n, L) if a == "beta" else (n, L, u))
                for u, _ in placements for a in TABLE_ARRAYS}
    saved = [ckpt.recall_npz(name, expect(s.stop - s.start)) for name, s in zip(names, chunks)]
    computed = parallel.parallel_imap(
        table_chunk, [(study.model, configs.coords[s], placements, fixed, study.objective,
                       _limits(study)) for s, d in zip(chunks, saved) if d is None],
        n_jobs=n_jobs)
    parts = []
    with bar(M, "compensation (table)") as progress:
        for s, name, d in zip(chunks, names, saved):
            if d is None:
                d = next(computed)
                ckpt.save_npz(name, **d)
            parts.append(d)
            progress.update(s.stop - s.start)
    return {u: {a: np.concatenate([p[f"{a}_u{u}"] for p in parts]) if parts else
                np.empty((0, L) if a == "beta" else (0, L, u)) for a in TABLE_ARRAYS}
            for u, _ in placements}


def table_chunk(model, coords, placements, loads, objective: str, limits) -> dict:
    """The table's arrays (``<array>_u<u>``) of a chunk of configurations (full-model
    coordinates (n, n_nodes, dim)): per configuration one factorization of K, per placement
    and load set :func:`vgtcore.correct` and :func:`vgtcore.member_checks`. A joblib task
    (one BLAS thread)."""
    n, L = len(coords), len(loads)
    out = {f"{a}_u{u}": np.empty((n, L) if a == "beta" else (n, L, u))
           for u, _ in placements for a in TABLE_ARRAYS}
    with parallel.one_blas_thread():
        for m, x in enumerate(coords):
            statics = Statics(model.with_coords(x))
            for u, links in placements:
                for l, ls in enumerate(loads):
                    res = correct(statics, dict(ls.cases), links, objective, limits=limits)
                    checks = member_checks(statics, dict(ls.cases), res)
                    out[f"force_u{u}"][m, l] = res.forces
                    out[f"stroke_u{u}"][m, l] = res.strokes
                    out[f"link_load_u{u}"][m, l] = checks.link_loads
                    out[f"beta_u{u}"][m, l] = res.beta
    return out


def check_lengths(study: Study, n: int) -> np.ndarray:
    """Lengths (n, d) of the check sample: a scrambled Sobol' sample of the box, seed
    ``SeedSequence([seed, CHECK_STREAM])``, chained from the point nearest the model's own
    lengths."""
    spec = study.configurations
    box = spec.box
    seed = np.random.SeedSequence([spec.seed if spec.seed is not None else study.seed,
                                   CHECK_STREAM])
    z = unit_design("sobol", n, box.dim, seed)
    own = study.solver_model.lengths[study.solver_model.rod_indices(box.actuators)]
    return box.lengths(z[chain(z, box.unit(np.clip(own, box.lower, box.upper)))])


def _check(study: Study, comp: Compensation, fixed, interpolants: dict, ckpt, n_jobs,
           bar) -> dict:
    """The check sample, the interpolated strokes there (every point at once), and the
    exact and interpolated β at every point, from chunks of :data:`CHECK_CHUNK`."""
    n, L = comp.points, len(fixed)
    lengths = check_lengths(study, n)
    placements = _placements(comp)
    strokes = {u: interpolants[u](lengths).reshape(n, L, u) for u, _ in placements}
    chunks = [slice(s, min(s + CHECK_CHUNK, n)) for s in range(0, n, CHECK_CHUNK)]
    names = [f"compensation_check_{k:04d}" for k in range(len(chunks))]

    def expect(m):
        return {"usable": ("bool", (m,)),
                **{f"{a}_u{u}": ("f8", (m, L) if a.startswith("beta") else (m, L, u))
                   for u, _ in placements for a in CHECK_ARRAYS}}
    saved = [ckpt.recall_npz(name, expect(s.stop - s.start)) for name, s in zip(names, chunks)]
    computed = parallel.parallel_imap(
        check_chunk, [(study, placements, fixed, lengths[s], {u: e[s] for u, e in
                                                               strokes.items()})
                      for s, d in zip(chunks, saved) if d is None], n_jobs=n_jobs)
    parts = []
    with bar(len(chunks), "compensation (check)") as progress:
        for name, d in zip(names, saved):
            if d is None:
                d = next(computed)
                ckpt.save_npz(name, **d)
            parts.append(d)
            progress.update()
    return {"lengths": lengths, "usable": np.concatenate([p["usable"] for p in parts]),
            **{u: {a: np.concatenate([p[f"{a}_u{u}"] for p in parts]) for a in CHECK_ARRAYS}
               for u, _ in placements}}


def check_chunk(study: Study, placements, loads, lengths, strokes: dict) -> dict:
    """At a chain of check points ``lengths`` (n, d), each solved from the last one reached
    (the first, and any after a failure, also from the model's own geometry): per placement
    and load set, β of the exact correction and of the interpolated ``strokes`` u → (n, L, u)
    applied, and the exact strokes; NaN where a point is unusable (``usable`` False). A
    joblib task (one BLAS thread)."""
    n, L = len(lengths), len(loads)
    out = {f"{a}_u{u}": np.full((n, L) if a.startswith("beta") else (n, L, u), np.nan)
           for u, _ in placements for a in CHECK_ARRAYS}
    usable = np.zeros(n, dtype=bool)
    limits = _limits(study)
    with parallel.one_blas_thread():
        ws = Workspace(study, study.candidates)
        here = None
        for k, q in enumerate(np.asarray(lengths, dtype=float)):
            try:
                xs, x, _, _ = ws.solve(q, here, retry=True)
                statics = Statics(study.model.with_coords(x))
                values = {}
                for u, links in placements:
                    for l, ls in enumerate(loads):
                        exact = correct(statics, dict(ls.cases), links, study.objective,
                                        limits=limits)
                        applied = apply_strokes(statics, dict(ls.cases), links,
                                                strokes[u][k, l], study.objective)
                        values[u, l] = exact.beta, applied.beta, exact.strokes
            except (Unusable, SingularStructureError, NothingToCorrect):
                continue
            here, usable[k] = xs, True
            for (u, l), (b_exact, b_interp, e_exact) in values.items():
                out[f"beta_exact_u{u}"][k, l] = b_exact
                out[f"beta_interpolated_u{u}"][k, l] = b_interp
                out[f"stroke_exact_u{u}"][k, l] = e_exact
                out[f"stroke_interpolated_u{u}"][k, l] = strokes[u][k, l]
    return {"usable": usable, **out}


def errors(comp: Compensation, u: int) -> dict:
    """u's measured error on the check sample: points, usable, skipped; the worst and mean
    of β_interpolated − β_exact over the usable points × load sets (and where the worst is),
    the worst β of each; the worst and mean of ``|e_interpolated − e_exact|`` over the usable
    points × load sets × links, and the worst relative to the largest exact stroke."""
    check = comp.check
    usable = check["usable"]
    out = {"points": int(usable.size), "usable": int(usable.sum()),
           "skipped": int((~usable).sum())}
    keys = ("beta_exact_max", "beta_interpolated_max", "beta_excess_max", "beta_excess_mean",
            "worst_at", "worst_load_set", "stroke_error_max", "stroke_error_mean",
            "stroke_error_relative")
    if not usable.any():
        return {**out, **dict.fromkeys(keys)}
    c = check[u]
    exact, interp = c["beta_exact"][usable], c["beta_interpolated"][usable]
    excess = interp - exact                                              # (n_ok, L)
    worst = np.unravel_index(int(np.argmax(excess)), excess.shape)
    de = np.abs(c["stroke_interpolated"][usable] - c["stroke_exact"][usable])
    scale = np.abs(c["stroke_exact"][usable]).max()
    box = comp.study.configurations.box
    return {**out, "beta_exact_max": float(exact.max()),
            "beta_interpolated_max": float(interp.max()),
            "beta_excess_max": float(excess.max()), "beta_excess_mean": float(excess.mean()),
            "worst_at": box.setting(check["lengths"][usable][worst[0]]),
            "worst_load_set": comp.loads[worst[1]],
            "stroke_error_max": float(de.max()), "stroke_error_mean": float(de.mean()),
            "stroke_error_relative": float(de.max() / scale) if scale > 0 else None}
