"""The placement campaign: a study file in, CSV tables, a summary and plots out.

:func:`run_campaign` runs the phases of a study (:mod:`placement.study`) in order, each
checkpointed in ``<out>/.checkpoint/`` (:mod:`placement.outputs`) so that ``--resume`` after
any interruption ends with the same results, value for value, as an uninterrupted run:

1. **configurations** — the model's geometry, node-coordinate files, or actuator settings
   solved by the direct problem (eqs 40-59), or precision-point targets solved by the inverse
   problem (eqs 60-79), in succession, each warm-started from the last; on the reduced model
   when the study has one, the full model then placed by rigid transforms
   (:mod:`vgtcore.reduced`);
2. **precompute** — per configuration, one factorization of K (eq 1) and the quadratic form
   (Φ, g, 2V) of the objective over the candidate rods (:mod:`placement.scenarios`), in
   parallel (joblib), saved in chunks;
3. **search** — every method for every u (:func:`placement.search.search`); the GA is driven
   generation by generation (:class:`placement.ga.GeneticSearch`) and its plain state
   (population, generators, history) saved every ``checkpoint_every`` generations;
4. **outputs** — ``summary.json``, ``placements.csv``, ``scenarios.csv``, ``history.csv``,
   ``links.csv`` (force and stroke of every link in every scenario, 10 significant digits),
   ``configurations.csv``,
   ``nodes.csv`` / ``rods.csv`` (what the geometry plots need) and the plots
   (:mod:`placement.report`); then the checkpoint is removed.

Random methods get the seed ``SeedSequence([seed, u])`` (``seed``: the method's own, else the
study's), so results depend on the seed only — not on ``n_jobs``, the backend, or on where a
run was interrupted.
"""

from __future__ import annotations

from contextlib import contextmanager
import math
import os
import platform
import sys
import time
from dataclasses import dataclass, replace
from importlib import metadata
from pathlib import Path

import numpy as np
import pandas as pd
from tqdm import tqdm

from vgtcore.model import DIRECTIONS
from vgtcore.position import solve_direct_sequence, solve_inverse_sequence
from vgtcore.reduced import ReducedPair
from vgtcore.statics import Statics

from . import parallel
from .ga import GAState, GeneticSearch, finish_starts, seed_sequence
from .objective import Objective
from .outputs import input_hashes, prepare_output, write_csv, write_json
from .lazy import LazyPhi
from .scenarios import ScenarioSet, build_scenarios, choose_storage
from .search import Problem, SearchResult, make_result, search
from .study import Study, load_study, read_coordinates

#: generations between two GA checkpoints (the study's ``ga.checkpoint_every`` overrides)
CHECKPOINT_EVERY = 5
#: configurations per precompute chunk (one checkpoint file each; fixed, so that a run
#: resumed with another n_jobs finds the same chunks)
CHUNK = 8
#: methods whose result depends on a seed
RANDOM_METHODS = ("ga", "random")
#: options of the study's method tables that the campaign consumes itself
CAMPAIGN_OPTIONS = ("seed", "checkpoint_every")


@dataclass(frozen=True, eq=False)
class SolvedConfigurations:
    """The solved configurations: ``names`` (M,), full-model ``coords`` (M, n, dim) and a
    ``table`` (one row per configuration: actuator lengths, targets, solver iterations)."""

    names: tuple[str, ...]
    coords: np.ndarray
    table: pd.DataFrame


@dataclass(frozen=True, eq=False)
class CampaignResult:
    """What a campaign produced: the study, its folder, the scenario set and every result."""

    study: Study
    output: Path
    scenarios: ScenarioSet
    results: tuple[SearchResult, ...]
    summary: dict
    seconds: float

    def describe(self) -> str:
        lines = [f"study {self.study.name}: {self.scenarios.describe()}; "
                 f"{self.seconds:.1f} s -> {self.output}"]
        for r in self.results:
            lines.append(f"  {r.method:<12} u = {r.u:<3} objective {r.objective:.6g}  "
                         f"({r.evaluations} evaluations, {r.seconds:.2f} s)  "
                         f"{' '.join(r.links)}")
        pp = self.summary.get("precision_points")
        if pp:
            lines.append(f"  precision points after correction: {pp['percent']:.2f} % of "
                         f"before ({pp['method']}, u = {pp['u']}, worst scenario)")
        return "\n".join(lines)


# ---------------------------------------------------------------------------------------
# the runner
# ---------------------------------------------------------------------------------------

def run_campaign(study, output=None, resume: bool = False, force: bool = False,
                 quiet: bool = False, n_jobs=None, backend=None,
                 scheduler=None) -> CampaignResult:
    """Run a study (a path or a :class:`~placement.study.Study`) end to end.

    ``output`` overrides the output folder; ``resume`` continues from the checkpoint;
    ``force`` overwrites an existing folder; ``quiet`` hides the progress bars (stderr);
    ``n_jobs`` / ``backend`` / ``scheduler`` override the study's parallel settings.
    """
    started = time.perf_counter()
    study = study if isinstance(study, Study) else load_study(study)
    out = study.output_folder(output)
    n_jobs = study.n_jobs if n_jobs is None else n_jobs
    backend = backend or study.backend
    base = study.path.parent
    hashes = {os.path.relpath(p, base): h for p, h in input_hashes(study.inputs).items()}
    # absolute: workers in another working folder (dask) save GA states into it too
    ckpt, resuming = prepare_output(out.absolute(), hashes, force=force, resume=resume)
    bar = _Progress(quiet)
    with parallel.backend(backend, scheduler):
        configs = _configurations(study, ckpt, bar)
        scenarios = _precompute(study, configs, ckpt, n_jobs, bar)
        results = _searches(study, scenarios, ckpt, n_jobs, bar)
    summary = write_outputs(study, out, configs, scenarios, results,
                            seconds=time.perf_counter() - started, resumed=resuming)
    from .report import draw_report
    draw_report(out)
    ckpt.clear()
    return CampaignResult(study, out, scenarios, tuple(results), summary,
                          time.perf_counter() - started)


class _Progress:
    """tqdm bars on stderr, none when quiet."""

    def __init__(self, quiet: bool):
        self.quiet = quiet

    def __call__(self, total: int, desc: str, leave: bool = True, initial: int = 0):
        return tqdm(total=total, desc=desc, leave=leave, initial=initial, disable=self.quiet,
                    file=sys.stderr, dynamic_ncols=True)


# -- phase 1: configurations ------------------------------------------------------------

def _configurations(study: Study, ckpt, bar) -> SolvedConfigurations:
    if ckpt.has("configurations", "npz"):
        data = ckpt.load_npz("configurations")
        table = pd.DataFrame(ckpt.load_json("configurations"))
        return SolvedConfigurations(tuple(table["configuration"]), data["coords"], table)
    spec, model = study.configurations, study.model
    solver = study.solver_model
    rows = []
    if spec.kind == "model":
        solved, rows = [model.coords], [{"source": "model"}]
    elif spec.kind == "files":
        solved = [read_coordinates(p, model) for p in spec.files]
        rows = [{"source": os.path.relpath(p, study.path.parent)} for p in spec.files]
    elif spec.kind in ("grid", "sequence"):
        seq = solve_direct_sequence(solver, list(spec.settings))
        solved = [s.x for s in seq.steps]
        rows = [{"source": "direct", "iterations": s.nit} for s in seq.steps]
    else:
        seq = solve_inverse_sequence(solver, list(spec.targets))
        solved = [s.x for s in seq.steps]
        rows = [{"source": "inverse", "iterations": s.nit,
                 **{f"target_{n}_{DIRECTIONS[d]}": x for n, v in target.items()
                    for d, x in enumerate(v)}}
                for s, target in zip(seq.steps, spec.targets)]
    placer = (ReducedPair(model, study.reduced)
              if study.reduced is not None and spec.kind in ("grid", "sequence", "trajectory")
              else None)
    coords = []
    actuators = model.rods_of_kind("actuator")
    with bar(len(solved), "configurations") as progress:
        for k, x in enumerate(solved):
            if placer is not None:
                placed = placer.place(x)
                x = placed.x
                rows[k]["rigid_fit_residual"] = placed.max_residual
            conf = model.with_coords(x)
            for i in actuators:
                rows[k][f"length_{model.rod_ids[i]}"] = float(conf.lengths[i])
            coords.append(conf.coords)
            progress.update()
    names = tuple(f"m{k + 1}" for k in range(len(coords)))
    table = pd.DataFrame([{"configuration": n, **r} for n, r in zip(names, rows)])
    coords = np.stack(coords)
    ckpt.save_npz("configurations", coords=coords)
    ckpt.save_json("configurations", _plain(table.to_dict(orient="list")))
    return SolvedConfigurations(names, coords, table)


# -- phase 2: precompute ----------------------------------------------------------------

def _chunk_forms(names: tuple, model, coords: np.ndarray, candidates: tuple, load_sets: tuple,
                 objective: str, storage: str) -> dict:
    """Phi (dense) or its diagonal (lazy), g, twoV of a chunk of configurations (node
    coordinates ``coords``), stacked; one task, so that the model is shipped once per chunk.
    Load sets are evaluated at each configuration's geometry (self-weight follows the
    actuator lengths)."""
    s = build_scenarios(model, {n: model.with_coords(x) for n, x in zip(names, coords)},
                        loads={ls.name: dict(ls.cases) for ls in load_sets},
                        objective=objective, candidates=list(candidates), n_jobs=1,
                        storage=storage, cache_bytes=0)
    return {"Phi": s.diagonal() if s.lazy else s.Phi, "g": s.g, "twoV": s.twoV}


def _precompute(study: Study, configs: SolvedConfigurations, ckpt, n_jobs, bar) -> ScenarioSet:
    """The scenario set: each chunk of :data:`CHUNK` configurations missing from the
    checkpoint is one task, all of them in one parallel call; a chunk is saved as soon as it
    and those before it are done."""
    model = study.model
    M = len(configs.names)
    candidates = tuple(model.rod_ids[i] for i in study.candidates)
    storage = choose_storage(study.storage, M, len(candidates), len(study.loads), study.path)
    chunks = [slice(start, min(start + CHUNK, M)) for start in range(0, M, CHUNK)]
    prefix = "precompute" if storage == "dense" else "precompute_lazy"   # auto may differ on resume
    names = [f"{prefix}_{k:04d}" for k in range(len(chunks))]
    todo = [not ckpt.has(name, "npz") for name in names]
    computed = parallel.parallel_imap(
        _chunk_forms, [(configs.names[c], model, configs.coords[c], candidates, study.loads,
                        study.objective, storage) for c, missing in zip(chunks, todo) if missing],
        n_jobs=n_jobs)
    parts = []
    with bar(M, "precompute") as progress:
        for c, name, missing in zip(chunks, names, todo):
            if missing:
                d = next(computed)
                ckpt.save_npz(name, **d)
            else:
                d = ckpt.load_npz(name)
            parts.append(d)
            progress.update(c.stop - c.start)
    rods = np.asarray(study.candidates, dtype=np.intp)
    Phi = np.concatenate([p["Phi"] for p in parts])
    if storage == "lazy":
        Phi = LazyPhi([model.with_coords(x) for x in configs.coords], rods, study.objective, Phi)
    return ScenarioSet(objective=study.objective, Phi=Phi,
                       g=np.concatenate([p["g"] for p in parts]),
                       twoV=np.concatenate([p["twoV"] for p in parts]),
                       configurations=configs.names, loads=tuple(l.name for l in study.loads),
                       candidates=candidates, rod_indices=rods,
                       components=tuple(model.component[i] for i in rods), source=model.source)


# -- phase 3: searches ------------------------------------------------------------------

def run_seed(study: Study, method: str, u: int):
    """The seed of a random method's run at u: ``SeedSequence([seed, u])``; None otherwise."""
    if method not in RANDOM_METHODS:
        return None
    return np.random.SeedSequence([study.options[method].get("seed", study.seed), u])


def _searches(study: Study, scenarios: ScenarioSet, ckpt, n_jobs, bar) -> list[SearchResult]:
    """Every method at every u (study order), then the reference placement if any."""
    results = []
    runs = [(m, u) for u in study.links for m in study.methods]
    with bar(len(runs), "search") as progress:
        for method, u in runs:
            problem = Problem(scenarios, u, study.aggregate, study.max_per_component)
            name = f"run_{method.replace('+', '_')}_u{u}"
            if ckpt.has(name):
                result = _load_result(problem, ckpt.load_json(name))
            else:
                seed = run_seed(study, method, u)
                options = {k: v for k, v in study.options[method].items()
                           if k not in CAMPAIGN_OPTIONS}
                if method == "ga":
                    every = study.options["ga"].get("checkpoint_every", CHECKPOINT_EVERY)
                    result = run_ga_checkpointed(problem, seed, options, ckpt, f"ga_u{u}",
                                                 every, bar, n_jobs)
                else:
                    result = search(problem, method, seed=seed, n_jobs=n_jobs, **options)
                ckpt.save_json(name, _result_record(result))
            results.append(result)
            progress.update()
    if study.reference is not None:
        problem = Problem(scenarios, len(study.reference), study.aggregate)
        results.append(_reference(problem, study.reference))
    return results


def _reference(problem: Problem, links) -> SearchResult:
    """The study's reference placement evaluated as it is (method "reference")."""
    started = time.perf_counter()
    objective = problem.objective()
    positions = problem.scenarios.positions(links)
    value = objective.value(positions)
    return make_result(problem, "reference", positions, objective, started,
                       [(1, value, value, objective.evaluations)])


def run_ga_checkpointed(problem: Problem, seed, options: dict, ckpt, name: str,
                        every: int = CHECKPOINT_EVERY, bar=None, n_jobs=1) -> SearchResult:
    """The ``"ga"`` method of :func:`placement.search.search`, resumable from checkpoints.

    Same algorithm and same result as :func:`placement.ga.run_ga` (``starts`` independent
    starts with seeds ``SeedSequence(seed).spawn(starts)``, the best one polished by
    exchange), but each start is driven one generation at a time and its
    :class:`~placement.ga.GAState` saved to ``<name>_s<k>.npz`` every ``every`` generations;
    a start found there continues from it. Per generation the history also records the worst
    scenario of the best placement so far. With one worker the starts run here in turn (a
    progress bar per generation); with more, in parallel (joblib), one bar step per start.
    """
    started = time.perf_counter()
    opts = dict(options)
    starts = int(opts.pop("starts", 1))
    polish = bool(opts.pop("polish", True))
    generations = GeneticSearch(problem, **opts).generations   # validates the options
    seq = seed_sequence(seed)
    tasks = [(problem, opts, child, ckpt, f"{name}_s{k}", every)
             for k, child in enumerate(seq.spawn(starts))]
    if parallel.effective_jobs(n_jobs, starts) > 1:
        with _optional(bar, starts, f"GA u={problem.u} (starts)") as progress:
            runs = parallel.parallel_map(_ga_start, tasks, n_jobs=n_jobs)
            progress.update(starts)
    else:
        with _optional(bar, starts * generations, f"GA u={problem.u}") as progress:
            runs = [_ga_start(*task, progress=progress) for task in tasks]
    histories = [s.history_frame().rename(columns={"generation": "iteration"})
                 .assign(worst_scenario=worst[:, 0].astype(int), worst_beta=worst[:, 1])
                 for s, worst in runs]
    return finish_starts(problem, [s for s, _ in runs], seq, started, polish, histories)


def _ga_start(problem: Problem, options: dict, seed, ckpt, file: str, every: int,
              progress=None) -> tuple[GAState, np.ndarray]:
    """One GA start to its end from its checkpoint (or from ``seed``); a joblib task.

    Returns the final state and (generations + 1, 2) rows (worst scenario, its β) of the
    best placement after each generation.
    """
    driver = GeneticSearch(problem, **options)              # own evaluation counters
    report = Objective(problem.scenarios, problem.aggregate)
    if ckpt.has(file, "npz"):
        data = ckpt.load_npz(file)
        state = GAState.from_arrays(data)
        worst = [tuple(w) for w in data["worst"].tolist()]
    else:
        state = driver.start(seed)
        worst = [_worst_row(report, state.best)]
    if progress is not None:
        progress.update(state.generation)
    while not state.done:
        state = driver.advance(state, 1)
        worst.append(_worst_row(report, state.best))
        if progress is not None:
            progress.update()
        if state.generation % every == 0 or state.done:
            ckpt.save_npz(file, **state.to_arrays(), worst=np.array(worst, dtype=float))
    if progress is not None:
        progress.update(driver.generations - state.generation)   # a start that stalled
    return state, np.array(worst, dtype=float)


class _NoBar:
    def update(self, n=1):
        pass


@contextmanager
def _optional(bar, total: int, desc: str):
    """A transient progress bar from ``bar`` (a :class:`_Progress`), or a do-nothing one."""
    if bar is None:
        yield _NoBar()
        return
    with bar(total, desc, leave=False) as progress:
        yield progress


def _worst_row(report: Objective, best) -> tuple[int, float]:
    """(flat index, β) of the worst scenario of a placement (not counted as a search cost)."""
    ev = report.evaluate(np.asarray(best, dtype=np.intp)[None, :], per_scenario=True)
    return int(ev.worst[0]), float(ev.beta[0].ravel()[ev.worst[0]])


def _result_record(r: SearchResult) -> dict:
    return _plain({"method": r.method, "u": r.u, "positions": r.positions.tolist(),
                   "evaluations": r.evaluations, "scenario_evaluations": r.scenario_evaluations,
                   "seconds": r.seconds, "history": r.history.to_dict(orient="list"),
                   "history_columns": list(r.history.columns), "info": r.info,
                   "message": r.message, "success": r.success})


def _load_result(problem: Problem, d: dict) -> SearchResult:
    """A finished run from its checkpoint record (per-scenario values recomputed)."""
    objective = problem.objective()
    objective.evaluations = d["evaluations"]
    objective.scenario_evaluations = d["scenario_evaluations"]
    history = pd.DataFrame(d["history"], columns=d["history_columns"])
    for col in history.columns:                 # NaN was stored as null
        if history[col].dtype == object:
            history[col] = pd.to_numeric(history[col])
    r = make_result(problem, d["method"], d["positions"], objective, time.perf_counter(),
                    history, info=d["info"], message=d["message"])
    return replace(r, seconds=d["seconds"], success=d["success"])


# ---------------------------------------------------------------------------------------
# outputs
# ---------------------------------------------------------------------------------------

def write_outputs(study: Study, out: Path, configs: SolvedConfigurations, scenarios: ScenarioSet,
                  results: list[SearchResult], seconds: float, resumed: bool = False) -> dict:
    """Write every CSV file and ``summary.json``; return the summary."""
    model = study.model
    labels = scenarios.labels
    featured = _featured(results, study)
    seeds = {(r.method, r.u): run_seed(study, r.method, r.u) for r in results}

    rows = []
    for r in results:
        worst = labels.index(r.worst)
        seed = seeds[(r.method, r.u)]
        rows.append({
            "method": r.method, "u": r.u, "links": " ".join(r.links),
            "objective": r.objective, "objective_kind": study.objective,
            "aggregate": study.aggregate, "worst_scenario": worst + 1,
            "worst_configuration": r.worst[0], "worst_load_set": r.worst[1],
            "worst_beta": float(r.per_scenario["beta"].iloc[worst]),
            "evaluations": r.evaluations, "scenario_evaluations": r.scenario_evaluations,
            "seconds": r.seconds,
            "seed": "" if seed is None else int(seed.entropy[0]),
            "featured": r is featured})
    write_csv(out / "placements.csv", pd.DataFrame(rows))

    scen = []
    for r in results:
        for k, ((m, l), beta) in enumerate(zip(labels, r.per_scenario["beta"])):
            scen.append({"method": r.method, "u": r.u, "scenario": k + 1, "configuration": m,
                         "load_set": l, "beta": float(beta)})
    write_csv(out / "scenarios.csv", pd.DataFrame(scen))
    write_csv(out / "history.csv", _history(results, labels))
    write_csv(out / "links.csv", _links(study, configs, scenarios, results), digits=10)
    write_csv(out / "configurations.csv", configs.table)
    factored = {}
    nodes, rods = _shape(study, configs, scenarios, featured, factored)
    write_csv(out / "nodes.csv", nodes)
    write_csv(out / "rods.csv", rods)
    points = {}
    if model.precision_points:
        points = {id(r): point_displacements(model, *_corrected(study, configs, scenarios, r,
                                                                 factored)[1:])
                  for r in results}

    summary = {
        "study": study.name, "description": study.description,
        "seed": study.seed, "versions": _versions(),
        "model": os.path.relpath(model.source, study.path.parent),
        "objective": study.objective, "aggregate": study.aggregate,
        "configurations": len(configs.names), "load_sets": list(scenarios.loads),
        "scenarios": scenarios.n_scenarios, "candidates": scenarios.n_candidates,
        "results": [_plain({
            "method": r.method, "u": r.u, "links": list(r.links), "objective": r.objective,
            "evaluations": r.evaluations, "seconds": r.seconds,
            "worst": {"configuration": r.worst[0], "load_set": r.worst[1]},
            "beta_per_scenario": [float(b) for b in r.per_scenario["beta"]],
            **({"precision_points": points[id(r)]} if points else {}),
            "info": r.info}) for r in results],
        "best": _best_per_u(results),
        "featured": {"method": featured.method, "u": featured.u,
                     "links": list(featured.links), "objective": featured.objective,
                     "worst": {"configuration": featured.worst[0],
                               "load_set": featured.worst[1]}},
        "compute_seconds": seconds, "resumed": resumed,
    }
    if points:
        summary["precision_points"] = {
            "method": featured.method, "u": featured.u, "links": list(featured.links),
            "configuration": featured.worst[0], "load_set": featured.worst[1],
            **points[id(featured)]}
    write_json(out / "summary.json", summary)
    return summary


def _featured(results: list[SearchResult], study: Study) -> SearchResult:
    """The placement the geometry plots show: the best search result at the largest u."""
    last = max(study.links)
    pool = [r for r in results if r.u == last and r.method != "reference"]
    return min(pool, key=lambda r: r.objective)        # first in study order on ties


def _best_per_u(results: list[SearchResult]) -> list[dict]:
    out = []
    for u in sorted({r.u for r in results}):
        pool = [r for r in results if r.u == u and r.method != "reference"]
        best = min(pool, key=lambda r: r.objective)
        out.append({"u": u, "method": best.method, "objective": best.objective,
                    "links": list(best.links),
                    "by_method": {r.method: r.objective for r in results if r.u == u}})
    return out


def _history(results: list[SearchResult], labels) -> pd.DataFrame:
    frames = []
    for r in results:
        h = r.history.copy()
        if h.empty:
            continue
        h = h.rename(columns={"iteration": "generation"})
        if "start" not in h.columns:
            h.insert(0, "start", 0)
        if "worst_scenario" in h.columns:
            k = h["worst_scenario"].astype(int).to_numpy()
            h["worst_configuration"] = [labels[i][0] for i in k]
            h["worst_load_set"] = [labels[i][1] for i in k]
            h["worst_scenario"] = k + 1
        h.insert(0, "u", r.u)
        h.insert(0, "method", r.method)
        frames.append(h)
    base = ["method", "u", "start", "generation", "evaluations", "best", "mean",
            "worst_scenario", "worst_configuration", "worst_load_set", "worst_beta"]
    frame = pd.concat(frames, ignore_index=True) if frames else pd.DataFrame(columns=base)
    extra = [c for c in frame.columns if c not in base]
    return frame.reindex(columns=base + extra)


def _links(study: Study, configs: SolvedConfigurations, scenarios: ScenarioSet,
           results: list[SearchResult]) -> pd.DataFrame:
    """Force (N) and stroke (m) of every link of every best placement in every scenario.

    f = −Φ_SS⁺ g_S (eq 25, fast form) and stroke e = f / (EA/L) at that configuration.
    Rows: per result, scenario-major (configuration, then load set), then link.
    """
    model = study.model
    M, L = scenarios.n_configurations, scenarios.n_loads
    k = np.stack([model.with_coords(x).axial_stiffness[scenarios.rod_indices]
                  for x in configs.coords])                                   # (M, c)
    scenario_of = np.arange(M * L) + 1
    frames = []
    for r in results:
        u = r.u
        f = np.stack([scenarios.forces(m, r.positions) for m in range(M)])       # (M, L, u)
        e = f / k[:, None, r.positions]
        frames.append(pd.DataFrame({
            "method": r.method, "u": u, "scenario": np.repeat(scenario_of, u),
            "configuration": np.repeat(scenarios.configurations, L * u),
            "load_set": np.tile(np.repeat(scenarios.loads, u), M),
            "link": np.tile([scenarios.candidates[p] for p in r.positions], M * L),
            "force": f.ravel(), "stroke": e.ravel()}))
    return pd.concat(frames, ignore_index=True)


def _corrected(study: Study, configs: SolvedConfigurations, scenarios: ScenarioSet,
               result: SearchResult, factored: dict):
    """(configuration model, δ, δ*) of ``result`` at its worst scenario, (n_nodes, dim) each.

    δ = K⁻¹ F (eq 1) and δ* = δ + K⁻¹ H_S f with the link forces f of the fast form (eq 21).
    ``factored`` maps configuration index → (model, Statics): K is factorized once per
    configuration however many results have their worst scenario there.
    """
    model = study.model
    m = scenarios.configurations.index(result.worst[0])
    l = scenarios.loads.index(result.worst[1])
    if m not in factored:
        conf = model.with_coords(configs.coords[m])
        factored[m] = (conf, Statics(conf))
    conf, statics = factored[m]
    delta = statics.solve(study.loads[l].vector(conf))
    f = scenarios.forces(m, result.positions)[l]
    S = scenarios.rod_indices[result.positions]
    after = delta + statics.solve(statics.H[:, S] @ f)
    shape = (model.n_nodes, model.dim)
    return conf, delta.reshape(shape), after.reshape(shape)


def _shape(study: Study, configs: SolvedConfigurations, scenarios: ScenarioSet, featured,
           factored: dict):
    """nodes.csv and rods.csv: the featured placement at its worst scenario."""
    model = study.model
    conf, d0, d1 = _corrected(study, configs, scenarios, featured, factored)
    axes = DIRECTIONS[:model.dim]
    precision = np.zeros(model.n_nodes, dtype=bool)
    precision[[p.node for p in model.precision_points]] = True
    nodes = pd.DataFrame({"node": model.node_ids,
                          **{a: conf.coords[:, k] for k, a in enumerate(axes)},
                          **{f"u{a}_before": d0[:, k] for k, a in enumerate(axes)},
                          **{f"u{a}_after": d1[:, k] for k, a in enumerate(axes)},
                          "supported": ["".join(a for k, a in enumerate(axes) if fx[k])
                                        for fx in model.fixed],
                          "precision": precision})
    candidate = np.zeros(model.n_rods, dtype=bool)
    candidate[scenarios.rod_indices] = True
    chosen = np.zeros(model.n_rods, dtype=bool)
    chosen[scenarios.rod_indices[featured.positions]] = True
    rods = pd.DataFrame({"rod": model.rod_ids,
                         "node_a": [model.node_ids[a] for a in model.rod_nodes[:, 0]],
                         "node_b": [model.node_ids[b] for b in model.rod_nodes[:, 1]],
                         "kind": model.kind, "component": model.component,
                         "candidate": candidate, "chosen": chosen})
    return nodes, rods


def point_displacements(model, d0: np.ndarray, d1: np.ndarray) -> dict:
    """|δ*| / |δ| at the precision points (their corrected DOFs): per point, and together
    as ``percent`` = 100 √(Σ ξ |δ*|² / Σ ξ |δ|²) (= 100 √β_m for the points objective)."""
    per, b2, a2 = {}, 0.0, 0.0
    for p in model.precision_points:
        dofs = list(p.dofs)
        b = float(np.linalg.norm(d0[p.node, dofs]))
        a = float(np.linalg.norm(d1[p.node, dofs]))
        per[model.node_ids[p.node]] = {"before_m": b, "after_m": a,
                                       "percent": 100 * a / b if b > 0 else 0.0}
        b2, a2 = b2 + p.weight * b * b, a2 + p.weight * a * a
    return {"percent": 100 * math.sqrt(a2 / b2) if b2 > 0 else 0.0, "points": per}


def _versions() -> dict:
    out = {"python": platform.python_version()}
    for pkg in ("vgt", "numpy", "scipy", "pandas", "pygad", "joblib", "matplotlib"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = None
    return out


def _plain(obj):
    """Numpy scalars and arrays as plain Python values (JSON-ready), recursively."""
    if isinstance(obj, dict):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _plain(obj.tolist())
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj

