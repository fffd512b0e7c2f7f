"""Export of a model to other programs: an OpenSeesPy script, a VTK file for ParaView.

* :func:`opensees_script` — a Python script that builds the truss in OpenSeesPy (``Truss``
  elements on ``Elastic`` materials, the supports as ``fix``) and runs the linear statics of
  eq 1 for each load case, then prints the displacements and axial forces as JSON, in the
  form of ``vgt static --json`` (one entry per case under ``"cases"``). Forces are nodal
  loads; a case with gravity has its self-weight lumped at the rod ends (half of
  ``density · A · l · g`` at each end, :meth:`~vgtcore.model.Model.load_vector`), as vgt
  does. Initial strains (temperatures, length errors, :mod:`vgtcore.initial_strain`) are
  initial strains in OpenSees too: a strained rod's ``Elastic`` material is wrapped in an
  ``InitStrainMaterial`` of strain ``−e⁰/L`` (OpenSees' stress is ``E (ε + ε₀)``, vgt's force
  ``N = k (elongation − e⁰)``), so the axial forces are vgt's and not those of an equivalent
  nodal load; as that material belongs to one case, the script rebuilds the model for each
  case. Random cases have no place in OpenSees' static analysis: exporting every case skips
  them (named in a :class:`RandomCasesSkipped` warning and a comment of the script), asking
  for one, alone or in a combination, is refused. The chosen active links are listed in
  ``ACTIVE_LINKS`` (OpenSees has no such element: they are trusses like the others).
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

import warnings
from collections.abc import Mapping
from dataclasses import replace
from pathlib import Path

import meshio
import numpy as np

from .correction.direct import correct
from .errors import ModelError
from .model import DIRECTIONS, ROD_KINDS, parse_combination
from .statics import Statics

#: the forms a model can be exported to
EXPORT_FORMATS = ("opensees", "vtk")


class RandomCasesSkipped(UserWarning):
    """An OpenSees script of every load case leaves the model's random cases out."""


def _links(model, links) -> tuple[str, ...]:
    """The chosen links, checked against the model (none: an empty tuple)."""
    links = tuple(links or ())
    model.rod_indices(links)                         # unknown rod: ModelError naming it
    if len(set(links)) != len(links):
        raise ModelError(f"{model.source}: an active link is named twice in {', '.join(links)}")
    return links


def opensees_cases(model, case=None, case_name=None) -> tuple[dict, tuple[str, ...]]:
    """``({name: {case: factor}}, skipped)``: the cases an OpenSees script of ``model`` holds
    and the random cases it leaves out. ``case`` None: every fixed case (the random ones
    skipped); else a case name, a combination text or ``{case: factor}`` (shown as
    ``case_name``), or a list of names and texts. A requested case that is random, or a
    combination holding one, is a :class:`ModelError`."""
    if case is None:
        return ({c.name: {c.name: 1.0} for c in model.loads if not c.random},
                tuple(c.name for c in model.loads if c.random))
    specs = [case] if isinstance(case, (str, Mapping)) else list(case)
    out = {}
    for spec in specs:
        name = case_name or (spec if isinstance(spec, str) else "+".join(spec))
        cases = parse_combination(model, spec)
        _refuse_random(model, name, cases)
        out[name] = cases
    return out, ()


def _refuse_random(model, name: str, cases: dict) -> None:
    """A :class:`ModelError` when the combination ``cases`` (shown as ``name``) holds a
    random case: OpenSees has no random load, and its fixed part alone is not what was asked."""
    random = [c for c in cases if model.load_case(c).random]
    if not random:
        return
    why = "OpenSees' static analysis has no random loads"
    if len(cases) == 1 and name in cases:
        raise ModelError(f"{model.source}: load case {name!r} is random: {why} (vgt static "
                         f"--case {name} gives its standard deviations)")
    fixed = [c for c in cases if c not in random]
    which = ("case " if len(random) == 1 else "cases ") + ", ".join(map(repr, random))
    if not fixed:
        raise ModelError(f"{model.source}: load combination {name!r} holds only the random "
                         f"{which}: {why}")
    raise ModelError(f"{model.source}: load combination {name!r} holds the random {which}: "
                     f"{why}, so the combination is refused rather than exported without "
                     f"{'it' if len(random) == 1 else 'them'} (ask for its fixed part alone)")


def _opensees_loads(model, cases: dict) -> tuple[np.ndarray, np.ndarray]:
    """The nodal forces (n_nodes, dim) — forces and self-weight, without the initial
    strains' equivalent load — and the initial strains ``−e⁰/L`` (b,) of ``{case: factor}``."""
    bare = replace(model, loads=tuple(
        c if c.random else replace(c, temperature=None, length_errors=None)
        for c in model.loads))
    forces = bare.load_combination(cases).reshape(model.n_nodes, model.dim)
    return forces, -model.free_elongations(cases) / model.lengths


def opensees_script(model, case=None, links=None, case_name=None) -> str:
    """The text of an OpenSeesPy script for ``model`` (see the module): every fixed load
    case (warning :class:`RandomCasesSkipped` when random ones are left out), or ``case`` —
    a name, a combination such as ``"1.2*dead+1.5*wind"``, or ``{case: factor}``, shown as
    ``case_name``, or a list of names and combinations; ``links`` listed as the active links."""
    links = _links(model, links)
    cases, skipped = opensees_cases(model, case, case_name)
    if skipped:
        warnings.warn(RandomCasesSkipped(
            f"{model.source}: {_random_names(skipped)} not exported: OpenSees' static "
            f"analysis has no random loads (vgt static --case NAME gives a random case's "
            f"standard deviations)"), stacklevel=2)
    tags = {n: k + 1 for k, n in enumerate(model.node_ids)}
    nodes = "\n".join(f"    {n!r}: ({tags[n]}, {model.coords[k].tolist()!r}),"
                      for k, n in enumerate(model.node_ids))
    rods = "\n".join(
        f"    {r!r}: ({i + 1}, {model.node_ids[a]!r}, {model.node_ids[b]!r}, "
        f"{float(model.E[i])!r}, {float(model.A[i])!r}),  # {model.kind[i]}"
        for i, (r, (a, b)) in enumerate(zip(model.rod_ids, model.rod_nodes)))
    supports = "\n".join(f"    {n!r}: {model.fixed[k].astype(int).tolist()!r},"
                         for k, n in enumerate(model.node_ids) if model.fixed[k].any())
    loads = []
    for name, combination in cases.items():
        F, strain = _opensees_loads(model, combination)
        forces = ", ".join(f"{model.node_ids[k]!r}: {F[k].tolist()!r}"
                           for k in np.flatnonzero(np.any(F != 0, axis=1)))
        strains = ", ".join(f"{model.rod_ids[i]!r}: {float(strain[i])!r}"
                            for i in np.flatnonzero(strain))
        loads.append(f"    {name!r}: {{\n        'forces': {{{forces}}},\n"
                     f"        'initial_strains': {{{strains}}},\n    }},")
    note = "" if not skipped else (
        f"# not exported: the {_random_names(skipped)} (OpenSees' static analysis has no\n"
        f"# random loads; `vgt static --case NAME` gives a random case's standard deviations)\n")
    return _SCRIPT.format(name=model.name, source=model.source, dim=model.dim, nodes=nodes,
                          rods=rods, supports=supports, loads="\n".join(loads), note=note,
                          links=list(links), axes=DIRECTIONS[:model.dim])


def _random_names(names) -> str:
    """"random load case 'a'" or "random load cases 'a', 'b'"."""
    return ("random load case " if len(names) == 1 else "random load cases ") + \
        ", ".join(map(repr, names))


_SCRIPT = '''"""OpenSeesPy model of {name!r} (written by `vgt export` from {source}).

Linear statics of every case in CASES; prints {{"cases": {{case: {{"displacements": {{node:
[..]}}, "axial_forces": {{rod: N}}}}}}}} as JSON on stdout, the form of `vgt static --json`
(OpenSees' own messages go to stderr). SI units: m, N, Pa, m^2. Self-weight is lumped at the
rod ends as nodal forces. Temperatures and length errors are initial strains: the rod's
Elastic material wrapped in an InitStrainMaterial, so the model is rebuilt for each case.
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
{note}#: load case: {{"forces": {{node id: nodal force (N)}}, "initial_strains": {{rod id: strain}}}}
#: (initial strain -e0/L of a rod whose free elongation is e0: a rod heated by dT has
#: -alpha dT, a rod made dL too long -dL/L; the axial force is E A (strain + initial strain))
CASES = {{
{loads}
}}


def build(case):
    """The truss of one case: nodes, supports, one Elastic material per modulus, Truss
    elements; a rod the case strains gets its Elastic material wrapped in an
    InitStrainMaterial of its own."""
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
    strains = CASES[case]["initial_strains"]
    for rod, (tag, a, b, E, A) in RODS.items():
        material = materials[E]
        if rod in strains:
            material = len(materials) + tag
            ops.uniaxialMaterial("InitStrainMaterial", material, materials[E], strains[rod])
        ops.element("Truss", tag, NODES[a][0], NODES[b][0], A, material)


def solve(case):
    """Linear static analysis of one case: displacements and axial forces."""
    build(case)
    ops.timeSeries("Linear", 1)
    ops.pattern("Plain", 1, 1)
    for node, force in CASES[case]["forces"].items():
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
    """Write ``model`` to ``path`` as ``to`` = ``"opensees"`` (a script; ``case`` as
    :func:`opensees_script` takes it) or ``"vtk"`` (one ``case`` or none)."""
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
