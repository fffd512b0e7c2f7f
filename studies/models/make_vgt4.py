"""Write ``vgt4.toml`` and ``vgt4_reduced.toml``: the four-component arm of the paper's Figs. 2-3.

Run from anywhere: ``python studies/models/make_vgt4.py`` (rewrites both files beside it).
The layout (see README.md in this folder for why it looks like this):

* four components c1..c4 in series, each a "fish-belly" truss: a straight chord on the arm's
  axis from its proximal hinge L to its distal hinge R, divided into ``PANELS[e]`` panels of
  ``PANEL`` m; below it a belly chord that drops linearly from L to the bracket node S_e
  (depth ``DEPTH[e]`` under chord node ``PEAK[e]``) and rises back to R; a vertical at every
  inner chord node and one diagonal in every inner panel (Pratt-like, falling towards S_e);
  the end panels are triangles. ``XBRACED`` panels get the second diagonal (the 5 redundant
  rods that bring 88 rods of four minimally rigid trusses to the paper's 93);
* hinges are shared nodes: A0 (base, pinned, belongs to c1), J1, J2, J3; the tip is TIP;
* actuator a1 runs from the pinned base node G to S1, actuator a_e (e = 2..4) from S_{e-1}
  to S_e, i.e. under the joint, on the concave side of the downward-curling arm;
* the reduced model keeps A0, G, J1..J3, TIP and S1..S4 (10 nodes) with one triangle
  (L, R, S_e) of rods per component and the same four actuators (16 rods).

48 nodes, 97 rods (93 component rods + 4 actuators), 12 named active-link candidates.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent

PANEL = 0.5                              # m, chord panel length
PANELS = {"c1": 8, "c2": 7, "c3": 6, "c4": 4}
PEAK = {"c1": 4, "c2": 4, "c3": 3, "c4": 2}             # chord node above the bracket S_e
DEPTH = {"c1": 0.95, "c2": 0.9, "c3": 0.7, "c4": 0.47}   # m, belly depth at S_e
AXIS_DEG = {"c1": 55.0, "c2": 25.0, "c3": -5.0, "c4": -35.0}  # axis direction L -> R
XBRACED = {"c1": (2, 3), "c2": (2,), "c3": (2,), "c4": (2,)}  # panels with both diagonals
ACTIVE_PANEL = 2                         # chords and diagonal of this panel: active links
BASE_ARM = 1.2                           # m, |A0 G|, G at 90 deg from A0->S1 (belly side)
STROKE = 0.20                            # actuator min/max: (1 -+ STROKE) * nominal length
HINGES = ["A0", "J1", "J2", "J3", "TIP"]
E, A_ROD, A_ACT, DENSITY = 2.1e11, 1.0e-4, 5.0e-4, 7850.0
TIP_FORCE = 1.0e3                        # N


def _rot(deg: float) -> np.ndarray:
    t = math.radians(deg)
    return np.array([[math.cos(t), -math.sin(t)], [math.sin(t), math.cos(t)]])


def component(name: str, L: str, R: str, origin: np.ndarray):
    """Nodes (id -> global xy) and rods (dicts) of one component, hinges L (at origin) and R."""
    m, k, H = PANELS[name], PEAK[name], DEPTH[name]
    Q = _rot(AXIS_DEG[name])
    depth = [H * (j / k if j <= k else (m - j) / (m - k)) for j in range(m + 1)]
    top = [L] + [f"{name}t{j}" for j in range(1, m)] + [R]
    belly = [L] + [(f"S{name[1]}" if j == k else f"{name}b{j}") for j in range(1, m)] + [R]
    nodes = {}
    for j in range(1, m):
        nodes[top[j]] = origin + Q @ np.array([j * PANEL, 0.0])
        nodes[belly[j]] = origin + Q @ np.array([j * PANEL, -depth[j]])
    nodes[R] = origin + Q @ np.array([m * PANEL, 0.0])
    rods = []
    for j in range(1, m + 1):                       # panel j between chord nodes j-1 and j
        rods.append((f"{name}_t{j}", top[j - 1], top[j]))
        rods.append((f"{name}_b{j}", belly[j - 1], belly[j]))
    for j in range(1, m):
        rods.append((f"{name}_v{j}", top[j], belly[j]))
    for j in range(2, m):                           # inner panels only
        falling = (top[j - 1], belly[j]) if j <= k else (belly[j - 1], top[j])
        rising = (belly[j - 1], top[j]) if j <= k else (top[j - 1], belly[j])
        rods.append((f"{name}_d{j}", *falling))
        if j in XBRACED[name]:
            rods.append((f"{name}_x{j}", *rising))
    return nodes, [{"id": r, "nodes": [a, b], "component": name} for r, a, b in rods]


def build():
    """(full, reduced, active links) in the file format of vgtcore.model."""
    names = list(PANELS)
    nodes = {"A0": np.zeros(2)}
    rods = []
    for e, name in enumerate(names):
        n, r = component(name, HINGES[e], HINGES[e + 1], nodes[HINGES[e]])
        nodes.update(n)
        rods += r
    s1 = nodes["S1"] / np.linalg.norm(nodes["S1"])
    nodes["G"] = BASE_ARM * (_rot(-90.0) @ s1)
    nodes = {k: [round(float(x), 6) for x in v] for k, v in nodes.items()}
    order = ["A0", "G"] + [k for k in nodes if k not in ("A0", "G")]
    nodes = {k: nodes[k] for k in order}

    brackets = ["G"] + [f"S{e + 1}" for e in range(4)]
    actuators = []
    for e in range(4):
        a, b = brackets[e], brackets[e + 1]
        length = math.dist(nodes[a], nodes[b])
        actuators.append({"id": f"a{e + 1}", "nodes": [a, b], "kind": "actuator", "A": A_ACT,
                          "min_length": round((1 - STROKE) * length, 3),
                          "max_length": round((1 + STROKE) * length, 3)})
    active = [f"{c}_{f}{ACTIVE_PANEL}" for c in names for f in "tbd"]
    common = {"dim": 2, "defaults": {"E": E, "A": A_ROD, "density": DENSITY},
              "supports": {"A0": ["x", "y"], "G": ["x", "y"]},
              "precision_points": [{"node": "TIP", "dofs": ["x", "y"], "weight": 1.0}]}
    full = {"name": "vgt4", **common, "nodes": nodes, "rods": rods + actuators,
            "loads": [{"name": "tip_down", "forces": {"TIP": [0.0, -TIP_FORCE]}},
                      {"name": "tip_side", "forces": {"TIP": [TIP_FORCE, 0.0]}},
                      {"name": "self_weight", "gravity": [0.0, -9.81]}]}
    ref = ["A0", "G", "J1", "J2", "J3", "TIP", "S1", "S2", "S3", "S4"]
    tri = []
    for e, name in enumerate(names):
        L, R, S = HINGES[e], HINGES[e + 1], f"S{e + 1}"
        tri += [{"id": f"{name}_LR", "nodes": [L, R], "component": name},
                {"id": f"{name}_LS", "nodes": [L, S], "component": name},
                {"id": f"{name}_RS", "nodes": [R, S], "component": name}]
    reduced = {"name": "vgt4_reduced", **common, "nodes": {k: nodes[k] for k in ref},
               "rods": tri + actuators, "loads": []}
    return full, reduced, active


# -- writing (stdlib reads TOML but does not write it) -------------------------------------

def _value(v) -> str:
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, float):
        return f"{v:.6g}" if abs(v) >= 1e6 else repr(v)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(type(v))


def to_toml(d: dict, header: str, description: str) -> str:
    lines = [header.rstrip(), "", f"name = {_value(d['name'])}", f"dim = {d['dim']}",
             f'description = """\n{description.strip()}\n"""',
             f"defaults = {_value(d['defaults'])}", "", "# nodes, m"]
    lines += [f"nodes.{k} = {_value(v)}" for k, v in d["nodes"].items()]
    lines += ["", f"supports = {_value(d['supports'])}", "", "rods = ["]
    group = None
    for rod in d["rods"]:
        g = rod.get("component", "actuators")
        if g != group:
            lines.append(f"  # {g}")
            group = g
        lines.append(f"  {_value(rod)},")
    lines.append("]")
    if d["loads"]:
        lines += ["", "loads = ["] + [f"  {_value(c)}," for c in d["loads"]] + ["]"]
    lines += ["", "precision_points = ["]
    lines += [f"  {_value(p)}," for p in d["precision_points"]] + ["]", ""]
    return "\n".join(lines)


def main():
    full, reduced, active = build()
    n_act = sum(r.get("kind") == "actuator" for r in full["rods"])
    full_desc = (
        f"Open-loop planar VGT of the paper's Fig. 2: four fish-belly truss components c1..c4 "
        f"in series, hinged at A0 (pinned base), J1, J2, J3; tip TIP. {len(full['nodes'])} "
        f"nodes, {len(full['rods'])} rods of which {n_act} actuators a1..a4 (a1: base node G "
        f"to S1, a_e: S_(e-1) to S_e under joint e). The 12 rods meant as active links "
        f"(chords and diagonal of panel {ACTIVE_PANEL} of each component): {', '.join(active)}. "
        f"Generated by make_vgt4.py; reduced model: vgt4_reduced.toml.")
    red_desc = (
        "Reduced model (paper Fig. 3) of vgt4.toml for the position problems: the reference "
        "points A0, G, J1, J2, J3, TIP, S1..S4 (ids and coordinates of the full model), one rod "
        "triangle (L, R, S_e) per component, the same actuators a1..a4 and supports. "
        "10 nodes, 20 DOF, 16 rods (12 + 4 actuators). Generated by make_vgt4.py.")
    header = "# Generated by studies/models/make_vgt4.py -- edit that script, not this file."
    (HERE / "vgt4.toml").write_text(to_toml(full, header, full_desc), encoding="utf-8")
    (HERE / "vgt4_reduced.toml").write_text(to_toml(reduced, header, red_desc),
                                            encoding="utf-8")


if __name__ == "__main__":
    main()
