"""A model built in code: :class:`ModelBuilder` (``add_node``, ``add_rod``, ``support``,
``load_case``, ``precision_point``, then ``build``).

The builder collects the same keys a model file holds (``docs/model-format.md``) and
:meth:`ModelBuilder.build` validates them with the file reader
(:func:`~vgtcore.model.files.model_from_dict`): a model built in code is refused for exactly
the faults a file is refused for, with the same one-line
:class:`~vgtcore.errors.ModelError` naming the model, the item and the fault. A built model
is written back with :func:`~vgtcore.model.files.write_model` (TOML or JSON).

Example::

    b = ModelBuilder("bracket", dim=2, E=2.1e11, A=1e-4)
    b.add_node("A", 0, 0).add_node("B", 1, 0).add_node("C", 0, 1)
    b.add_rod("AB", "A", "B").add_rod("BC", "B", "C").add_rod("AC", "A", "C")
    b.support("A", "xy").support("C", "x")
    b.load_case("tip", forces={"B": [0, -1e3]})
    model = b.build()
"""

from __future__ import annotations

import copy

from ..errors import ModelError
from .files import model_from_dict
from .types import Model


class ModelBuilder:
    """Collects nodes, rods, supports, load cases and precision points; :meth:`build`
    returns the validated :class:`~vgtcore.model.types.Model`.

    ``E``, ``A``, ``density`` and ``stiffness`` given here are the ``[defaults]`` of the
    model (rods that give none take them), as are the member keys of the sign-off checks,
    ``fy``, ``I`` or ``radius`` and ``buckling_k`` (:mod:`vgtcore.model.members`). Each
    ``add_*`` method returns the builder, so calls can be chained.
    """

    def __init__(self, name: str, dim: int = 2, description: str = "", **defaults):
        self.name = name
        self._data = {"name": name, "dim": dim, "nodes": {}, "rods": [], "supports": {},
                      "loads": [], "precision_points": []}
        if description:
            self._data["description"] = description
        if defaults:
            self._data["defaults"] = dict(defaults)

    def _fail(self, message: str):
        raise ModelError(f"{self.name}: {message}")

    def add_node(self, node_id: str, *coords) -> ModelBuilder:
        """Node ``node_id`` at ``coords`` (m): ``add_node("A", 0.0, 1.0)`` or
        ``add_node("A", [0.0, 1.0])``."""
        if len(coords) == 1 and not isinstance(coords[0], (int, float)):
            coords = tuple(coords[0])
        if node_id in self._data["nodes"]:
            self._fail(f"node {node_id!r}: added twice")
        self._data["nodes"][node_id] = [_number(x) for x in coords]
        return self

    def add_rod(self, rod_id: str, node_a: str, node_b: str, kind: str = "rod",
                **properties) -> ModelBuilder:
        """Rod ``rod_id`` from ``node_a`` to ``node_b``; ``kind`` ``"rod"``, ``"actuator"`` or
        ``"spring"``; ``properties``: any of ``E``, ``A``, ``stiffness``, ``component``,
        ``density``, ``min_length``, ``max_length``, ``max_force``, ``max_stroke``, ``fy``,
        ``I`` or ``radius``, ``buckling_k`` (the keys of a ``[[rods]]`` entry)."""
        rod = {"id": rod_id, "nodes": [node_a, node_b], "kind": kind}
        rod.update({k: _number(v) if k != "component" else v for k, v in properties.items()})
        self._data["rods"].append(rod)
        return self

    def support(self, node_id: str, directions="xy") -> ModelBuilder:
        """Support ``node_id`` in ``directions``: a string of letters (``"xy"``) or a list."""
        letters = list(directions)
        self._data["supports"].setdefault(node_id, [])
        for d in letters:
            if d not in self._data["supports"][node_id]:
                self._data["supports"][node_id].append(d)
        return self

    def load_case(self, name: str, forces: dict | None = None, gravity=None) -> ModelBuilder:
        """Load case ``name``: nodal ``forces`` ``{node: [Fx, Fy(, Fz)]}`` (N) and/or a
        ``gravity`` vector (m/s²) for the self-weight."""
        case = {"name": name, "forces": {n: [_number(x) for x in f]
                                         for n, f in (forces or {}).items()}}
        if gravity is not None:
            case["gravity"] = [_number(x) for x in gravity]
        self._data["loads"].append(case)
        return self

    def precision_point(self, node_id: str, dofs=None, weight: float = 1.0) -> ModelBuilder:
        """A precision point at ``node_id`` (eqs 28-29): its corrected directions ``dofs``
        (default: all of the model's) and its weight ξ."""
        point = {"node": node_id, "weight": _number(weight)}
        if dofs is not None:
            point["dofs"] = list(dofs)
        self._data["precision_points"].append(point)
        return self

    def to_dict(self) -> dict:
        """The model's file form (a copy): what :func:`write_model` would write."""
        return copy.deepcopy(self._data)

    def build(self) -> Model:
        """The validated model (:func:`~vgtcore.model.files.model_from_dict`)."""
        return model_from_dict(self.to_dict(), source=self.name)


def _number(x):
    """Numpy scalars as plain floats (the file form holds plain numbers); the rest as it is,
    for the reader to check."""
    if hasattr(x, "item") and not isinstance(x, (list, dict, str)):
        return x.item()
    return x
