"""The best placements of a campaign in other programs' forms (the study's ``export`` key,
``vgt place --export``): for every u, the best result of the searches at its worst scenario —
the model at that configuration, that load set, its links — written as

* ``best_u<u>.vtu`` (``"vtk"``): the truss for ParaView with kinds, the chosen links, the
  displacements before and after the correction and the axial forces
  (:func:`vgtcore.export.write_vtk`);
* ``best_u<u>_opensees.py`` (``"opensees"``): an OpenSeesPy script reproducing the statics of
  that scenario (:func:`vgtcore.export.opensees_script`).
"""

from __future__ import annotations

import os
from pathlib import Path

import meshio

from placement.campaign.folder.outputs import write_text
from placement.campaign.study.types import Study
from vgtcore.export import opensees_script, vtk_mesh

#: the file each form writes for the best placement at u
FILE_NAMES = {"vtk": "best_u{u}.vtu", "opensees": "best_u{u}_opensees.py"}


def export_best(study: Study, out: Path, configs, scenarios, results, forms) -> list[Path]:
    """Write the best placement of every u in each of ``forms``; the paths written."""
    if not forms:
        return []
    written = []
    for u in sorted({r.u for r in results}):
        pool = [r for r in results if r.u == u and r.method != "reference"]
        if not pool:
            continue
        best = min(pool, key=lambda r: r.objective)      # first in study order on ties
        m = scenarios.configurations.index(best.worst[0])
        load = study.loads[scenarios.loads.index(best.worst[1])]
        model = study.model.with_coords(configs.coords[m])
        for form in forms:
            path = out / FILE_NAMES[form].format(u=u)
            if form == "vtk":
                _write_vtu(path, model, load.cases, best.links)
            else:
                write_text(path, opensees_script(model, load.cases, best.links,
                                                 case_name=load.name))
            written.append(path)
    return written


def _write_vtu(path: Path, model, cases: dict, links) -> None:
    """The VTU file of the model, written into a temporary file and moved over ``path``
    (meshio writes to a file name only)."""
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        meshio.write(tmp, vtk_mesh(model, cases, links), file_format="vtu")
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
