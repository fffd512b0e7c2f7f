"""``vgt export MODEL --to opensees|vtk [--case C ...] [--links ...] [--output FILE]``.

``opensees``: an OpenSeesPy script that rebuilds the truss and runs its linear statics (every
fixed load case — random ones are skipped with a note —, or each ``--case`` given; a random
case asked for is refused), printing displacements and axial forces as ``vgt static --json``
does; ``vtk``: a ``.vtu`` file for ParaView with the rods, their kinds, the chosen links and,
for one ``--case``, the displacements and axial forces (:mod:`vgtcore.export`).
``--configuration`` places the model at a node-coordinate file's geometry first (e.g. ``vgt
direct --json`` output, or one configuration of a campaign's ``coordinates.csv`` as
``FILE:NAME``).
"""

from __future__ import annotations

from pathlib import Path

from vgtcli.console import add_output_flags, emit_json, link_list
from vgtcli.errors import UsageError
from vgtcore.export import EXPORT_FORMATS, export_model, opensees_cases
from vgtcore.model import load_model

#: the default file name of each form (``{name}``: the model file's stem)
DEFAULT_NAMES = {"opensees": "{name}_opensees.py", "vtk": "{name}.vtu"}


def register(sub) -> None:
    p = sub.add_parser("export", help="write the model as an OpenSeesPy script or a VTK file")
    p.add_argument("model", help="model file (.toml or .json)")
    p.add_argument("--to", required=True, choices=EXPORT_FORMATS, help="the form to write")
    p.add_argument("--case", action="append",
                   help="load case name or combination such as \"1.2*dead+1.5*wind\" "
                   "(opensees: may be given several times, default every fixed case, random "
                   "ones skipped; vtk: one, for displacements and axial forces)")
    p.add_argument("--links", help="active link rod ids, comma separated, or a JSON file "
                   "with links (vgt search --json output, summary.json)")
    p.add_argument("--configuration", metavar="FILE[:NAME]",
                   help="node coordinates to export the model at (a coordinate file; NAME "
                        "picks one configuration of a CSV such as coordinates.csv)")
    p.add_argument("--output", "-o", metavar="FILE",
                   help="file to write (default: <model>_opensees.py or <model>.vtu)")
    add_output_flags(p)
    p.set_defaults(func=run_export)


def _placed(model, spec: str):
    """The model at the geometry of ``FILE[:NAME]``."""
    from placement.campaign.study.coordinates import read_configurations
    path, _, name = spec.rpartition(":") if not Path(spec).is_file() else (spec, "", "")
    found = dict(read_configurations(path, model, "--configuration"))
    if name:
        if name not in found:
            raise UsageError(f"--configuration {spec}: no configuration {name!r} (the file "
                             f"holds {', '.join(found)})")
        return model.with_coords(found[name])
    if len(found) != 1:
        raise UsageError(f"--configuration {spec}: the file holds {len(found)} configurations; "
                         f"pick one as FILE:NAME ({', '.join(found)})")
    return model.with_coords(next(iter(found.values())))


def run_export(args) -> None:
    model = load_model(args.model)
    if args.configuration:
        model = _placed(model, args.configuration)
    links = link_list(args.links) if args.links else None
    out = Path(args.output or DEFAULT_NAMES[args.to].format(name=Path(args.model).stem))
    asked = list(dict.fromkeys(args.case or ()))      # a case given twice is exported once
    if args.to == "vtk" and len(asked) > 1:
        raise UsageError(f"--to vtk: one --case at most (got {len(asked)}: {', '.join(asked)})")
    if args.to == "vtk":
        case, cases, skipped = (asked[0] if asked else None), asked, ()
    else:
        case = asked or None
        found, skipped = opensees_cases(model, case)
        cases = list(found)
    path = export_model(model, out, args.to, case=case, links=links)
    if args.json:
        emit_json({"to": args.to, "file": str(path),
                   "case": asked[0] if len(asked) == 1 else None, "cases": cases,
                   "skipped_random": list(skipped), "links": list(links or []),
                   "nodes": model.n_nodes, "rods": model.n_rods})
        return
    print(path)
