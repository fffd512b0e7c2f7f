"""Reading a study file: every key checked, every name resolved against the model.

:func:`load_study` reads, validates and resolves a study (:mod:`placement.campaign.study.types`)
against its model files; every fault raises :class:`~placement.errors.StudyError` with one
line ``<file>: <key path>: <what is wrong>``, e.g.
``studies/x.toml: ga.population: expected an integer, got "40"``. The method tables are
checked against each method's options dataclass (:mod:`placement.search.options`), the
same schema that ``placement.search.search`` checks its keyword options against.
"""

from __future__ import annotations

import copy
import tomllib
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np

from placement.campaign.study.compensation import read_compensation_key
from placement.campaign.study.configurations import read_configurations_key
from placement.campaign.study.limits import KEYS as ACTUATOR_KEYS
from placement.campaign.study.limits import read_actuator_keys
from placement.campaign.study.loads import read_loads, read_monte_carlo
from placement.campaign.study.types import STUDY_HINT, Configurations, RefineOptions, Study
from placement.errors import StudyError
from placement.parallel import BACKENDS, check_jobs
from placement.search.objective.batched import AGGREGATES
from placement.search.objective.failures import ROBUSTNESS
from placement.search.options import parse_options
from placement.search.registry import METHODS, method_options
from placement.search.resources import RESOURCE_KEYS, Resources, check_demand
from placement.search.scenarios import (
    STORAGES,
    ScenarioStorageWarning,
    choose_storage,
    column_layout,
)
from vgtcore.correction.kinds import OBJECTIVE_KINDS
from vgtcore.export import EXPORT_FORMATS
from vgtcore.model import ROD_KINDS, Model, load_model
from vgtcore.reduced import ReducedPair
from vgtcore.validation import Checker, read_text, show

#: keys of a method's table that the campaign consumes itself (the rest are its options)
CAMPAIGN_KEYS = {"checkpoint_every": 1, "seed": 0}

#: the top-level keys of a study file (``$schema``: where an editor finds the JSON Schema)
TOP_KEYS = {"$schema", "name", "description", "model", "reduced", "links", "objective",
            "aggregate", "methods", "seed", "n_jobs", "backend", "storage", "output",
            "candidates", "configurations", "loads", "reference", "max_per_component",
            "export", "robust", "monte_carlo", "refine", "resources", "compensation",
            *ACTUATOR_KEYS,
            *METHODS}
#: method options for which a study writes 0 to mean "none" (``stall = 0``: never stop)
ZERO_IS_NONE = ("stall",)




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
    ``path`` (:mod:`placement.campaign.study.builder`) — when ``models`` is given or ``path``
    is no file, unless ``in_memory`` says otherwise.
    """
    v = Checker(Path(path), StudyError)
    v.table(data, "")
    v.keys(data, TOP_KEYS, "")
    if in_memory is None:
        in_memory = models is not None or not v.source.is_file()
    models = dict(models or {})
    base = v.source.parent
    name = _name(v, data)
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
    n_jobs = v.relay("", check_jobs, v.integer(data.get("n_jobs", 1), "n_jobs"))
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
    configs, files = read_configurations_key(v, data.get("configurations"), model, reduced,
                                             base, seed, resources)
    inputs += files
    loads, model = read_loads(v, data.get("loads"), model)
    monte_carlo = read_monte_carlo(v, data.get("monte_carlo"))
    export = _export(v, data.get("export", []))
    refine = _refine(v, data.get("refine"), aggregate, configs)
    compensation = read_compensation_key(v, data.get("compensation"), configs, loads, model,
                                         resources)
    storage, storage_note = _check_demands(v, methods, options, links, candidates.size,
                                           configs.count, loads, model, objective, storage,
                                           resources)
    actuators = read_actuator_keys(v, data, model)
    return Study(name=name, path=v.source, description=v.string(data.get("description", ""),
                 "description"), model=model, reduced=reduced, links=links,
                 objective=objective, aggregate=aggregate, methods=tuple(methods),
                 options=options, seed=seed, n_jobs=n_jobs, backend=backend, storage=storage,
                 storage_note=storage_note, output=output,
                 candidates=candidates, configurations=configs, loads=loads,
                 reference=reference, max_per_component=quota, robust=robust, resources=resources,
                 monte_carlo=monte_carlo, inputs=tuple(dict.fromkeys(inputs)), export=export,
                 document=copy.deepcopy(data), in_memory=in_memory, refine=refine,
                 compensation=compensation, **actuators)


def _name(v, data: dict) -> str:
    """The study's ``name`` (default: the file name without its suffix): a file name."""
    name = v.string(data.get("name", v.source.stem), "name")
    if not name or any(c in name for c in "/\\") or name in (".", ".."):
        v.fail("name", f"must be a non-empty file name, got {show(name)}")
    return name


def _objective(v, objective, model) -> str:
    """The objective kind's name, checked against what the model holds."""
    kind = OBJECTIVE_KINDS[v.choice(objective, "objective", OBJECTIVE_KINDS)]
    if kind.lacks(model):
        v.fail("objective", f"\"{kind.name}\" needs {kind.needs}, and {model.source} has none")
    return kind.name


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
def _resource_limits(v, spec) -> Resources:
    """The ``[resources]`` table: each a positive integer (``memory`` in bytes, a number)."""
    v.table(spec, "resources")
    v.keys(spec, set(RESOURCE_KEYS), "resources")
    values = {}
    for key, value in spec.items():
        if key == "memory":
            values[key] = int(v.number(value, "resources.memory", lower=1))
        else:
            values[key] = v.integer(value, f"resources.{key}", lower=1)
    return Resources(**values)


def _check_demands(v, methods, options: dict, links, n_candidates: int, M: int, loads, model,
                   objective: str, storage: str, limits: Resources) -> tuple[str, str | None]:
    """Every run of the study and its scenario set against the limits and the free memory,
    before any work (a :class:`LimitError` or :class:`PlacementError` naming the file).

    Returns the form of Φ, ``"dense"`` or ``"lazy"``, decided here once for the study
    (:func:`~placement.search.scenarios.choose_storage`, on every load column: a random load
    set's error columns beside its mean), and the note of a set that turned lazy, which the
    precompute gives when it builds it (None: no note)."""
    L = len(loads)
    layout = column_layout(model, {ls.name: dict(ls.cases) for ls in loads}, objective)
    with warnings.catch_warnings(record=True) as notes:
        warnings.simplefilter("always", ScenarioStorageWarning)
        storage = choose_storage(storage, M, n_candidates, L + sum(layout), v.source)
    for m in methods:
        opts = method_options(m, {k: x for k, x in options[m].items()
                                  if k not in CAMPAIGN_KEYS}, f"{v.source}: {m}", StudyError)
        for u in links:
            demand = v.relay(m, METHODS[m].demand, opts, u, n_candidates, M, L)
            check_demand(m, demand, M * L, limits, STUDY_HINT, str(v.source))
    return storage, next((str(n.message) for n in notes), None)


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
