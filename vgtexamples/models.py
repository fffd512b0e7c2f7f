"""Example models built in code: the shared generators of the tests and the benchmarks.

* :func:`warren` — a planar cross-braced Pratt/Warren truss, optionally in two components;
* :func:`tower3d` — a small braced 3D tower on a triangular base with random top loads;
* :func:`mast_model` (with :func:`mast_arrays`, :func:`mast_supports_and_loads`) — the
  parametric 3D lattice mast of the scaling benchmarks;
* :func:`vgt4_configurations` — twelve placed configurations of the four-component VGT;
* :func:`fourbar`, :func:`platform` — small mechanisms whose positions have closed forms
  (:func:`circle_intersection`, :func:`side_of`), for the kinematics and position tests.
* :func:`tilting_mast` — a planar mast on a platform of two actuators, whose worst
  configuration for the best pair of links lies between the points of a 3 × 3 grid.

The lattice mast: the cross-section is a grid of ``cells × cells`` square cells of side
``width``; each bay of height ``height`` adds a level of (cells + 1)² nodes joined to the level
below by legs and by X bracing in every vertical cell face, a grid of ring members and one plan
diagonal per cell. The base nodes are pinned. With one cell a bay has 17 rods (4 legs, 4 ring
members, 8 face diagonals, 1 plan diagonal): 89 bays give 1513 rods. In general a bay has
(c+1)² + 6c(c+1) + c² rods for c cells (1921 for c = 15).
"""

from pathlib import Path

import numpy as np

from vgtcore.errors import ModelError
from vgtcore.model import load_model, model_from_arrays, model_from_dict, model_to_dict
from vgtcore.position import solve_direct
from vgtcore.reduced import ReducedPair

#: steel, and the rod area of the benchmarks
E_STEEL, AREA = 2.1e11, 1e-4

#: the bundled VGT model files read by :func:`vgt4_configurations` (``studies/models`` of the
#: repository this package is installed from, editable)
MODELS = Path(__file__).resolve().parents[1] / "studies" / "models"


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


def mast_arrays(bays: int, cells: int = 1, width: float = 1.0, height: float = 1.0):
    """Node coordinates (n, 3) and rod end indices (b, 2) of the mast."""
    m = cells + 1
    i, j = np.meshgrid(np.arange(m), np.arange(m), indexing="ij")
    grid = np.column_stack([i.ravel(), j.ravel()]) * width
    coords = np.column_stack([np.tile(grid, (bays + 1, 1)),
                              np.repeat(np.arange(bays + 1) * height, m * m)])
    node = lambda z, a, b: z * m * m + a * m + b  # noqa: E731
    z = np.arange(bays)[:, None, None]
    a, b = np.arange(m)[None, :, None], np.arange(m)[None, None, :]
    pairs = []

    def add(p, q, mask):
        p, q = np.broadcast_arrays(p, q)
        mask = np.broadcast_to(mask, p.shape)
        pairs.append(np.stack([p[mask], q[mask]], -1))

    everywhere = np.ones((1, m, m), dtype=bool)
    ai, bj = a < cells, b < cells
    add(node(z, a, b), node(z + 1, a, b), everywhere)                       # legs
    add(node(z + 1, a, b), node(z + 1, a + 1, b), ai & everywhere)          # ring, x
    add(node(z + 1, a, b), node(z + 1, a, b + 1), bj & everywhere)          # ring, y
    add(node(z, a, b), node(z + 1, a + 1, b), ai & everywhere)              # x faces
    add(node(z, a + 1, b), node(z + 1, a, b), ai & everywhere)
    add(node(z, a, b), node(z + 1, a, b + 1), bj & everywhere)              # y faces
    add(node(z, a, b + 1), node(z + 1, a, b), bj & everywhere)
    add(node(z + 1, a, b), node(z + 1, a + 1, b + 1), ai & bj)              # plan diagonals
    return coords, np.concatenate(pairs).astype(np.intp)


def mast_supports_and_loads(coords: np.ndarray, cells: int = 1, n_loads: int = 1, seed: int = 0):
    """``fixed`` (n, 3): the base level pinned; ``loads``: ``n_loads`` cases ``{"L1": (n, 3), ...}``
    of random forces (σ = 1 kN per component) on the top level."""
    per_level = (cells + 1) ** 2
    rng = np.random.default_rng(seed)
    F = np.zeros((n_loads,) + coords.shape)
    F[:, -per_level:, :] = rng.normal(size=(n_loads, per_level, 3)) * 1e3
    fixed = np.zeros(coords.shape, dtype=bool)
    fixed[:per_level] = True
    return fixed, {f"L{k + 1}": F[k] for k in range(n_loads)}


def mast_model(bays: int, cells: int = 1, n_loads: int = 1, seed: int = 0, E=E_STEEL, A=AREA):
    """The mast as a vgt Model with ``n_loads`` random load cases on the top level."""
    coords, rods = mast_arrays(bays, cells)
    fixed, loads = mast_supports_and_loads(coords, cells, n_loads, seed)
    return model_from_arrays(coords, rods, E=E, A=A, fixed=fixed, density=7850.0, loads=loads,
                             name=f"mast-{bays}x{cells}")


def vgt4_configurations():
    """Twelve placed configurations of the four-component VGT: ``(full model, {name: full
    model at that configuration})``.

    Reads the repository's model files ``studies/models/vgt4_reduced.toml`` and
    ``studies/models/vgt4.toml`` (located from this package: ``<repository>/studies/models``,
    so it needs the source checkout, as the editable install is); raises :class:`ModelError`
    when they are not there. The direct position problem (eqs 40-59) on the reduced model
    gives the nominal configuration, each actuator alone at its min and at its max stroke, all
    at min, and two mixed settings; the full model is then placed from each by its
    components' rigid transforms.
    """
    paths = [MODELS / "vgt4.toml", MODELS / "vgt4_reduced.toml"]
    missing = [str(p) for p in paths if not p.is_file()]
    if missing:
        raise ModelError(f"vgt4_configurations: model file(s) not found: {', '.join(missing)} "
                         f"(they come with the vgt repository, in studies/models)")
    full, reduced = (load_model(p) for p in paths)
    pair = ReducedPair(full, reduced)
    acts = [reduced.rod_ids[i] for i in reduced.rods_of_kind("actuator")]
    ends = {a: (reduced.min_length[reduced.rod_index(a)], reduced.max_length[reduced.rod_index(a)])
            for a in acts}
    settings = {"nominal": {}}
    for a in acts:
        settings[f"{a}_min"] = {a: ends[a][0]}
        settings[f"{a}_max"] = {a: ends[a][1]}
    settings["all_min"] = {a: ends[a][0] for a in acts}
    settings["a12_max_a34_min"] = {a: ends[a][0 if a in ("a3", "a4") else 1] for a in acts}
    settings["a12_min_a34_max"] = {a: ends[a][1 if a in ("a3", "a4") else 0] for a in acts}
    return full, {name: pair.place(solve_direct(reduced, s).x).model for name, s in settings.items()}


# -- small mechanisms with closed-form positions (kinematics and position tests) -----------

STEEL = {"E": 2.1e11, "A": 1e-4}


def circle_intersection(p, r1, q, r2, side):
    """Closed form: the point at distance r1 from p and r2 from q, left (+1) / right (-1) of p→q."""
    p, q = np.asarray(p, float), np.asarray(q, float)
    d = np.linalg.norm(q - p)
    a = (r1 ** 2 - r2 ** 2 + d ** 2) / (2 * d)
    e = (q - p) / d
    return p + a * e + side * np.sqrt(r1 ** 2 - a ** 2) * np.array([-e[1], e[0]])


def side_of(p, q, x):
    """+1 when x is left of the line p→q, -1 when right."""
    u, v = np.subtract(q, p), np.subtract(x, p)
    return float(np.sign(u[0] * v[1] - u[1] * v[0]))


FOURBAR = {"A": (0.0, 0.0), "D": (4.0, 0.0), "E": (-1.0, 2.5), "a": 1.5, "b": 3.5, "c": 2.5,
           "theta": np.radians(60.0)}


def fourbar(extra_rods=()):
    """Four-bar A-B-C-D (crank a, coupler b, rocker c) whose crank is driven by an actuator E-B."""
    f = FOURBAR
    B = np.add(f["A"], f["a"] * np.array([np.cos(f["theta"]), np.sin(f["theta"])]))
    C = circle_intersection(B, f["b"], f["D"], f["c"], +1)
    return model_from_dict({
        "name": "fourbar", "dim": 2, "defaults": STEEL,
        "nodes": {"A": list(f["A"]), "D": list(f["D"]), "E": list(f["E"]), "B": B.tolist(),
                  "C": C.tolist()},
        "rods": [{"id": "AB", "nodes": ["A", "B"]}, {"id": "BC", "nodes": ["B", "C"]},
                 {"id": "CD", "nodes": ["C", "D"]},
                 {"id": "act", "nodes": ["E", "B"], "kind": "actuator"}, *extra_rods],
        "supports": {n: ["x", "y"] for n in ("A", "D", "E")}}, source="fourbar")


def platform(drop_actuator=False):
    """3D 3-3 parallel platform (octahedron): legs t_i-g_i are actuators, t_i-g_(i+1) rods."""
    ang = 2 * np.pi * np.arange(3) / 3
    nodes = {f"g{i}": [np.cos(a), np.sin(a), 0.0] for i, a in enumerate(ang)}
    nodes.update({f"t{i}": [0.6 * np.cos(a + 0.5), 0.6 * np.sin(a + 0.5), 1.0]
                  for i, a in enumerate(ang)})
    rods = [{"id": f"top{i}", "nodes": [f"t{i}", f"t{(i + 1) % 3}"]} for i in range(3)]
    rods += [{"id": f"leg{i}", "nodes": [f"t{i}", f"g{(i + 1) % 3}"]} for i in range(3)]
    rods += [{"id": f"a{i}", "nodes": [f"t{i}", f"g{i}"], "kind": "actuator"}
             for i in range(3) if not (drop_actuator and i == 2)]
    return model_from_dict({"name": "platform", "dim": 3, "defaults": STEEL, "nodes": nodes,
                            "rods": rods,
                            "supports": {f"g{i}": ["x", "y", "z"] for i in range(3)}},
                           source="platform")
#: cross-sections (m²) of the tilting mast's rod groups (see :func:`tilting_mast`)
MAST_AREAS = {"base": 4.2e-4, "leg": 1.36e-5, "chord1": 2.2e-5, "diagonal1": 2.0e-4,
              "rung": 1.5e-4, "chord": 7.6e-5, "diagonal": 8.4e-6, "top": 5.6e-6}


def tilting_mast(a1=(0.90, 1.30), a2=(0.92, 1.30)):
    """A planar mast on a platform of two actuators (2 DOF, 19 candidate rods, 2 loads).

    A three-bay cross-braced mast (0.8 m wide, bays of 0.4 m, a top node T 0.2 m above the
    last bay) stands on its base rod B1-B2; three legs hold the base: the rigid ``leg``
    G3-B2 and the actuators ``a1`` G1-B1 and ``a2`` G2-B2 (strokes ``a1``, ``a2`` in m).
    Shortening both actuators folds the platform flat: with the default strokes the corner of
    short a1 and a2 cannot be assembled, two of the nine settings of a 3 × 3 grid over the
    strokes among them (a1 = 0.9 with a2 = 0.92 and 1.11). Loads at T: ``down_right``
    (160, −990) N and ``down_left`` (−280, −960) N. The cross-sections (:data:`MAST_AREAS`)
    make the leg, the lowest chords, the upper diagonals and the top rods soft; then the pair
    of links that is best on the 3 × 3 grid, ``leg`` + ``tr`` (β = 0.668 at worst there), is
    worst between the grid's points, near a1 = 1.0, a2 = 1.3 (β ≈ 0.717), while ``leg`` +
    ``tl``, second on the grid (0.681, at the grid corner a1 = 1.3, a2 = 0.92), is no worse
    anywhere: ``tests/workspace/test_refine.py`` shows it with a dense grid.
    """
    a = MAST_AREAS
    nodes = {"G1": [-1.0, 0.0], "G2": [1.0, 0.0], "G3": [0.17, 0.0],
             "B1": [-0.4, 0.97], "B2": [0.4, 0.97]}
    rods = [{"id": "base", "nodes": ["B1", "B2"], "A": a["base"]},
            {"id": "leg", "nodes": ["G3", "B2"], "A": a["leg"]}]
    below = ("B1", "B2")
    for k in range(1, 4):
        left, right = f"L{k}", f"R{k}"
        nodes[left], nodes[right] = [-0.4, 0.97 + 0.4 * k], [0.4, 0.97 + 0.4 * k]
        chord = a["chord1"] if k == 1 else a["chord"]
        diagonal = a["diagonal1"] if k == 1 else a["diagonal"]
        rods += [{"id": f"l{k}", "nodes": [below[0], left], "A": chord},
                 {"id": f"r{k}", "nodes": [below[1], right], "A": chord},
                 {"id": f"h{k}", "nodes": [left, right], "A": a["rung"]},
                 {"id": f"d{k}", "nodes": [below[0], right], "A": diagonal},
                 {"id": f"e{k}", "nodes": [below[1], left], "A": diagonal}]
        below = (left, right)
    nodes["T"] = [0.0, 0.97 + 1.2 + 0.2]
    rods += [{"id": "tl", "nodes": ["L3", "T"], "A": a["top"]},
             {"id": "tr", "nodes": ["R3", "T"], "A": a["top"]}]
    rods += [{"id": name, "nodes": ends, "kind": "actuator", "A": 5e-4,
              "min_length": stroke[0], "max_length": stroke[1]}
             for name, ends, stroke in (("a1", ["G1", "B1"], a1), ("a2", ["G2", "B2"], a2))]
    return model_from_dict({
        "name": "tilting_mast", "dim": 2, "defaults": {"E": E_STEEL, "A": 1e-4},
        "nodes": nodes, "rods": rods,
        "supports": {g: ["x", "y"] for g in ("G1", "G2", "G3")},
        "loads": [{"name": "down_right", "forces": {"T": [160.0, -990.0]}},
                  {"name": "down_left", "forces": {"T": [-280.0, -960.0]}}],
    }, source="tilting_mast")


# -- error sources on a given model --------------------------------------------------------

def with_errors(model, seed=0):
    """``model`` with alpha, a random case ``fab`` (length and temperature errors, by group
    and default) and a fixed case ``hot`` mixing its first load with temperatures and length
    errors (the error-source tests)."""
    d = model_to_dict(model)
    rng = np.random.default_rng(seed)
    rods = [r["id"] for r in d["rods"]]
    d.setdefault("defaults", {})["alpha"] = 1.2e-5
    d["groups"] = {"some": rods[1::3]}
    d["loads"].append({"name": "fab", "kind": "random",
                       "length_sigma": {"default": 1e-4, "some": 3e-4},
                       "temperature_sigma": {rods[0]: 8.0, rods[2]: 3.0}})
    d["loads"].append({"name": "hot", "forces": d["loads"][0]["forces"],
                       "temperature": {"some": 30.0},
                       "length_errors": {r: float(x) for r, x in
                                         zip(rods[::4], rng.normal(0, 2e-4, len(rods[::4])))}})
    return model_from_dict(d, source=model.source)


#: the load sets of the error-source tests on a :func:`with_errors` model ("F1": its first case)
ERROR_LOAD_SETS = {"fab": {"fab": 1.0}, "mix": {"F1": 0.5, "fab": 2.0}, "hot": {"hot": 1.0}}


def error_load_sets(model) -> dict:
    """:data:`ERROR_LOAD_SETS` on ``model``: the random set alone, mixed with its first load
    case, and the fixed thermal/fabrication case."""
    first = model.load_names[0]
    return {name: {(first if c == "F1" else c): f for c, f in spec.items()}
            for name, spec in ERROR_LOAD_SETS.items()}
