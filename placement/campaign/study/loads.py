"""The load sets of a study file (``[[loads]]``), random ones included, and its
``monte_carlo`` table.

A load set is a combination of the model's load cases (``cases = { tip = 1.0 }``, or a
case name alone), fixed or random (a model case of ``kind = "random"``), or a random set of
its own::

    [[loads]]
    name = "fabrication"
    kind = "random"
    length_sigma = { default = 1e-4, legs = 2e-4 }   # m, per rod, group or default
    temperature_sigma = 5.0                          # K, every rod (needs alpha)

which is added to the model as a random load case of that name (the tables read as in a model
file, :mod:`vgtcore.model.rod_values`). ``monte_carlo = { samples = 2000, quantile = 0.95 }``
sets the seeded estimate that the outputs report beside every random set's closed form;
with force or stroke limits, whose random sets have no closed form, it is also the sample of
the objective's own estimate (``seed``: its seed, default the study's).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from placement.campaign.study.types import LoadSet
from vgtcore.correction.initial_residual import load_set_vector
from vgtcore.model import parse_combination
from vgtcore.model.rod_values import read_rod_values
from vgtcore.model.types import LoadCase
from vgtcore.validation import show

#: the defaults of the ``monte_carlo`` table
MONTE_CARLO = {"samples": 2000, "quantile": 0.95}
_RANDOM_KEYS = {"name", "kind", "length_sigma", "temperature_sigma"}


def read_loads(v, spec, model):
    """(load sets, the model with the study's own random sets added as load cases)."""
    if spec is None:
        if not model.loads:
            v.fail("loads", f"{model.source} has no load cases: give load sets")
        for c in model.load_names:                        # every case of the model, each one
            v.relay("loads", load_set_vector, model, c, {c: 1.0})
        return tuple(LoadSet(c, {c: 1.0}) for c in model.load_names), model
    items = v.list(spec, "loads")
    if not items:
        v.fail("loads", "give at least one load set")
    out, added, wheres = [], [], []
    for k, item in enumerate(items):
        where = f"loads[{k}]"
        if isinstance(item, dict) and item.get("kind") == "random":
            case = _random_set(v, item, where, model)
            if case.name in model.load_names:
                v.fail(f"{where}.name", f"{show(case.name)} is a load case of {model.source} "
                       f"already")
            added.append(case)
            name, cases = case.name, {case.name: 1.0}
        else:
            name, cases = _combination(v, item, where, model)
        if any(s.name == name for s in out):
            v.fail(where, f"load set {show(name)} given twice")
        out.append(LoadSet(name, cases))
        wheres.append(where)
    if added:
        model = replace(model, loads=model.loads + tuple(added))
    for where, load_set in zip(wheres, out):  # not zero, has variance, reaches free DOFs
        v.relay(where, load_set_vector, model, load_set.name, load_set.cases)
    return tuple(out), model


def _combination(v, item, where: str, model) -> tuple[str, dict]:
    """(name, {case: factor}) of a combination of the model's load cases: a table
    ``{name, cases}``, a case name, or a combination as text (``"1.2*dead+wind"``: an exact
    case name wins, :func:`vgtcore.model.parse_combination`)."""
    if isinstance(item, str):
        name, cases = item, {item: 1.0}
        if item not in model.load_names and any(c in item for c in "+*"):
            cases = v.relay(where, parse_combination, model, item)
    else:
        v.table(item, where)
        v.keys(item, {"name", "cases"}, where)
        cases = v.table(item.get("cases"), f"{where}.cases")
        if not cases:
            v.fail(f"{where}.cases", "give at least one load case")
        cases = {c: v.number(f, f"{where}.cases.{c}") for c, f in cases.items()}
        name = v.string(item.get("name", "+".join(cases)), f"{where}.name")
    for c in cases:
        if c not in model.load_names:
            v.fail(where if isinstance(item, str) else f"{where}.cases.{c}",
                   f"unknown load case {show(c)} in {model.source} (known: "
                   f"{', '.join(model.load_names) or 'none'})")
    return name, cases


def _random_set(v, item: dict, where: str, model) -> LoadCase:
    """A study's own random load set, as a random load case of the model."""
    v.keys(item, _RANDOM_KEYS, where)
    name = v.string(item.get("name"), f"{where}.name")
    if not name:
        v.fail(f"{where}.name", "give a non-empty name")
    tables = {}
    for key in ("length_sigma", "temperature_sigma"):
        if key in item:
            tables[key] = read_rod_values(v, item[key], where, key, model.rod_ids, model.groups,
                                          nonnegative=True)
    if not any(np.any(t) for t in tables.values()):
        v.fail(where, "a random load set needs a positive length_sigma or temperature_sigma")
    if "temperature_sigma" in tables:
        alpha = model.alpha if model.alpha is not None else np.full(model.n_rods, np.nan)
        missing = np.flatnonzero((tables["temperature_sigma"] != 0) & np.isnan(alpha))
        if missing.size:
            v.fail(f"{where}.temperature_sigma", f"rod {show(model.rod_ids[missing[0]])} of "
                   f"{model.source} has no alpha")
    return LoadCase(name, np.zeros((model.n_nodes, model.dim)), kind="random", **tables)


def read_monte_carlo(v, spec) -> dict:
    """The ``monte_carlo`` table: ``samples`` (≥ 2), ``quantile`` (in (0, 1)) and, when
    given, ``seed`` (≥ 0: the seed of the objective's own estimate under force or stroke
    limits, :mod:`placement.search.realizations`; default the study's seed)."""
    if spec is None:
        return dict(MONTE_CARLO)
    v.table(spec, "monte_carlo")
    v.keys(spec, set(MONTE_CARLO) | {"seed"}, "monte_carlo")
    samples = v.integer(spec.get("samples", MONTE_CARLO["samples"]), "monte_carlo.samples",
                        lower=2)
    quantile = v.number(spec.get("quantile", MONTE_CARLO["quantile"]), "monte_carlo.quantile")
    if not 0 < quantile < 1:
        v.fail("monte_carlo.quantile", f"expected a number between 0 and 1, got {quantile:g}")
    out = {"samples": samples, "quantile": quantile}
    if "seed" in spec:
        out["seed"] = v.integer(spec["seed"], "monte_carlo.seed", lower=0)
    return out
