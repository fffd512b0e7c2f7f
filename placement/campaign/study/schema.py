"""The JSON Schema of study files, generated from the same constants and option dataclasses
the study reader checks against (:mod:`placement.campaign.study.reader`,
:mod:`placement.search.options`), and shipped as ``placement/campaign/study/schemas/study.schema.json``.

:func:`study_schema` returns the shipped file; :func:`generated_schema` builds it from the
code (the test suite checks that the two are equal). ``python -m
placement.campaign.study.schema`` writes the file again after a change to the options.
"""

from __future__ import annotations

import json
from importlib import resources
from pathlib import Path

from placement.campaign.study.configurations import CONFIG_KINDS, UNREACHABLE
from placement.campaign.study.designs import DESIGNS
from placement.campaign.study.reader import CAMPAIGN_KEYS, ZERO_IS_NONE
from placement.campaign.study.types import CompensationOptions, RefineOptions
from placement.parallel import BACKENDS
from placement.search.objective.batched import AGGREGATES
from placement.search.objective.failures import ROBUSTNESS
from placement.search.objective.measures import MEASURES
from placement.search.options import describe
from placement.search.registry import METHODS
from placement.search.resources import RESOURCE_KEYS
from placement.search.scenarios import STORAGES
from vgtcore.correction.kinds import OBJECTIVE_KINDS
from vgtcore.export import EXPORT_FORMATS
from vgtcore.model import ROD_KINDS

SCHEMA_FILE = "schemas/study.schema.json"

_STRINGS = {"type": "array", "items": {"type": "string"}, "uniqueItems": True}


#: per-rod values: a number for every rod, or a table rod / group / "default" -> number >= 0
_ROD_VALUES = {"oneOf": [{"type": "number", "minimum": 0},
                         {"type": "object", "minProperties": 1,
                          "additionalProperties": {"type": "number", "minimum": 0}}]}


def study_schema() -> dict:
    """The JSON Schema of study files (the shipped file)."""
    return json.loads(resources.files("placement.campaign.study").joinpath(SCHEMA_FILE)
                      .read_text("utf-8"))


def _option(spec: dict, name: str) -> dict:
    """The schema of one method option from its :func:`~placement.search.options.describe`."""
    kind, lower = spec["kind"], spec["lower"]
    out = {"description": spec["doc"]}
    if kind == "bool":
        out["type"] = "boolean"
    elif kind == "choice":
        out["enum"] = list(spec["choices"])
    elif kind == "int":
        out["type"] = "integer"
        if lower is not None:
            out["minimum"] = 0 if name in ZERO_IS_NONE else lower
    else:
        out["type"] = "number"
        if kind == "probability":
            out.update(minimum=0, maximum=1)
        elif lower is not None:
            out["minimum"] = lower
    if spec["default"] is not None:
        out["default"] = spec["default"]
    if name in ZERO_IS_NONE:
        out["description"] += " (0: never)"
    return out


def _method(cls) -> dict:
    """The schema of a method's table: its options and the campaign's keys."""
    props = {name: _option(spec, name) for name, spec in describe(cls.Options).items()}
    props["checkpoint_every"] = {"type": "integer", "minimum": CAMPAIGN_KEYS["checkpoint_every"],
                                 "description": "steps between two saved states (default 5)"}
    if cls.uses_seed:
        props["seed"] = {"type": "integer", "minimum": CAMPAIGN_KEYS["seed"],
                         "description": "this method's own base seed (default: the study's)"}
    return {"type": "object", "additionalProperties": False, "properties": props,
            "description": f"settings of the {cls.name!r} method"}


def _configurations() -> dict:
    length = {"type": "number", "exclusiveMinimum": 0}
    axis = {"oneOf": [
        {"type": "array", "items": length, "minItems": 1},
        {"type": "object", "additionalProperties": False, "required": ["steps"],
         "properties": {"steps": {"type": "integer", "minimum": 1}, "from": length,
                        "to": length}}]}
    setting = {"type": "object", "minProperties": 1, "additionalProperties": length}
    size = {"type": "integer", "minimum": 1, "description": "points of the design"}
    seed = {"type": "integer", "minimum": 0, "description": "default: the study's seed"}
    points = {"type": "array", "minItems": 1,
              "items": {"type": "array", "items": {"type": "number"}, "minItems": 2,
                        "maxItems": 3}}
    kinds = {
        "files": {"type": "array", "items": {"type": "string"}, "minItems": 1,
                  "description": "node-coordinate files (TOML/JSON with [nodes], vgt direct "
                                 "--json output, or CSV such as a campaign's coordinates.csv)"},
        "grid": {"type": "object", "minProperties": 1, "additionalProperties": axis,
                 "description": "actuator id -> lengths (m) or {steps, from, to}"},
        "sequence": {"type": "array", "items": setting, "minItems": 1,
                     "description": "actuator settings {actuator: length (m)} in succession"},
        "trajectory": {"type": "object", "additionalProperties": False, "required": ["node"],
                       "properties": {"node": {"type": "string"}, "file": {"type": "string"},
                                      "points": points, "sampling": {"enum": list(DESIGNS)},
                                      "n": size, "seed": seed},
                       "oneOf": [{"required": ["file"]}, {"required": ["points"]}],
                       "description": "targets of one node, solved by the inverse problem "
                                      "(with sampling: n points of a design on its polyline)"},
        "sampling": {"enum": list(DESIGNS),
                     "description": "a design of n settings over the actuator box"}}
    others = {
        "n": size, "seed": seed,
        "box": {"type": "object", "additionalProperties": {
                    "type": "array", "items": length, "minItems": 2, "maxItems": 2},
                "description": "actuator id -> [lo, hi] (m) instead of its stroke (sampling)"},
        "unreachable": {"enum": list(UNREACHABLE), "default": "error",
                        "description": "settings that cannot be assembled: refuse the study "
                                       "(error) or drop and list them (skip)"}}
    return {"type": "object", "additionalProperties": False, "properties": {**kinds, **others},
            "oneOf": [{"required": [k]} for k in CONFIG_KINDS],
            "description": "exactly one of files, grid, sequence, trajectory, sampling"}


def _refine() -> dict:
    """The ``refine`` table, from :class:`~placement.campaign.study.types.RefineOptions`."""
    return {"type": "object", "additionalProperties": False,
            "properties": {name: _option(spec, name)
                           for name, spec in describe(RefineOptions).items()},
            "description": "workspace refinement: worse configurations between the samples "
                           "(aggregate max, a grid or a sampling design)"}


def _compensation() -> dict:
    """The ``compensation`` table, from
    :class:`~placement.campaign.study.types.CompensationOptions`."""
    return {"type": "object", "additionalProperties": False,
            "properties": {name: _option(spec, name)
                           for name, spec in describe(CompensationOptions).items()},
            "description": "compensation tables: the best placements' strokes per "
                           "configuration and load set, their interpolant over the actuator "
                           "box and its measured error (a grid or a sampling design)"}


def _properties() -> dict:
    load_set = {"oneOf": [
        {"type": "string", "minLength": 1,
         "description": "a load case name or a combination such as \"1.2*dead+1.5*wind\""},
        {"type": "object", "additionalProperties": False, "required": ["cases"],
         "properties": {"name": {"type": "string"},
                        "cases": {"type": "object", "minProperties": 1,
                                  "additionalProperties": {"type": "number"}}}},
        {"type": "object", "additionalProperties": False, "required": ["name", "kind"],
         "description": "a random load set of the study's own (independent zero-mean errors)",
         "properties": {"name": {"type": "string", "minLength": 1},
                        "kind": {"const": "random"},
                        "length_sigma": _ROD_VALUES, "temperature_sigma": _ROD_VALUES},
         "anyOf": [{"required": ["length_sigma"]}, {"required": ["temperature_sigma"]}]}]}
    props = {
        "$schema": {"type": "string", "description": "where an editor finds this schema"},
        "name": {"type": "string", "minLength": 1, "pattern": "^[^/\\\\]+$"},
        "description": {"type": "string"},
        "model": {"type": "string", "description": "model file, relative to the study file"},
        "reduced": {"type": "string", "description": "reduced model file (position problems)"},
        "links": {"oneOf": [{"type": "integer", "minimum": 1},
                            {"type": "array", "items": {"type": "integer", "minimum": 1},
                             "minItems": 2, "maxItems": 2}],
                  "default": 1, "description": "u, or [first, last]"},
        "objective": {"enum": list(OBJECTIVE_KINDS), "default": "energy"},
        "aggregate": {"enum": list(AGGREGATES), "default": "max"},
        "methods": {"type": "array", "items": {"enum": list(METHODS)}, "minItems": 1,
                    "uniqueItems": True, "default": ["ga"]},
        "seed": {"type": "integer", "minimum": 0, "default": 0},
        "n_jobs": {"type": "integer", "default": 1, "not": {"const": 0},
                   "description": "parallel workers: k, -1 every core, -k every core but k-1"},
        "backend": {"enum": list(BACKENDS), "default": "loky"},
        "storage": {"enum": list(STORAGES), "default": "auto"},
        "output": {"type": "string", "description": "default: results/<name>"},
        "candidates": {"oneOf": [
            {"const": "all"},
            {**_STRINGS, "minItems": 1},
            {"type": "object", "additionalProperties": False,
             "properties": {"kinds": {"type": "array", "items": {"enum": list(ROD_KINDS)}},
                            "components": {"type": "array", "items": {"type": "string"}},
                            "exclude": {"type": "array", "items": {"type": "string"}}}}],
            "default": {"kinds": ["rod"]}},
        "configurations": _configurations(),
        "refine": _refine(),
        "compensation": _compensation(),
        "loads": {"type": "array", "items": load_set, "minItems": 1},
        "reference": {**_STRINGS, "minItems": 1},
        "max_per_component": {"oneOf": [
            {"type": "integer", "minimum": 0},
            {"type": "object", "additionalProperties": {"type": "integer", "minimum": 0}}]},
        "export": {"type": "array", "items": {"enum": list(EXPORT_FORMATS)}, "uniqueItems": True,
                   "description": "write the best placement of every u in these forms"},
        "robust": {"enum": list(ROBUSTNESS), "default": "none",
                   "description": "one-failure: a placement is worth its worst single link loss"},
        "monte_carlo": {"type": "object", "additionalProperties": False,
                        "properties": {"samples": {"type": "integer", "minimum": 2},
                                       "quantile": {"type": "number", "exclusiveMinimum": 0,
                                                    "exclusiveMaximum": 1},
                                       "seed": {"type": "integer", "minimum": 0}},
                        "description": "the seeded estimate beside every random set's closed "
                                       "form; with force or stroke limits the sample of the "
                                       "objective's own estimate (seed: default the study's)"},
        "resources": {"type": "object", "additionalProperties": False,
                   "properties": {key: ({"type": "number", "exclusiveMinimum": 0}
                                        if key == "memory" else {"type": "integer", "minimum": 1})
                                  for key in RESOURCE_KEYS},
                   "description": "raise (or lower) the limits checked before any work "
                                  "(docs/campaign.md#resource-limits)"},
        "measure": {"enum": list(MEASURES), "default": "ratio",
                    "description": "what is aggregated: beta (ratio) or the residual after "
                                   "correction (residual)"},
        "require": {"type": "number", "exclusiveMinimum": 0,
                    "description": "the residual every scenario must stay within (needs "
                                   "measure = \"residual\")"},
        "limits": {"type": "object", "additionalProperties": False,
                   "properties": {
                       "max_force": {"type": "number", "exclusiveMinimum": 0},
                       "max_stroke": {"type": "number", "exclusiveMinimum": 0},
                       "rods": {"type": "object", "additionalProperties": {
                           "type": "object", "additionalProperties": False, "minProperties": 1,
                           "properties": {
                               "max_force": {"type": "number", "exclusiveMinimum": 0},
                               "max_stroke": {"type": "number", "exclusiveMinimum": 0}}}}},
                   "description": "force and stroke limits replacing the model's (not with "
                                  "robust or random load sets)"},
    }
    props.update({name: _method(cls) for name, cls in METHODS.items()})
    return props


def generated_schema() -> dict:
    """The study schema built from the code (what :func:`study_schema` must equal)."""
    return {"$schema": "http://json-schema.org/draft-07/schema#",
            "title": "vgt study file",
            "description": "A placement campaign (docs/study-format.md): the model, the "
                           "configurations, the load sets, the objective, u, the candidates "
                           "and the methods. Paths are relative to the study file.",
            "type": "object", "additionalProperties": False, "required": ["model"],
            "properties": _properties()}


def main() -> None:
    """Write the generated schema into the package (after a change to the options)."""
    path = Path(__file__).parent / SCHEMA_FILE
    path.write_text(json.dumps(generated_schema(), indent=2) + "\n", encoding="utf-8")
    print(path)


if __name__ == "__main__":
    main()
