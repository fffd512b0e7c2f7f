"""The truss model type: :class:`Model` (nodes, rods, supports), :class:`LoadCase` and
:class:`PrecisionPoint`.

Ids are strings in files and integer indices inside. Degrees of freedom are numbered
node-major: DOF ``k * dim + d`` is direction ``d`` (0=x, 1=y, 2=z) of node ``k``, so a
vector of length ``N = dim * n_nodes`` reshapes to ``(n_nodes, dim)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np

from ..errors import ModelError
from ..initial_strain import equivalent_forces, free_elongations
from .combinations import parse_combination
from .units import SI, Units

#: the direction letters, in DOF order: direction d of a node is DIRECTIONS[d]
DIRECTIONS = "xyz"
#: the kinds of rod: rigid (elastic in the statics), actuator (length set), spring
ROD_KINDS = ("rod", "actuator", "spring")
#: the kinds of load case: one load (forces, gravity, initial strains) or random rod errors
LOAD_KINDS = ("fixed", "random")


@dataclass(frozen=True)
class LoadCase:
    """A named load case.

    ``kind = "fixed"``: nodal forces (n_nodes, dim), an optional gravity vector, and optional
    initial strains per rod (b,): ``temperature`` ΔT (K, with the rods' ``alpha``) and
    ``length_errors`` ΔL (m, the rod made ΔL too long) (:mod:`vgtcore.initial_strain`).
    ``kind = "random"``: independent zero-mean rod errors with standard deviations per rod
    (b,): ``length_sigma`` (m) and ``temperature_sigma`` (K); ``forces`` is zero.
    """

    name: str
    forces: np.ndarray
    gravity: np.ndarray | None = None
    temperature: np.ndarray | None = None
    length_errors: np.ndarray | None = None
    kind: str = "fixed"
    length_sigma: np.ndarray | None = None
    temperature_sigma: np.ndarray | None = None

    @property
    def random(self) -> bool:
        return self.kind == "random"

    @property
    def initial_strain(self) -> bool:
        """Whether the case strains rods (temperatures or length errors)."""
        return self.temperature is not None or self.length_errors is not None


@dataclass(frozen=True)
class PrecisionPoint:
    """A node whose displacement in some directions is to be corrected (eqs 28-29)."""

    node: int
    dofs: tuple[int, ...]
    weight: float = 1.0


class NumberedIds:
    """The ids ``prefix0 … prefix{count-1}`` of a generated model, not yet made."""

    __slots__ = ("prefix", "count")

    def __init__(self, prefix: str, count: int):
        self.prefix, self.count = prefix, count

    def __getitem__(self, i: int) -> str:
        return f"{self.prefix}{i}"

    def made(self) -> tuple[str, ...]:
        return tuple([f"{self.prefix}{i}" for i in range(self.count)])


class _Ids:
    """The id fields of :class:`Model` (a tuple of strings): given a :class:`NumberedIds`, the
    tuple is made on first read, so that generated models that are never asked for their ids
    (the statics of a generated lattice) do not pay for one string per rod."""

    def __set_name__(self, owner, name: str):
        self.slot = "_" + name

    def __get__(self, model, owner=None):
        if model is None:
            raise AttributeError(self.slot[1:])       # the dataclass field has no default
        ids = model.__dict__[self.slot]
        if isinstance(ids, NumberedIds):
            ids = model.__dict__[self.slot] = ids.made()
        return ids

    def __set__(self, model, ids):
        model.__dict__[self.slot] = ids


@dataclass(frozen=True, eq=False)
class Model:
    """A pin-jointed truss at one configuration (its node coordinates).

    Arrays: ``coords`` (n_nodes, dim); per rod ``rod_nodes`` (b, 2), ``E``, ``A``,
    ``stiffness`` (s_i of eq 38), ``density``, ``min_length``, ``max_length`` (NaN: no bound);
    ``kind`` and ``component`` are tuples of strings (component ``None``: in no component).
    ``fixed`` (n_nodes, dim) marks supported directions. ``units`` names the length and
    force units the numbers are in (:class:`~vgtcore.model.units.Units`, SI by default).
    ``alpha`` (b,): thermal expansion coefficients (1/K, NaN: not given; None: none given).
    ``groups``: named sets of rods, ``{name: rod indices}``, usable wherever a list of rods
    is (:meth:`rod_selection`).
    ``fixed`` (n_nodes, dim) marks supported directions. ``max_force`` (N, a bound on the
    link force ``|f|`` of eq 25) and ``max_stroke`` (m, a bound on ``|e|``, e = f l / (E A)) per rod,
    NaN where a rod has no limit, None when the model gives none (:mod:`vgtcore.correction.limits`).
    The member data of the sign-off checks (:mod:`vgtcore.member_checks`,
    :mod:`vgtcore.model.members`), per rod, None when the model gives none: ``fy`` the yield
    stress (force/length², NaN: not given), ``I`` the second moment of area (length⁴, NaN:
    not given; a ``radius`` r of gyration gives ``I = A r²``), ``buckling_k`` the
    effective-length factor K of the Euler load (1 where not given).
    """

    name: str
    dim: int
    node_ids: tuple[str, ...] = _Ids()
    coords: np.ndarray
    rod_ids: tuple[str, ...] = _Ids()
    rod_nodes: np.ndarray
    E: np.ndarray
    A: np.ndarray
    kind: tuple[str, ...]
    stiffness: np.ndarray
    component: tuple[str | None, ...]
    density: np.ndarray
    min_length: np.ndarray
    max_length: np.ndarray
    fixed: np.ndarray
    loads: tuple[LoadCase, ...] = ()
    precision_points: tuple[PrecisionPoint, ...] = ()
    source: str = "<model>"
    description: str = ""
    units: Units = SI
    alpha: np.ndarray | None = None
    groups: dict = field(default_factory=dict)
    max_force: np.ndarray | None = None
    max_stroke: np.ndarray | None = None
    fy: np.ndarray | None = None
    I: np.ndarray | None = None
    buckling_k: np.ndarray | None = None

    @cached_property
    def _node_index(self) -> dict:
        """Node id -> index, built on the first look-up."""
        return dict(zip(self.node_ids, range(len(self.node_ids))))

    @cached_property
    def _rod_index(self) -> dict:
        """Rod id -> index, built on the first look-up."""
        return dict(zip(self.rod_ids, range(len(self.rod_ids))))

    # -- sizes -------------------------------------------------------------------------
    @property
    def n_nodes(self) -> int:
        return len(self.coords)

    @property
    def n_rods(self) -> int:
        return len(self.rod_nodes)

    @property
    def n_dofs(self) -> int:
        return self.dim * self.n_nodes

    # -- look-ups ----------------------------------------------------------------------
    def node_index(self, node_id: str) -> int:
        try:
            return self._node_index[node_id]
        except KeyError:
            raise ModelError(f"{self.source}: unknown node {node_id!r}") from None

    def rod_index(self, rod_id: str) -> int:
        try:
            return self._rod_index[rod_id]
        except KeyError:
            raise ModelError(f"{self.source}: unknown rod {rod_id!r}") from None

    def rod_indices(self, rod_ids) -> np.ndarray:
        return np.array([self.rod_index(r) for r in rod_ids], dtype=np.intp)

    def rod_selection(self, names, what: str = "rods") -> np.ndarray:
        """Model indices (ascending, each once) of a list of rod ids and group names; a name
        given twice or unknown is a :class:`ModelError` (``what``: where the list is)."""
        names = list(names)
        seen, out = set(), []
        for name in names:
            if name in seen:
                raise ModelError(f"{self.source}: {what}: {name!r} is named twice")
            seen.add(name)
            if name in self.groups:
                out.extend(self.groups[name].tolist())
            elif name in self._rod_index:
                out.append(self._rod_index[name])
            else:
                raise ModelError(f"{self.source}: {what}: unknown rod {name!r} (no rod or "
                                 f"group has that name)")
        return np.unique(np.array(out, dtype=np.intp))

    def rods_of_kind(self, *kinds: str) -> np.ndarray:
        return np.array([i for i, k in enumerate(self.kind) if k in kinds], dtype=np.intp)

    def load_case(self, name: str) -> LoadCase:
        for case in self.loads:
            if case.name == name:
                return case
        known = ", ".join(c.name for c in self.loads) or "none"
        raise ModelError(f"{self.source}: unknown load case {name!r} (known: {known})")

    @property
    def load_names(self) -> tuple[str, ...]:
        return tuple(c.name for c in self.loads)

    @property
    def components(self) -> dict[str, np.ndarray]:
        """Component name -> indices of its rods, in order of first appearance."""
        out: dict[str, list[int]] = {}
        for i, c in enumerate(self.component):
            if c is not None:
                out.setdefault(c, []).append(i)
        return {c: np.array(r, dtype=np.intp) for c, r in out.items()}

    # -- derived geometry --------------------------------------------------------------
    @property
    def lengths(self) -> np.ndarray:
        """Current rod lengths ``l_i`` at this configuration."""
        ends = np.take(self.coords, self.rod_nodes.T, axis=0)    # (2, b, dim)
        r = ends[1] - ends[0]
        return np.sqrt(np.einsum("ij,ij->i", r, r))

    @property
    def axial_stiffness(self) -> np.ndarray:
        """``k_i = E_i A_i / l_i`` at this configuration (eq 31)."""
        return self.E * self.A / self.lengths

    @property
    def free_dofs(self) -> np.ndarray:
        """Indices of the unsupported DOFs, ascending."""
        return (~self.fixed.ravel()).nonzero()[0]

    def dof(self, node: int, direction: int) -> int:
        return node * self.dim + direction

    def load_vector(self, name: str) -> np.ndarray:
        """Full nodal force vector (length N) of a load case: forces, self-weight and the
        equivalent forces of its initial strains (:mod:`vgtcore.initial_strain`). A random
        case has no single load (:func:`vgtcore.correction.load_columns.load_columns` gives its
        columns)."""
        case = self.load_case(name)
        if case.random:
            raise ModelError(f"{self.source}: load case {name!r} is random: it has no single "
                             f"load vector (its value is an expectation over its errors)")
        F = np.array(case.forces, dtype=float)
        if case.gravity is not None:
            mass = self.density * self.A * self.lengths  # kg per rod
            half = 0.5 * mass[:, None] * case.gravity[None, :]
            np.add.at(F, self.rod_nodes[:, 0], half)
            np.add.at(F, self.rod_nodes[:, 1], half)
        F = F.ravel()
        if case.initial_strain:
            F += equivalent_forces(self, free_elongations(self, case))
        return F

    def free_elongations(self, case) -> np.ndarray:
        """``e⁰`` (b,) of a fixed load case, or of a combination of them (a text or
        ``{case: factor}``, as :meth:`case_vector` takes), at this geometry
        (:mod:`vgtcore.initial_strain`)."""
        return sum(factor * free_elongations(self, self.load_case(name))
                   for name, factor in parse_combination(self, case).items())

    def load_combination(self, cases: dict) -> np.ndarray:
        """``Σ factor · F_case`` (length N) of ``{case: factor}``, self-weight at this geometry."""
        return sum(factor * self.load_vector(case) for case, factor in cases.items())

    def case_vector(self, case) -> np.ndarray:
        """The force vector (length N) of a load case name, a combination text such as
        ``"1.2*dead+1.5*wind"`` or a mapping ``{case: factor}``; an exact case name wins
        (:mod:`vgtcore.model.combinations`)."""
        return self.load_combination(parse_combination(self, case))

    def precision_dofs(self) -> tuple[np.ndarray, np.ndarray]:
        """(DOF indices, weights ξ) of the precision points (the rows of R_c, eq 28)."""
        dofs, weights = [], []
        for p in self.precision_points:
            for d in p.dofs:
                dofs.append(self.dof(p.node, d))
                weights.append(p.weight)
        return np.array(dofs, dtype=np.intp), np.array(weights, dtype=float)

    def with_coords(self, coords) -> Model:
        """The same truss at another configuration (node coordinates (n_nodes, dim))."""
        coords = np.array(coords, dtype=float)
        if coords.shape != self.coords.shape or not np.all(np.isfinite(coords)):
            raise ModelError(f"{self.source}: coordinates must be finite, of shape "
                             f"{self.coords.shape}, got {coords.shape}")
        return replace(self, coords=coords)

    def node_dict(self, values) -> dict[str, list[float]]:
        """Per-node rows of an (n_nodes, dim) or length-N array, keyed by node id."""
        values = np.asarray(values, dtype=float).reshape(self.n_nodes, self.dim)
        return {n: values[i].tolist() for i, n in enumerate(self.node_ids)}
