"""Export of a model to other programs: an OpenSeesPy script, a VTK file for ParaView.

* :func:`opensees_script` — a Python script that builds the truss in OpenSeesPy (``Truss``
  elements on ``Elastic`` materials, the supports as ``fix``) and runs the linear statics of
  eq 1 for each load case, then prints the displacements and axial forces as JSON, in the
  form of ``vgt static --json`` (one entry per case under ``"cases"``). Loads are nodal
  forces; a case with gravity has its self-weight lumped at the rod ends (half of
  ``density · A · l · g`` at each end, :meth:`~vgtcore.model.Model.load_vector`), as vgt
  does. The chosen active links are listed in ``ACTIVE_LINKS`` (OpenSees has no such element:
  they are trusses like the others).
* :func:`vtk_mesh` / :func:`write_vtk` — the rods as line cells of a VTK unstructured grid
  (``.vtu``, or legacy ``.vtk``, written by meshio), with cell data ``kind`` (0 rod,
  1 actuator, 2 spring: the position in :data:`~vgtcore.model.ROD_KINDS`), ``component``
  (position in ``Model.components``, −1 for none), ``active_link`` (1 for the chosen links),
  ``E`` and ``A``; point data ``supported`` (number of supported directions); and, for a
  load case, point data ``displacement`` (δ of eq 1, m, as 3-vectors) and cell data
  ``axial_force`` (N, tension positive) — with links also ``displacement_corrected``, the
  shape δ* after their optimal correction (eq 21, energy objective of eqs 22-27).
"""

from __future__ import annotations

from pathlib import Path

import meshio
import numpy as np

from .correction.direct import correct
from .errors import ModelError
from .model import DIRECTIONS, ROD_KINDS
from .statics import Statics

#: the forms a model can be exported to
EXPORT_FORMATS = ("opensees", "vtk")


def _links(model, links) -> tuple[str, ...]:
    """The chosen links, checked against the model (none: an empty tuple)."""
    links = tuple(links or ())
    model.rod_indices(links)                         # unknown rod: ModelError naming it
    if len(set(links)) != len(links):
        raise ModelError(f"{model.source}: an active link is named twice in {', '.join(links)}")
    return links


def _cases(model, case, case_name) -> dict[str, np.ndarray]:
    """``{name: force vector (n_nodes, dim)}``: every load case of the model when ``case`` is
    None, else that one (a name, a combination text or ``{case: factor}``)."""
    if case is None:
        names = model.load_names
        return {n: model.load_vector(n).reshape(model.n_nodes, model.dim) for n in names}
    name = case_name or (case if isinstance(case, str) else "+".join(case))
    return {name: model.case_vector(case).reshape(model.n_nodes, model.dim)}


def opensees_script(model, case=None, links=None, case_name=None) -> str:
    """The text of an OpenSeesPy script for ``model`` (see the module): every load case, or
    the one ``case`` (a name, a combination such as ``"1.2*dead+1.5*wind"``, or
    ``{case: factor}``, shown as ``case_name``); ``links`` listed as the active links."""
    links = _links(model, links)
    cases = _cases(model, case, case_name)
    tags = {n: k + 1 for k, n in enumerate(model.node_ids)}
    nodes = "\n".join(f"    {n!r}: ({tags[n]}, {model.coords[k].tolist()!r}),"
                      for k, n in enumerate(model.node_ids))
    rods = "\n".join(
        f"    {r!r}: ({i + 1}, {model.node_ids[a]!r}, {model.node_ids[b]!r}, "
        f"{float(model.E[i])!r}, {float(model.A[i])!r}),  # {model.kind[i]}"
        for i, (r, (a, b)) in enumerate(zip(model.rod_ids, model.rod_nodes)))
    supports = "\n".join(f"    {n!r}: {model.fixed[k].astype(int).tolist()!r},"
                         for k, n in enumerate(model.node_ids) if model.fixed[k].any())
    loads = "\n".join(
        f"    {name!r}: {{" + ", ".join(f"{model.node_ids[k]!r}: {F[k].tolist()!r}"
                                        for k in np.flatnonzero(np.any(F != 0, axis=1))) + "},"
        for name, F in cases.items())
    return _SCRIPT.format(name=model.name, source=model.source, dim=model.dim, nodes=nodes,
                          rods=rods, supports=supports, loads=loads, links=list(links),
                          axes=DIRECTIONS[:model.dim])


_SCRIPT = '''"""OpenSeesPy model of {name!r} (written by `vgt export` from {source}).

Linear statics of every case in CASES; prints {{"cases": {{case: {{"displacements": {{node:
[..]}}, "axial_forces": {{rod: N}}}}}}}} as JSON, the form of `vgt static --json`. SI units:
m, N, Pa, m^2. Self-weight is lumped at the rod ends as nodal forces.
"""

import json

import openseespy.opensees as ops

DIM = {dim}
#: node id: (tag, coordinates {axes})
NODES = {{
{nodes}
}}
#: rod id: (element tag, node a, node b, E, A)
RODS = {{
{rods}
}}
#: node id: fixed flags per direction ({axes})
SUPPORTS = {{
{supports}
}}
#: the active links chosen by vgt (trusses here like every other rod)
ACTIVE_LINKS = {links!r}
#: load case: {{node id: nodal force (N)}}
CASES = {{
{loads}
}}


def build():
    """The truss: nodes, supports, one Elastic material per modulus, Truss elements."""
    ops.wipe()
    ops.model("basic", "-ndm", DIM, "-ndf", DIM)
    for tag, xyz in NODES.values():
        ops.node(tag, *xyz)
    for node, flags in SUPPORTS.items():
        ops.fix(NODES[node][0], *flags)
    materials = {{}}
    for tag, a, b, E, A in RODS.values():
        if E not in materials:
            materials[E] = len(materials) + 1
            ops.uniaxialMaterial("Elastic", materials[E], E)
        ops.element("Truss", tag, NODES[a][0], NODES[b][0], A, materials[E])


def solve(case):
    """Linear static analysis of one case: displacements and axial forces."""
    build()
    ops.timeSeries("Linear", 1)
    ops.pattern("Plain", 1, 1)
    for node, force in CASES[case].items():
        ops.load(NODES[node][0], *force)
    ops.constraints("Plain")
    ops.numberer("RCM")
    ops.system("BandSPD")
    ops.algorithm("Linear")
    ops.integrator("LoadControl", 1.0)
    ops.analysis("Static")
    if ops.analyze(1) != 0:
        raise SystemExit(f"OpenSees: the analysis of {{case!r}} failed")
    return {{"displacements": {{n: ops.nodeDisp(tag) for n, (tag, _) in NODES.items()}},
            "axial_forces": {{r: ops.eleResponse(tag, "axialForce")[0]
                             for r, (tag, *_) in RODS.items()}}}}


if __name__ == "__main__":
    print(json.dumps({{"cases": {{case: solve(case) for case in CASES}}}}, indent=1))
'''


def vtk_mesh(model, case=None, links=None) -> meshio.Mesh:
    """The model as a meshio mesh (see the module for the data arrays)."""
    links = _links(model, links)
    points = np.zeros((model.n_nodes, 3))
    points[:, :model.dim] = model.coords
    components = list(model.components)
    chosen = np.zeros(model.n_rods, dtype=np.int32)
    chosen[model.rod_indices(links)] = 1
    cell = {"kind": np.array([ROD_KINDS.index(k) for k in model.kind], dtype=np.int32),
            "component": np.array([components.index(c) if c is not None else -1
                                   for c in model.component], dtype=np.int32),
            "active_link": chosen, "E": model.E.astype(float), "A": model.A.astype(float)}
    point = {"supported": model.fixed.sum(axis=1).astype(np.int32)}
    if case is not None:
        statics = Statics(model)
        delta = statics.displacements(case)
        point["displacement"] = _vectors(model, delta)
        cell["axial_force"] = statics.axial_forces(delta)
        if links:
            fixed = correct(statics, case, links, objective="energy")
            point["displacement_corrected"] = _vectors(model, fixed.corrected)
    return meshio.Mesh(points, [("line", model.rod_nodes.astype(np.int64))],
                       point_data=point, cell_data={k: [v] for k, v in cell.items()})


def _vectors(model, values: np.ndarray) -> np.ndarray:
    """A length-N vector as (n_nodes, 3) rows (z = 0 for a planar model)."""
    out = np.zeros((model.n_nodes, 3))
    out[:, :model.dim] = np.asarray(values).reshape(model.n_nodes, model.dim)
    return out


def write_vtk(model, path, case=None, links=None) -> Path:
    """Write :func:`vtk_mesh` to ``path`` (``.vtu`` XML, or ``.vtk`` legacy, by suffix)."""
    path = Path(path)
    if path.suffix.lower() not in (".vtu", ".vtk"):
        raise ModelError(f"{path}: a VTK file must end in .vtu (or .vtk)")
    mesh = vtk_mesh(model, case, links)
    try:
        meshio.write(path, mesh, file_format="vtu" if path.suffix.lower() == ".vtu" else "vtk")
    except OSError as exc:
        raise ModelError(f"{path}: cannot write ({exc.strerror})") from None
    return path


def export_model(model, path, to: str, case=None, links=None, case_name=None) -> Path:
    """Write ``model`` to ``path`` as ``to`` = ``"opensees"`` (a script) or ``"vtk"``."""
    if to not in EXPORT_FORMATS:
        raise ModelError(f"unknown export form {to!r} (use {', '.join(EXPORT_FORMATS)})")
    if to == "vtk":
        return write_vtk(model, path, case, links)
    path = Path(path)
    text = opensees_script(model, case, links, case_name)
    try:
        path.write_text(text, encoding="utf-8")
    except OSError as exc:
        raise ModelError(f"{path}: cannot write ({exc.strerror})") from None
    return path
