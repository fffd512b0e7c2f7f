"""The ``[compensation]`` table of a study file, every fault one line naming the key.

::

    [compensation]
    check = 64                 # Sobol' points where the interpolant's error is measured
    interpolant = "auto"       # auto | linear | cubic (a grid) | thin-plate (any design)

The strokes are interpolated over the actuator box of the configurations, so the table needs
a grid or a sampling design over at least one actuator; the grid interpolants need a grid with
every setting assembled (``unreachable = "error"``) and enough levels per actuator (2 for
``linear``, 4 for ``cubic``); a thin-plate spline with its linear term needs at least d + 1
settings over d actuators. A random load set has no strokes of its own (its errors have zero
mean: its strokes are random too): the table leaves it out, and refuses a study whose load
sets are all random. See :mod:`placement.campaign.phases.compensation` for what is computed.
"""

from __future__ import annotations

from placement.campaign.study.types import STUDY_HINT, CompensationOptions, Configurations
from placement.errors import StudyError
from placement.search.options import parse_options
from placement.search.resources import Resources, check_count
from vgtcore.validation import show

#: fewest levels per actuator of each grid interpolant (RegularGridInterpolator's methods)
GRID_LEVELS = {"linear": 2, "cubic": 4}


def grid_levels(configs: Configurations) -> dict[str, int] | None:
    """``{actuator: levels}`` of the varying actuators of a grid design (a ``grid`` table,
    or ``sampling = "grid"``); None for any other configurations."""
    box = configs.box
    if box is None:
        return None
    if configs.kind == "grid":
        return {a: len({s[a] for s in configs.settings}) for a in box.actuators}
    if configs.kind == "sampling" and configs.design == "grid":
        n = round(len(configs.settings) ** (1 / box.dim)) if box.dim else 0
        return dict.fromkeys(box.actuators, n)
    return None


def random_load_sets(loads, model) -> list[str]:
    """The names of the load sets with a random case (left out of the strokes table)."""
    return [ls.name for ls in loads if any(model.load_case(c).random for c in ls.cases)]


def read_compensation_key(v, spec, configs: Configurations, loads, model,
                          resources: Resources) -> CompensationOptions | None:
    """The ``[compensation]`` table (None: no compensation tables); ``v`` the study's
    :class:`~vgtcore.validation.Checker`, ``loads`` the resolved load sets and ``model`` the
    model with the study's random load sets in it."""
    if spec is None:
        return None
    where = "compensation"
    table = v.table(spec, where)
    opts = parse_options(CompensationOptions, table, f"{v.source}: {where}", StudyError)
    box = configs.box
    if box is None or box.dim == 0:
        what = {"model": "the model's own geometry", "files": "node-coordinate files",
                "sequence": "a sequence of settings",
                "trajectory": "targets of the inverse problem"}.get(
            configs.kind, "a grid that holds every actuator at one length")
        v.fail(where, f"there is no actuator box to interpolate the strokes over: the "
                      f"configurations are {what}; give a grid or a sampling design over at "
                      f"least one actuator")
    if len(random_load_sets(loads, model)) == len(loads):
        v.fail(where, "every load set is random, and a random set's strokes are random too "
                      "(its errors have zero mean): give a fixed load set")
    check_count("configurations", opts.check_points(), "points of the compensation check",
                resources, STUDY_HINT, f"{v.source}: {where}.check")
    levels = grid_levels(configs)
    at = f"{where}.interpolant"
    if opts.interpolant in GRID_LEVELS:
        if levels is None:
            v.fail(at, f"{show(opts.interpolant)} interpolates on a grid, and the "
                       f"configurations are a {configs.design} design: use \"thin-plate\" "
                       f"(or \"auto\")")
        if configs.unreachable == "skip":
            v.fail(at, f"{show(opts.interpolant)} needs every setting of the grid, and with "
                       f"configurations.unreachable = \"skip\" it may have holes: use "
                       f"\"auto\" (a thin-plate spline where it has) or \"thin-plate\"")
        fewest = min(levels, key=levels.get)
        need = GRID_LEVELS[opts.interpolant]
        if levels[fewest] < need:
            v.fail(at, f"{show(opts.interpolant)} needs at least {need} levels per actuator, "
                       f"and {fewest} has {levels[fewest]}: use more levels"
                       + (" or \"linear\"" if levels[fewest] >= 2 else ""))
    if levels is not None and min(levels.values()) < 2:
        v.fail(where, "the grid has one level per actuator: nothing to interpolate between "
                      "(give n = 2 or more)")
    if levels is None and len(configs.settings) < box.dim + 1:
        v.fail(where, f"a thin-plate spline with its linear term needs at least "
                      f"{box.dim + 1} settings over {box.dim} actuators, and the design has "
                      f"{len(configs.settings)}")
    return opts
