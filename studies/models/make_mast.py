"""Write ``mast12.toml``: a 12-bay 3D lattice mast with thermal, fabrication and tip loads.

The lattice is :func:`vgtexamples.models.mast_model` (one 1 m × 1 m cell per level, 1 m bays,
steel rods of 1e-4 m², the base pinned): 52 nodes, 204 rods. Added here:

* ``alpha`` = 1.2e-5 1/K (steel) for every rod;
* groups: ``sun_side`` — every rod in the +x face (both ends at x = 1 m: legs, ring members
  and face diagonals), the face the sun shines on; ``legs`` — the four vertical lines;
* load cases: ``tip`` — 1 kN sideways (+y) at each of the four top nodes; ``sun`` — the
  sun-side face 40 K warmer than the rest of the mast, which is 5 K warmer than at assembly;
  ``fabrication`` — random, independent length errors of 50 µm (one standard deviation) on
  every rod, 100 µm on the legs;
* precision points: the four top nodes (x, y, z), the tip whose position matters.

Run ``python studies/models/make_mast.py`` from the repository root; edit the parameters
below, not the generated TOML.
"""

from pathlib import Path

import numpy as np

from vgtcore.model import model_from_dict, model_to_dict
from vgtexamples.models import mast_model

BAYS, WIDTH = 12, 1.0
ALPHA = 1.2e-5              # 1/K
SUN, AMBIENT = 40.0, 5.0    # K: the sun-side face above the rest, the rest above assembly
SIGMA, SIGMA_LEGS = 50e-6, 100e-6   # m
TIP_FORCE = 1e3             # N per top node, +y
OUT = Path(__file__).with_name("mast12.toml")


def mast_dict() -> dict:
    model = mast_model(BAYS, cells=1)
    d = model_to_dict(model)
    d["name"] = "mast12"
    d["description"] = ("12-bay 3D lattice mast: sun-side heating, random fabrication errors "
                        "and a tip load (written by studies/models/make_mast.py)")
    coords = model.coords
    ends = model.rod_nodes
    on_face = np.all(np.isclose(coords[ends, 0], WIDTH), axis=1)
    vertical = np.all(np.isclose(coords[ends[:, 0], :2], coords[ends[:, 1], :2]), axis=1)
    for rod in d["rods"]:
        rod["alpha"] = ALPHA
        rod.pop("density", None)
    d["groups"] = {"sun_side": [model.rod_ids[i] for i in np.flatnonzero(on_face)],
                   "legs": [model.rod_ids[i] for i in np.flatnonzero(vertical)]}
    top = [model.node_ids[i] for i in np.flatnonzero(np.isclose(coords[:, 2], coords[:, 2].max()))]
    d["loads"] = [
        {"name": "tip", "forces": {n: [0.0, TIP_FORCE, 0.0] for n in top}},
        {"name": "sun", "temperature": {"sun_side": SUN + AMBIENT, "default": AMBIENT}},
        {"name": "fabrication", "kind": "random",
         "length_sigma": {"legs": SIGMA_LEGS, "default": SIGMA}},
    ]
    d["precision_points"] = [{"node": n} for n in top]
    return d


def toml_text(d: dict) -> str:
    """The model as TOML (the few shapes this model has)."""
    val = lambda x: (f'"{x}"' if isinstance(x, str) else repr(float(x)) if isinstance(x, float)  # noqa: E731
                     else "[" + ", ".join(val(v) for v in x) + "]" if isinstance(x, list)
                     else "{ " + ", ".join(f"{k} = {val(v)}" for k, v in x.items()) + " }"
                     if isinstance(x, dict) else str(x))
    lines = [f"name = {val(d['name'])}", f"dim = {d['dim']}",
             f"description = {val(d['description'])}", "", "[nodes]"]
    lines += [f"{n} = {val(x)}" for n, x in d["nodes"].items()]
    lines += ["", "[supports]"] + [f"{n} = {val(x)}" for n, x in d["supports"].items()]
    lines += ["", "[groups]"] + [f"{g} = {val(r)}" for g, r in d["groups"].items()]
    for rod in d["rods"]:
        lines += ["", "[[rods]]"] + [f"{k} = {val(v)}" for k, v in rod.items()]
    for case in d["loads"]:
        lines += ["", "[[loads]]"] + [f"{k} = {val(v)}" for k, v in case.items()]
    for p in d["precision_points"]:
        lines += ["", "[[precision_points]]"] + [f"{k} = {val(v)}" for k, v in p.items()]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    data = mast_dict()
    model_from_dict(data, source=str(OUT))            # the model it writes is valid
    OUT.write_text(toml_text(data), encoding="utf-8")
    print(f"wrote {OUT}")
