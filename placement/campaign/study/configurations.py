"""The ``[configurations]`` table of a study file: the configurations m a placement is
judged in, and every fault of the table as one line naming the key.

Exactly one of ``files`` (node-coordinate files), ``grid`` (per-actuator lengths, solved in a
boustrophedon order), ``sequence`` (settings in succession), ``trajectory`` (targets of one
node, inverse problem) or ``sampling`` (a Sobol', LHS or grid design over the actuators'
stroke box, :mod:`placement.campaign.study.designs`), with ``unreachable`` for settings that cannot
be assembled; every count is checked against the study's resource limits before a value is
made (:mod:`placement.search.resources`).
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd

from placement.campaign.study.coordinates import read_configurations, read_table
from placement.campaign.study.designs import (
    DESIGNS,
    ActuatorBox,
    box_settings,
    snake,
    trajectory_points,
)
from placement.campaign.study.types import STUDY_HINT, Configurations
from placement.errors import StudyError
from placement.search.resources import Resources, check_count
from vgtcore.validation import Checker, show

#: the ways to give configurations (exactly one in a [configurations] table)
CONFIG_KINDS = ("files", "grid", "sequence", "trajectory", "sampling")
#: the other keys of a [configurations] table (``n``, ``seed``, ``box``: sampling only)
CONFIG_KEYS = ("n", "seed", "box", "unreachable")
#: what ``configurations.unreachable`` may say about settings that cannot be assembled
UNREACHABLE = ("error", "skip")


def read_configurations_key(v, spec, model, reduced, base, seed: int,
                            resources: Resources) -> tuple[Configurations, list[Path]]:
    """The ``[configurations]`` table (none: the model's own geometry) and the files it
    names; ``v``: the study's :class:`~vgtcore.validation.Checker`."""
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
        _check_count(v, len(items), "node-coordinate files", resources)
        paths = [v.path(p, f"{where}.files[{k}]", base) for k, p in enumerate(items)]
        coords, sources = [], []
        for k, (p, item) in enumerate(zip(paths, items)):
            found = read_configurations(p, model, f"{where}.files[{k}]", v)
            coords += [x for _, x in found]
            sources += [item if len(found) == 1 else f"{item}:{n}" for n, _ in found]
        return Configurations("files", files=tuple(paths), coordinates=tuple(coords),
                              sources=tuple(sources)), paths
    if kind == "grid":
        settings, box = _grid(v, spec["grid"], solver, resources)
        return Configurations("grid", settings=settings, box=box,
                              unreachable=unreachable), []
    if kind == "sampling":
        return replace(_sampling(v, spec, solver, seed, resources), unreachable=unreachable), []
    if kind == "sequence":
        items = v.list(spec["sequence"], f"{where}.sequence")
        if not items:
            v.fail(f"{where}.sequence", "give at least one setting")
        _check_count(v, len(items), "settings in the sequence", resources)
        settings = tuple(_setting(v, s, solver, f"{where}.sequence[{k}]")
                         for k, s in enumerate(items))
        return Configurations("sequence", settings=settings, unreachable=unreachable), []
    configs, files = _trajectory(v, spec["trajectory"], solver, base, seed, resources)
    return replace(configs, unreachable=unreachable), files


def _sampling(v, spec, model, seed: int, resources: Resources) -> Configurations:
    """``sampling = "grid" | "sobol" | "lhs"`` with ``n`` (and ``seed``) over the actuators'
    stroke box, or over ``box = { a1 = [lo, hi], ... }`` where given
    (:mod:`placement.campaign.study.designs`)."""
    where = "configurations"
    design = v.choice(spec["sampling"], f"{where}.sampling", DESIGNS)
    n, seed = _design_size(v, spec, design, where, seed)
    if not model.rods_of_kind("actuator").size:
        v.fail(f"{where}.sampling", f"{model.source} has no actuators to sample")
    box = _box(v, spec.get("box", {}), model, f"{where}.box")
    if box.dim == 0:
        v.fail(f"{where}.box", "every actuator is held at one length: nothing to sample")
    count = n ** box.dim if design == "grid" else n
    _check_count(v, count, f"configurations in the {design} design", resources)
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


def _grid(v, spec, model, resources: Resources) -> tuple[tuple[dict, ...], ActuatorBox]:
    """Cartesian product of per-actuator values, in boustrophedon order (one step apart),
    and the box it spans; its size is checked against ``resources.configurations`` before any
    value is made."""
    where = "configurations.grid"
    v.table(spec, where)
    if not spec:
        v.fail(where, "give the values of at least one actuator")
    axes = {rid: _grid_axis(v, model, rid, values, f"{where}.{rid}")
            for rid, values in spec.items()}
    counts = [n for n, _ in axes.values()]
    _check_count(v, math.prod(counts), "configurations in the grid ("
                 + " × ".join(f"{n:,}" for n in counts) + ")", resources)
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


def _check_count(v, number: int, what: str, resources: Resources) -> None:
    """``number`` configurations against ``resources.configurations`` (a LimitError naming the
    study file)."""
    check_count("configurations", number, what, resources, STUDY_HINT,
                f"{v.source}: configurations")


def _setting(v, spec, model, where: str) -> dict:
    v.table(spec, where)
    if not spec:
        v.fail(where, "give at least one actuator length")
    return {rid: _length(v, model, _actuator(v, model, rid, f"{where}.{rid}"), x,
                         f"{where}.{rid}") for rid, x in spec.items()}


def _trajectory(v, spec, model, base, seed: int,
                resources: Resources) -> tuple[Configurations, list[Path]]:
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
        _check_count(v, len(targets), "points in the trajectory", resources)
        return Configurations("trajectory", targets=targets), files
    design = v.choice(spec["sampling"], f"{where}.sampling", DESIGNS)
    n, seed = _design_size(v, spec, design, where, seed)
    _check_count(v, n, f"points of the {design} design on the trajectory", resources)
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


