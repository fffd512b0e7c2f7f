"""Reading a study file: every key checked, every name resolved against the model.

:func:`load_study` reads, validates and resolves a study (:mod:`placement.campaign.study`)
against its model files; every fault raises :class:`~placement.errors.StudyError` with one
line ``<file>: <key path>: <what is wrong>``, e.g.
``studies/x.toml: ga.population: expected an integer, got "40"``. The method tables are
checked against each method's options dataclass (:mod:`placement.search.options`), the
same schema that ``placement.search.search`` checks its keyword options against.
"""

from __future__ import annotations

import copy
import math
import tomllib
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd

from vgtcore.correction import OBJECTIVES
from vgtcore.export import EXPORT_FORMATS
from vgtcore.model import Model, load_model
from vgtcore.validation import Checker, read_text, show
from vgtcore.limits import Limits
from vgtcore.reduced import ReducedPair

from placement.errors import StudyError

from placement.campaign.coordinates import read_configurations, read_table
from placement.campaign.designs import (DESIGNS, ActuatorBox, box_settings, snake,
                                        trajectory_points)
from placement.campaign.study import Configurations, RefineOptions, Study
from placement.campaign.study_limits import KEYS as ACTUATOR_KEYS, read_actuator_keys
from placement.campaign.study_loads import read_loads, read_monte_carlo
from placement.parallel import BACKENDS
from placement.search.failures import ROBUSTNESS
from placement.search.objective import AGGREGATES
from placement.search.options import parse_options
from placement.search.resources import RESOURCE_KEYS, ResourceLimits, check_count, check_demand
from placement.search.registry import METHODS, method_options
from placement.search.scenarios import STORAGES, choose_storage

from vgtcore.model import ROD_KINDS

#: keys of a method's table that the campaign consumes itself (the rest are its options)
CAMPAIGN_KEYS = {"checkpoint_every": 1, "seed": 0}

#: the top-level keys of a study file (``$schema``: where an editor finds the JSON Schema)
TOP_KEYS = {"$schema", "name", "description", "model", "reduced", "links", "objective",
            "aggregate", "methods", "seed", "n_jobs", "backend", "storage", "output",
            "candidates", "configurations", "loads", "reference", "max_per_component",
            "export", "robust", "monte_carlo", "refine", "resources", *ACTUATOR_KEYS,
            *METHODS}
#: the ways to give configurations (exactly one in a [configurations] table)
CONFIG_KINDS = ("files", "grid", "sequence", "trajectory", "sampling")
#: the other keys of a [configurations] table (``n``, ``seed``, ``box``: sampling only)
CONFIG_KEYS = ("n", "seed", "box", "unreachable")
#: what ``configurations.unreachable`` may say about settings that cannot be assembled
UNREACHABLE = ("error", "skip")
#: method options for which a study writes 0 to mean "none" (``stall = 0``: never stop)
ZERO_IS_NONE = ("stall",)
#: how a study raises a limit (:mod:`placement.search.resources`)
STUDY_HINT = "resources.{key} in the study file"




def load_study(path) -> Study:
    """Read, validate and resolve a study file (its models are loaded and checked against)."""
    path = Path(path)
    text = read_text(path, "study file", StudyError)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise StudyError(f"{path}: not valid TOML: {exc}") from None
    except RecursionError:
        raise StudyError(f"{path}: values nested too deeply to read") from None
    return study_from_dict(data, path)


def study_from_dict(data: dict, path, models: dict | None = None,
                    in_memory: bool | None = None) -> Study:
    """Validate the parsed contents of study file ``path`` (paths relative to its folder).

    ``models`` may give the model and the reduced model as objects (``{"model": Model,
    "reduced": Model}``) instead of the files named by the ``model`` / ``reduced`` keys.
    The study is ``in_memory`` — hashed and copied from its serialized form, not from the file
    ``path`` (:mod:`placement.campaign.study_builder`) — when ``models`` is given or ``path``
    is no file, unless ``in_memory`` says otherwise.
    """
    v = Checker(Path(path), StudyError)
    v.table(data, "")
    v.keys(data, TOP_KEYS, "")
    if in_memory is None:
        in_memory = models is not None or not v.source.is_file()
    models = dict(models or {})
    base = v.source.parent
    name = v.string(data.get("name", v.source.stem), "name")
    if not name or any(c in name for c in "/\\") or name in (".", ".."):
        v.fail("name", f"must be a non-empty file name, got {show(name)}")
    inputs = [] if in_memory else [v.source]
    model = _model(v, data, "model", models, base, inputs)
    reduced = _model(v, data, "reduced", models, base, inputs)
    if reduced is not None:
        v.relay("reduced", ReducedPair, model, reduced)   # a full model and its reduced one

    candidates = _candidates(v, data.get("candidates", {"kinds": ["rod"]}), model)
    links = _links(v, data.get("links", 1), candidates.size)
    objective = _objective(v, data.get("objective", "energy"), model)
    aggregate = v.choice(data.get("aggregate", "max"), "aggregate", AGGREGATES)
    robust = v.choice(data.get("robust", "none"), "robust", ROBUSTNESS)
    methods, options = _methods(v, data)
    seed = v.integer(data.get("seed", 0), "seed", lower=0)
    n_jobs = v.integer(data.get("n_jobs", 1), "n_jobs")
    if n_jobs == 0 or n_jobs < -1:
        v.fail("n_jobs", f"expected a positive integer or -1 (all cores), got {n_jobs}")
    backend = v.choice(data.get("backend", "loky"), "backend", BACKENDS)
    storage = v.choice(data.get("storage", "auto"), "storage", STORAGES)
    if storage == "lazy" and "bnb" in methods:
        v.fail("storage", "\"lazy\" cannot run bnb, which factors the whole Φ: use \"auto\" "
                          "or \"dense\", or drop bnb from methods")
    output = None
    if "output" in data:
        output = base / v.string(data["output"], "output")

    reference = _reference(v, data.get("reference"), model, candidates)
    quota = _quota(v, data.get("max_per_component"), model)
    resources = _resource_limits(v, data.get("resources", {}))
    configs, files = _configurations(v, data.get("configurations"), model, reduced, base, seed,
                                     resources)
    inputs += files
    loads, model = read_loads(v, data.get("loads"), model)
    monte_carlo = read_monte_carlo(v, data.get("monte_carlo"))
    export = _export(v, data.get("export", []))
    refine = _refine(v, data.get("refine"), aggregate, configs)
    _check_demands(v, methods, options, links, candidates.size, configs.count, len(loads),
                   storage, resources)
    actuators = read_actuator_keys(v, data, model)
    _check_combination(v, actuators, robust, loads, model, refine, candidates)
    return Study(name=name, path=v.source, description=v.string(data.get("description", ""),
                 "description"), model=model, reduced=reduced, links=links,
                 objective=objective, aggregate=aggregate, methods=tuple(methods),
                 options=options, seed=seed, n_jobs=n_jobs, backend=backend, storage=storage,
                 output=output,
                 candidates=candidates, configurations=configs, loads=loads,
                 reference=reference, max_per_component=quota, robust=robust, resources=resources,
                 monte_carlo=monte_carlo, inputs=tuple(dict.fromkeys(inputs)), export=export,
                 document=copy.deepcopy(data), in_memory=in_memory, refine=refine, **actuators)


def _check_combination(v, actuators: dict, robust: str, loads, model, refine,
                       candidates) -> None:
    """Refuse what is not supported together (yet): force/stroke limits with ``robust``,
    with random load sets or with ``refine``, and the residual measure with ``robust`` or
    ``refine``."""
    limited = Limits.of(model, **(actuators["limits"] or {})).limited(candidates)
    if limited and robust != "none":
        v.fail("limits", f"force/stroke limits cannot be combined with robust = {robust!r} "
               f"yet; drop one of them")
    if limited and any(model.load_case(c).random for s in loads for c in s.cases):
        v.fail("limits", "force/stroke limits cannot be combined with random load sets yet; "
               "drop one of them")
    if limited and refine is not None:
        v.fail("limits", "force/stroke limits cannot be combined with refine yet (refinement "
               "maximizes the unbounded beta); drop one of them")
    if actuators["measure"] != "ratio" and robust != "none":
        v.fail("measure", f"measure = {actuators['measure']!r} cannot be combined with "
               f"robust = {robust!r} yet (use the ratio measure)")
    if actuators["measure"] != "ratio" and refine is not None:
        v.fail("measure", f"measure = {actuators['measure']!r} cannot be combined with "
               f"refine yet (refinement maximizes beta: use the ratio measure)")


def _objective(v, objective, model) -> str:
    """The objective, checked against what the model holds."""
    objective = v.choice(objective, "objective", OBJECTIVES)
    if objective == "points" and not model.precision_points:
        v.fail("objective", f"\"points\" needs precision points, and {model.source} has none")
    if objective == "component" and not model.components:
        v.fail("objective", f"\"component\" needs rods with a component, and {model.source} "
               f"has none")
    return objective


def _model(v, data: dict, key: str, models: dict, base: Path, inputs: list):
    """The model (``key`` "model") or reduced model ("reduced"): the object in ``models``,
    else the file the key names (added to ``inputs``); None for an absent reduced model."""
    if key in models and models[key] is not None:
        model = models[key]
        if not isinstance(model, Model):
            v.fail(key, f"expected a vgtcore Model, got {type(model).__name__}")
        if key in data:
            v.string(data[key], key)
        return model
    if key == "reduced" and key not in data:
        return None
    path = v.path(data.get(key), key, base)
    inputs.append(path)
    return v.relay(key, load_model, path)


def _export(v, spec) -> tuple[str, ...]:
    """The forms in which the best placements are exported (``export = ["vtk"]``)."""
    items = v.list(spec, "export")
    for k, form in enumerate(items):
        v.choice(form, f"export[{k}]", EXPORT_FORMATS)
    if len(set(items)) != len(items):
        v.fail("export", "a form is named twice")
    return tuple(items)


def with_refinement(study: Study) -> Study:
    """``study`` with refinement on (``vgt place --refine``): its own ``refine`` table, or
    the defaults; refused like a ``refine`` key the study cannot have."""
    if study.refine is not None:
        return study
    v = Checker(study.path, StudyError)
    return replace(study, refine=_refine(v, {}, study.aggregate, study.configurations,
                                         "--refine"))


def _refine(v, spec, aggregate: str, configs: Configurations,
            where: str = "refine") -> RefineOptions | None:
    """The ``refine`` table: for the worst case (``aggregate = "max"``) over the actuator box
    of a grid or a sampling design."""
    if spec is None:
        return None
    table = v.table(spec, where)
    if aggregate != "max":
        v.fail(where, f"refinement looks for the worst configuration: it needs aggregate = "
                      f"\"max\", not {show(aggregate)}")
    if configs.box is None or configs.box.dim == 0:
        v.fail(where, "refinement searches the actuator box of the configurations: give a "
                      "grid or a sampling design over at least one actuator")
    return parse_options(RefineOptions, table, f"{v.source}: refine", StudyError)
def _resource_limits(v, spec) -> ResourceLimits:
    """The ``[resources]`` table: each a positive integer (``memory`` in bytes, a number)."""
    v.table(spec, "resources")
    v.keys(spec, set(RESOURCE_KEYS), "resources")
    values = {}
    for key, value in spec.items():
        if key == "memory":
            values[key] = int(v.number(value, "resources.memory", lower=1))
        else:
            values[key] = v.integer(value, f"resources.{key}", lower=1)
    return ResourceLimits(**values)


def _check_demands(v, methods, options: dict, links, n_candidates: int, M: int, L: int,
                   storage: str, limits: ResourceLimits) -> None:
    """Every run of the study and its scenario set against the limits and the free memory,
    before any work (a :class:`LimitError` or :class:`PlacementError` naming the file)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")               # the lazy note comes at precompute
        choose_storage(storage, M, n_candidates, L, v.source)
    for m in methods:
        opts = method_options(m, {k: x for k, x in options[m].items()
                                  if k not in CAMPAIGN_KEYS}, f"{v.source}: {m}", StudyError)
        for u in links:
            demand = v.relay(m, METHODS[m].demand, opts, u, n_candidates, M, L)
            check_demand(m, demand, M * L, limits, STUDY_HINT, str(v.source))


def _methods(v, data: dict) -> tuple[list[str], dict[str, dict]]:
    """The methods a study runs and every method's table (checked)."""
    methods = v.list(data.get("methods", ["ga"]), "methods")
    if not methods:
        v.fail("methods", "give at least one method")
    for k, m in enumerate(methods):
        v.choice(m, f"methods[{k}]", METHODS)
    if len(set(methods)) != len(methods):
        v.fail("methods", "a method is named twice")
    options = {}
    for m in METHODS:
        table = v.table(data.get(m, {}), m)
        if table and m not in methods:
            v.fail(m, "settings of a method that `methods` does not run")
        options[m] = _method_options(v, m, table)
    return methods, options


def _candidates(v, spec, model) -> np.ndarray:
    where = "candidates"
    if spec == "all":
        return np.arange(model.n_rods, dtype=np.intp)
    if isinstance(spec, list):
        ids = _rod_names(v, spec, where, model)
        if len(set(ids)) != len(ids):
            v.fail(where, "a rod is named twice")
        if not ids:
            v.fail(where, "give at least one candidate rod")
        return model.rod_selection(ids)
    if not isinstance(spec, dict):
        v.fail(where, f"expected \"all\", a list of rod ids or a table, got {show(spec)}")
    v.keys(spec, {"kinds", "components", "exclude"}, where)
    kinds = v.list(spec.get("kinds", ["rod"]), f"{where}.kinds")
    for k, kind in enumerate(kinds):
        v.choice(kind, f"{where}.kinds[{k}]", ROD_KINDS)
    comps = spec.get("components")
    if comps is not None:
        comps = v.list(comps, f"{where}.components")
        for k, c in enumerate(comps):
            if v.string(c, f"{where}.components[{k}]") not in model.components:
                v.fail(f"{where}.components[{k}]", f"unknown component {show(c)} in "
                       f"{model.source}")
    exclude = _rod_names(v, v.list(spec.get("exclude", []), f"{where}.exclude"),
                         f"{where}.exclude", model)
    excluded = set(model.rod_selection(dict.fromkeys(exclude)).tolist())
    keep = [i for i in range(model.n_rods)
            if model.kind[i] in kinds and i not in excluded
            and (comps is None or model.component[i] in comps)]
    if not keep:
        v.fail(where, f"selects no rod of {model.source}")
    return np.array(keep, dtype=np.intp)


def _rod_names(v, names: list, where: str, model) -> list[str]:
    """A list of rod ids and group names of the model (each checked)."""
    for k, r in enumerate(names):
        r = v.string(r, f"{where}[{k}]")
        if r not in model.rod_ids and r not in model.groups:
            v.fail(f"{where}[{k}]", f"unknown rod {show(r)} in {model.source}")
    return list(names)


def _links(v, spec, n_candidates: int) -> tuple[int, ...]:
    if isinstance(spec, list):
        if len(spec) != 2:
            v.fail("links", f"expected an integer u or [first, last], got {show(spec)}")
        first = v.integer(spec[0], "links[0]", lower=1)
        last = v.integer(spec[1], "links[1]", lower=1)
        if last < first:
            v.fail("links", f"[first, last] with last < first: {show(spec)}")
    else:
        first = last = v.integer(spec, "links", lower=1)
    if last > n_candidates:
        v.fail("links", f"u = {last} is more than the {n_candidates} candidate rods")
    return tuple(range(first, last + 1))


def _method_options(v, method: str, table: dict) -> dict:
    """The table of ``method``: its options (checked against the method's Options
    dataclass) and the campaign's ``checkpoint_every`` and, for a seeded method, ``seed``."""
    cls = METHODS[method]
    campaign = {k: lower for k, lower in CAMPAIGN_KEYS.items() if k != "seed" or cls.uses_seed}
    v.keys(table, set(cls.Options.__dataclass_fields__) | set(campaign), method)
    out = {k: v.integer(table[k], f"{method}.{k}", lower=lower)
           for k, lower in campaign.items() if k in table}
    options = {k: x for k, x in table.items() if k not in campaign}
    for key in ZERO_IS_NONE:                    # stall = 0: never stop for lack of improvement
        if options.get(key) == 0:
            options[key] = None
    parse_options(cls.Options, options, f"{v.source}: {method}", StudyError)
    return {**out, **options}


def _reference(v, spec, model, candidates) -> tuple[str, ...] | None:
    if spec is None:
        return None
    ids = _rod_names(v, v.list(spec, "reference"), "reference", model)
    if not ids:
        v.fail("reference", "give at least one rod id")
    if len(set(ids)) != len(ids):
        v.fail("reference", "a rod is named twice")
    rods = model.rod_selection(ids)
    for i in rods:
        if i not in candidates:
            v.fail("reference", f"rod {show(model.rod_ids[i])} is not a candidate")
    return tuple(model.rod_ids[i] for i in rods)


def _quota(v, spec, model):
    if spec is None:
        return None
    if isinstance(spec, dict):
        for c, k in spec.items():
            if c not in model.components:
                v.fail(f"max_per_component.{c}", f"unknown component {show(c)} in "
                       f"{model.source}")
            v.integer(k, f"max_per_component.{c}", lower=0)
        return dict(spec)
    return v.integer(spec, "max_per_component", lower=0)


def _configurations(v, spec, model, reduced, base,
                    seed: int, limits: ResourceLimits) -> tuple[Configurations, list[Path]]:
    if spec is None:
        return Configurations("model"), []
    where = "configurations"
    v.table(spec, where)
    v.keys(spec, set(CONFIG_KINDS) | set(CONFIG_KEYS), where)
    given = [k for k in CONFIG_KINDS if k in spec]
    if len(given) != 1:
        v.fail(where, f"give exactly one of {', '.join(CONFIG_KINDS)}"
               + (f" (got {', '.join(given)})" if given else ""))
    kind = given[0]
    for key in ("n", "seed", "box"):
        if key in spec and kind != "sampling":
            v.fail(f"{where}.{key}", f"only with sampling (here: {kind})")
    if "unreachable" in spec and kind == "files":
        v.fail(f"{where}.unreachable", "coordinate files are used as they are: nothing is "
                                       "solved that could be out of reach")
    unreachable = v.choice(spec.get("unreachable", "error"), f"{where}.unreachable",
                           UNREACHABLE)
    solver = reduced if reduced is not None else model
    if kind == "files":
        items = v.list(spec["files"], f"{where}.files")
        if not items:
            v.fail(f"{where}.files", "give at least one node-coordinate file")
        _check_count(v, len(items), "node-coordinate files", limits)
        paths = [v.path(p, f"{where}.files[{k}]", base) for k, p in enumerate(items)]
        coords, sources = [], []
        for k, (p, item) in enumerate(zip(paths, items)):
            found = read_configurations(p, model, f"{where}.files[{k}]", v)
            coords += [x for _, x in found]
            sources += [item if len(found) == 1 else f"{item}:{n}" for n, _ in found]
        return Configurations("files", files=tuple(paths), coordinates=tuple(coords),
                              sources=tuple(sources)), paths
    if kind == "grid":
        settings, box = _grid(v, spec["grid"], solver, limits)
        return Configurations("grid", settings=settings, box=box,
                              unreachable=unreachable), []
    if kind == "sampling":
        return replace(_sampling(v, spec, solver, seed, limits), unreachable=unreachable), []
    if kind == "sequence":
        items = v.list(spec["sequence"], f"{where}.sequence")
        if not items:
            v.fail(f"{where}.sequence", "give at least one setting")
        _check_count(v, len(items), "settings in the sequence", limits)
        settings = tuple(_setting(v, s, solver, f"{where}.sequence[{k}]")
                         for k, s in enumerate(items))
        return Configurations("sequence", settings=settings, unreachable=unreachable), []
    configs, files = _trajectory(v, spec["trajectory"], solver, base, seed, limits)
    return replace(configs, unreachable=unreachable), files


def _sampling(v, spec, model, seed: int, limits: ResourceLimits) -> Configurations:
    """``sampling = "grid" | "sobol" | "lhs"`` with ``n`` (and ``seed``) over the actuators'
    stroke box, or over ``box = { a1 = [lo, hi], ... }`` where given
    (:mod:`placement.campaign.designs`)."""
    where = "configurations"
    design = v.choice(spec["sampling"], f"{where}.sampling", DESIGNS)
    n, seed = _design_size(v, spec, design, where, seed)
    if not model.rods_of_kind("actuator").size:
        v.fail(f"{where}.sampling", f"{model.source} has no actuators to sample")
    box = _box(v, spec.get("box", {}), model, f"{where}.box")
    if box.dim == 0:
        v.fail(f"{where}.box", "every actuator is held at one length: nothing to sample")
    count = n ** box.dim if design == "grid" else n
    _check_count(v, count, f"configurations in the {design} design", limits)
    start = model.lengths[model.rod_indices(box.actuators)]
    settings = box_settings(box, design, n, seed, np.clip(start, box.lower, box.upper))
    return Configurations("sampling", settings=settings, design=design, seed=seed, box=box)


def _design_size(v, spec, design: str, where: str, seed: int) -> tuple[int, int]:
    """``n`` (a power of 2 for Sobol') and ``seed`` (default: the study's) of a design."""
    if "n" not in spec:
        v.fail(where, f"give n, the size of the {design} design")
    n = v.integer(spec["n"], f"{where}.n", lower=1)
    if design == "sobol" and n & (n - 1):
        v.fail(f"{where}.n", f"a Sobol' design needs a power of 2 (it keeps its balance "
                             f"properties only then), got {n}: use {1 << (n - 1).bit_length()}, "
                             f"or lhs for any size")
    return n, v.integer(spec.get("seed", seed), f"{where}.seed", lower=0)


def _box(v, spec, model, where: str) -> ActuatorBox:
    """Every actuator's stroke, or ``[lo, hi]`` where ``spec`` gives one (``lo = hi`` holds
    an actuator at that length)."""
    v.table(spec, where)
    ranges = {model.rod_ids[i]: (model.min_length[i], model.max_length[i])
              for i in model.rods_of_kind("actuator")}
    for rid, value in spec.items():
        w = f"{where}.{rid}"
        i = _actuator(v, model, rid, w)
        pair = v.list(value, w)
        if len(pair) != 2:
            v.fail(w, f"expected [lo, hi], got {show(value)}")
        lo, hi = (_length(v, model, i, x, f"{w}[{k}]") for k, x in enumerate(pair))
        if hi < lo:
            v.fail(w, f"[lo, hi] with hi < lo: {show(value)}")
        ranges[rid] = (lo, hi)
    for rid, (lo, hi) in ranges.items():
        if not (math.isfinite(lo) and math.isfinite(hi)):
            v.fail(where, f"actuator {show(rid)} has no stroke bounds: give its [lo, hi]")
    return ActuatorBox.from_ranges(ranges)


def _actuator(v, model, rid: str, where: str) -> int:
    if rid not in model.rod_ids:
        v.fail(where, f"unknown actuator {show(rid)} in {model.source}")
    i = model.rod_index(rid)
    if model.kind[i] != "actuator":
        v.fail(where, f"rod {show(rid)} of {model.source} is of kind {show(model.kind[i])}, "
               f"not an actuator")
    return i


def _length(v, model, i: int, value, where: str) -> float:
    x = v.number(value, where, lower=0.0)
    lo, hi = model.min_length[i], model.max_length[i]
    if not x > 0 or x < lo or x > hi:
        v.fail(where, f"length {x:g} is outside the stroke [{lo:g}, {hi:g}] of actuator "
               f"{show(model.rod_ids[i])}")
    return x


def _grid(v, spec, model, limits: ResourceLimits) -> tuple[tuple[dict, ...], ActuatorBox]:
    """Cartesian product of per-actuator values, in boustrophedon order (one step apart),
    and the box it spans; its size is checked against ``limits.configurations`` before any
    value is made."""
    where = "configurations.grid"
    v.table(spec, where)
    if not spec:
        v.fail(where, "give the values of at least one actuator")
    axes = {rid: _grid_axis(v, model, rid, values, f"{where}.{rid}")
            for rid, values in spec.items()}
    counts = [n for n, _ in axes.values()]
    _check_count(v, math.prod(counts), "configurations in the grid ("
                 + " × ".join(f"{n:,}" for n in counts) + ")", limits)
    values = {rid: make() for rid, (_, make) in axes.items()}
    box = ActuatorBox.from_ranges({r: (min(x), max(x)) for r, x in values.items()})
    return tuple(dict(zip(values, combo)) for combo in snake(list(values.values()))), box


def _grid_axis(v, model, rid: str, values, where: str):
    """(number of lengths, a function that makes them) of one actuator of a grid."""
    i = _actuator(v, model, rid, where)
    if isinstance(values, dict):
        v.keys(values, {"steps", "from", "to"}, where)
        steps = v.integer(values.get("steps"), f"{where}.steps", lower=1)
        lo, hi = model.min_length[i], model.max_length[i]
        if ("from" not in values or "to" not in values) and not (
                math.isfinite(lo) and math.isfinite(hi)):
            v.fail(where, f"actuator {show(rid)} has no stroke bounds: give from and to")
        a = _length(v, model, i, values.get("from", lo), f"{where}.from")
        b = _length(v, model, i, values.get("to", hi), f"{where}.to")
        return steps, lambda: np.linspace(a, b, steps).tolist() if steps > 1 else [0.5 * (a + b)]
    values = v.list(values, where)
    if not values:
        v.fail(where, "give at least one length")
    lengths = [_length(v, model, i, x, f"{where}[{k}]") for k, x in enumerate(values)]
    return len(lengths), lambda: lengths


def _check_count(v, number: int, what: str, limits: ResourceLimits) -> None:
    """``number`` configurations against ``limits.configurations`` (a LimitError naming the
    study file)."""
    check_count("configurations", number, what, limits, STUDY_HINT, f"{v.source}: configurations")


def _setting(v, spec, model, where: str) -> dict:
    v.table(spec, where)
    if not spec:
        v.fail(where, "give at least one actuator length")
    return {rid: _length(v, model, _actuator(v, model, rid, f"{where}.{rid}"), x,
                         f"{where}.{rid}") for rid, x in spec.items()}


def _trajectory(v, spec, model, base, seed: int,
                limits: ResourceLimits) -> tuple[Configurations, list[Path]]:
    """Targets of ``node``: inline ``points``, or a ``file`` (CSV with columns x, y(, z), or
    TOML/JSON with a ``points`` list); with ``sampling`` and ``n``, n targets of that design
    on the polyline through them."""
    where = "configurations.trajectory"
    v.table(spec, where)
    v.keys(spec, {"file", "node", "points", "sampling", "n", "seed"}, where)
    node = v.string(spec.get("node"), f"{where}.node")
    if node not in model.node_ids:
        v.fail(f"{where}.node", f"unknown node {show(node)} in {model.source}")
    if ("file" in spec) == ("points" in spec):
        v.fail(where, "give either points or file")
    for key in ("n", "seed"):
        if key in spec and "sampling" not in spec:
            v.fail(f"{where}.{key}", "only with sampling")
    if "points" in spec:
        files = []
        targets = _targets(v, node, spec["points"], model.dim, f"{where}.points")
    else:
        files = [v.path(spec["file"], f"{where}.file", base)]
        targets = _trajectory_file(v, files[0], node, model)
    if "sampling" not in spec:
        _check_count(v, len(targets), "points in the trajectory", limits)
        return Configurations("trajectory", targets=targets), files
    design = v.choice(spec["sampling"], f"{where}.sampling", DESIGNS)
    n, seed = _design_size(v, spec, design, where, seed)
    _check_count(v, n, f"points of the {design} design on the trajectory", limits)
    if len(targets) < 2:
        v.fail(where, "sampling a trajectory needs at least two points (a polyline)")
    points = trajectory_points([t[node] for t in targets], design, n, seed)
    return Configurations("trajectory", targets=tuple({node: p.tolist()} for p in points),
                          design=design, seed=seed), files


def _trajectory_file(v, path: Path, node: str, model) -> tuple[dict, ...]:
    """The targets of a trajectory file (CSV, or TOML/JSON with a ``points`` list)."""
    where = "configurations.trajectory"
    inner = Checker(path, StudyError)
    if path.suffix.lower() == ".csv":
        return _targets(inner, node, _csv_points(v, inner, path, model.dim, f"{where}.file"),
                        model.dim, "rows")
    data = read_table(v, path, f"{where}.file")
    inner.keys(data, {"name", "description", "points"}, "")
    return _targets(inner, node, data.get("points"), model.dim, "points")


def _csv_points(v, inner, path: Path, dim: int, where: str) -> list[list[float]]:
    """The points of a trajectory CSV file (columns x, y(, z)): every cell a finite number."""
    axes = list("xyz"[:dim])
    try:
        frame = pd.read_csv(path, dtype=str, keep_default_na=False)
    except (UnicodeDecodeError, pd.errors.ParserError, pd.errors.EmptyDataError) as exc:
        v.fail(where, f"cannot read {path} as CSV ({' '.join(str(exc).split())})")
    missing = [a for a in axes if a not in frame.columns]
    if missing:
        inner.fail("", f"column {show(missing[0])} is missing (need {', '.join(axes)})")
    points = []
    for k, row in enumerate(frame[axes].itertuples(index=False)):
        point = []
        for axis, text in zip(axes, row):
            at = f"line {k + 2}, column {axis}"
            try:
                point.append(inner.number(float(text), at))
            except ValueError:
                inner.fail(at, f"expected a number, got {show(text)}")
        points.append(point)
    return points


def _targets(v, node: str, points, dim: int, where: str) -> tuple[dict, ...]:
    """``({node: [x, y(, z)]}, ...)`` from a list of points."""
    points = v.list(points, where)
    if not points:
        v.fail(where, "give at least one point")
    targets = []
    for k, p in enumerate(points):
        w = f"{where}[{k}]"
        vec = v.list(p, w)
        if len(vec) != dim:
            v.fail(w, f"expected {dim} coordinates, got {len(vec)}")
        targets.append({node: [v.number(x, f"{w}[{d}]") for d, x in enumerate(vec)]})
    return tuple(targets)


