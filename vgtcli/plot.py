"""``vgt plot MODEL``: draw a model as it is, before any study.

Rods by kind (rod, actuator, spring), supports and precision points; ``--ids`` labels every
node and rod (labels that would collide are left out, and the panel says how many);
``--loads CASE`` draws the nodal forces of a load case as arrows; ``--case CASE`` draws the
deformed shape under that case (linear statics, eq 1), magnified by a factor stated in the
title, over the undeformed truss. A 3D model gets its front, side, top and isometric views
at one scale, or the one ``--view`` names. Writes ``--output FILE`` (PNG, PDF or SVG by its
suffix; default ``<model name>.png``, ``<model name>_<case>.png`` with ``--case``).
"""

from __future__ import annotations

from pathlib import Path

from placement.campaign.folder.outputs import write_figure
from placement.campaign.report.truss_views import (
    VIEWS,
    TrussShape,
    deformed_figure,
    structure_figure,
)
from vgtcli.console import add_output_flags, emit_json
from vgtcli.errors import UsageError
from vgtcore.model import load_model
from vgtcore.statics import Statics

FORMATS = (".png", ".pdf", ".svg")


def register(sub) -> None:
    p = sub.add_parser("plot", help="draw a model: rods by kind, supports, loads, precision "
                       "points; with --case its deformed shape")
    p.add_argument("model", help="model file (.toml or .json)")
    p.add_argument("--view", choices=("all", *VIEWS), default="all",
                   help="3D models: front (xz), side (yz), top (xy), isometric (iso) or all "
                        "four (default); 2D models have xy only")
    p.add_argument("--case", metavar="CASE", help="draw the deformed shape under this load "
                   "case (with its loads as arrows)")
    p.add_argument("--loads", metavar="CASE", help="draw the nodal forces of this load case "
                   "as arrows on the undeformed model")
    p.add_argument("--ids", action="store_true", help="label every node and rod")
    p.add_argument("--output", metavar="FILE", help="the figure file (.png, .pdf or .svg; "
                   "default <model name>.png, <model name>_<case>.png with --case)")
    add_output_flags(p)
    p.set_defaults(func=run_plot)


def run_plot(args) -> None:
    if args.case and args.loads:
        raise UsageError("--case and --loads exclude each other (--case draws its loads too)")
    output = Path(args.output) if args.output else None
    if output is not None and output.suffix.lower() not in FORMATS:
        raise UsageError(f"--output {args.output}: expected a file ending in "
                         f"{', '.join(FORMATS)}")
    model = load_model(args.model)
    shape = TrussShape.from_model(model)
    title = (f"{model.name} ({model.dim}D): {model.n_nodes} nodes, {model.n_rods} rods, "
             f"{len(model.loads)} load case(s)")
    name = args.case or args.loads
    forces = model.load_case(name).forces if name else None
    if args.case:
        delta = Statics(model).displacements(args.case).reshape(model.n_nodes, model.dim)
        fig = deformed_figure(shape, [(f"load case {args.case}", delta)],
                              f"{title}\ndeformed under load case {args.case}"
                              f"{_gravity_note(model, args.case)}", args.view, forces)
    else:
        fig = structure_figure(shape, title + (f"\nloads of case {name}"
                                               f"{_gravity_note(model, name)}" if name else ""),
                               args.view, ids=args.ids, forces=forces)
    if output is None:
        output = Path(f"{model.name}{'_' + args.case if args.case else ''}.png")
    written = write_figure(output, fig, fmt=output.suffix.lower().lstrip("."))
    if args.json:
        emit_json({"figure": str(written)})
        return
    print(written)


def _gravity_note(model, case: str) -> str:
    """'' or the note that the case's self-weight is in the solve but not drawn."""
    gravity = model.load_case(case).gravity
    if gravity is None:
        return ""
    return f" (self-weight, g = {gravity.tolist()}, included; not drawn as arrows)"
