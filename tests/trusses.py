"""Small truss models built in code for the tests (independent of the bundled model files)."""

import importlib.util
import sys
from pathlib import Path

import numpy as np

from vgtcore import model_from_dict


def warren(bays=4, height=0.1, width=0.1, components=False, extra_diagonals=True, loads=None):
    """A planar Pratt/Warren-like truss, pin at b0 and roller at the far end.

    With ``extra_diagonals`` every bay is cross-braced (statically indeterminate); with
    ``components`` the bays are split into two components c1 and c2 sharing the middle vertical's nodes.
    """
    nodes = {}
    for i in range(bays + 1):
        nodes[f"b{i}"] = [i * width, 0.0]
        nodes[f"t{i}"] = [i * width, height]
    rods = []
    for i in range(bays):
        rods += [{"id": f"B{i}", "nodes": [f"b{i}", f"b{i+1}"]},
                 {"id": f"T{i}", "nodes": [f"t{i}", f"t{i+1}"]},
                 {"id": f"D{i}", "nodes": [f"b{i}", f"t{i+1}"]}]
        if extra_diagonals:
            rods.append({"id": f"X{i}", "nodes": [f"t{i}", f"b{i+1}"]})
    for i in range(bays + 1):
        rods.append({"id": f"V{i}", "nodes": [f"b{i}", f"t{i}"]})
    if components:
        half = bays // 2
        for r in rods:
            bay = int(r["id"][1:])
            in_first = bay < half or (r["id"][0] == "V" and bay == half)
            r["component"] = "c1" if in_first else "c2"
    if loads is None:
        loads = [{"name": "F1", "forces": {f"t{bays // 2}": [0.0, -1e4]}},
                 {"name": "F2", "forces": {"t1": [3e3, -5e4]}}]
    return model_from_dict({
        "name": "warren-test", "dim": 2, "defaults": {"E": 2.1e11, "A": 1e-5},
        "nodes": nodes, "rods": rods,
        "supports": {"b0": ["x", "y"], f"b{bays}": ["y"]},
        "loads": loads,
        "precision_points": [{"node": f"b{bays // 2}"},
                             {"node": f"t{bays}", "dofs": ["y"], "weight": 2.0}],
    }, source="warren-test")


def tower3d(levels=2, seed=0):
    """A small braced 3D tower on a triangular base (statically indeterminate), random loads."""
    rng = np.random.default_rng(seed)
    nodes, rods = {}, []
    for k in range(levels + 1):
        for j in range(3):
            a = 2 * np.pi * j / 3 + 0.2 * k
            nodes[f"n{k}{j}"] = [np.cos(a), np.sin(a), 1.0 * k]
    for k in range(levels + 1):
        for j in range(3):
            if k > 0:
                rods.append({"id": f"r{k}{j}", "nodes": [f"n{k}{j}", f"n{k}{(j + 1) % 3}"],
                             "component": f"c{k}"})
    for k in range(levels):
        for j in range(3):
            comp = f"c{k + 1}"
            rods.append({"id": f"v{k}{j}", "nodes": [f"n{k}{j}", f"n{k+1}{j}"], "component": comp})
            rods.append({"id": f"d{k}{j}", "nodes": [f"n{k}{j}", f"n{k+1}{(j + 1) % 3}"],
                         "component": comp})
            rods.append({"id": f"e{k}{j}", "nodes": [f"n{k}{j}", f"n{k+1}{(j + 2) % 3}"],
                         "component": comp})
    top = levels
    loads = [{"name": f"L{i}", "forces": {f"n{top}{j}": (rng.normal(size=3) * 1e3).tolist()
                                          for j in range(3)}} for i in range(2)]
    return model_from_dict({
        "name": "tower-test", "dim": 3, "defaults": {"E": 7e10, "A": 2e-4},
        "nodes": nodes, "rods": rods,
        "supports": {f"n0{j}": ["x", "y", "z"] for j in range(3)},
        "loads": loads,
        "precision_points": [{"node": f"n{top}0"}, {"node": f"n{top}1", "dofs": ["z"]}],
    }, source="tower-test")


BENCHMARKS = Path(__file__).resolve().parents[1] / "studies" / "benchmarks"


def benchmark_module(name: str):
    """Import ``studies/benchmarks/<name>.py`` (shared model generators and configurations)."""
    if name not in sys.modules:
        spec = importlib.util.spec_from_file_location(name, BENCHMARKS / f"{name}.py")
        sys.modules[name] = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(sys.modules[name])
    return sys.modules[name]
