"""Reduced model → full model: place every node of a VGT from its solved reference points.

Section 4 of the paper: the position problems (eqs 38-79) are solved on a small model whose
nodes are the *reference points* of the components, "able to define the shape of the
components"; "once the position problem has been solved on the reduced model … the position
of the rods which form each component can be obtained with a simple transformation of
coordinates". That transformation is found here per component e as the best rigid motion
``x ↦ R_e x + t_e`` taking the reference coordinates of e's reference points to their solved
coordinates (2D: rotation + translation; 3D: the Kabsch fit, with the sign fix that excludes
reflections). Every full-model node of e then moves with it.

The reference points of component e are the reduced-model nodes touched by reduced rods of
component e; they share ids and reference coordinates with full-model nodes of e. Full-model
nodes that belong to no component (base nodes, nodes touched only by actuators) must be
reduced-model nodes and take their solved coordinates. :class:`ReducedPair` checks a
(full, reduced) pair once and precomputes the index maps, so that
:meth:`ReducedPair.place` costs a few vectorized array operations per configuration (no loop
over rods or components).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import ModelError
from .model import Model

#: default tolerance, relative to the full model's size, for the rigid-fit residual, for
#: the gap between the two placements of a shared node and for reference coordinates
RIGID_RTOL = 1e-6


@dataclass(frozen=True, eq=False)
class Placement:
    """The full model placed from one reduced configuration.

    ``x`` (n_full, dim) full-model coordinates and ``model`` = ``full.with_coords(x)``;
    per component (order of ``components``): ``rotation`` (n_c, dim, dim) and ``translation``
    (n_c, dim) of ``x ↦ R x + t``, ``residual`` (n_c,) the largest distance in m between a
    fitted and a solved reference point (≈1e-15 when the reduced solution keeps its rod
    lengths); ``gap`` the largest distance in m between the placements of a shared node.
    """

    x: np.ndarray
    model: Model
    components: tuple[str, ...]
    rotation: np.ndarray
    translation: np.ndarray
    residual: np.ndarray
    gap: float

    @property
    def max_residual(self) -> float:
        return float(self.residual.max())


class ReducedPair:
    """A full model and its reduced model, checked once, ready to place many configurations.

    Checks: same dim; every reduced node is a full-model node with the same reference
    coordinates; the same supports; the same actuators (ids, end nodes, strokes); every full
    component has reference points in the reduced model (≥ 2 distinct in 2D, ≥ 3
    non-collinear in 3D) that are nodes of that component in the full model; every reduced
    node of a full component is a reference point of it; every full node in no component is a
    reduced node. Any fault raises :class:`~vgtcore.errors.ModelError` (one line).

    ``rtol`` (relative to the full model's size) bounds the rigid-fit residual and the
    shared-node gap accepted by :meth:`place`, and the reference-coordinate match.
    """

    def __init__(self, full: Model, reduced: Model, rtol: float = RIGID_RTOL):
        self.full, self.reduced = full, reduced
        self.scale = float(np.ptp(full.coords, axis=0).max())
        self.tol = rtol * self.scale
        self._where = f"{reduced.source} (reduced model of {full.source})"
        red_in_full = self._match_nodes()
        self._check_supports(red_in_full)
        self._check_actuators()
        self._build_maps(red_in_full)

    # -- checks made once ----------------------------------------------------------------
    def _fail(self, message: str):
        raise ModelError(f"{self._where}: {message}")

    def _match_nodes(self) -> np.ndarray:
        full, red = self.full, self.reduced
        if full.dim != red.dim:
            self._fail(f"dim {red.dim} differs from the full model's dim {full.dim}")
        index = {n: i for i, n in enumerate(full.node_ids)}
        missing = [n for n in red.node_ids if n not in index]
        if missing:
            self._fail(f"node {missing[0]!r} is not a node of the full model")
        idx = np.array([index[n] for n in red.node_ids], dtype=np.intp)
        gaps = np.linalg.norm(red.coords - full.coords[idx], axis=1)
        worst = int(np.argmax(gaps))
        if gaps[worst] > self.tol:
            self._fail(f"node {red.node_ids[worst]!r} is {gaps[worst]:.3g} m away from the "
                       f"full model's node of that id (reference coordinates must agree)")
        return idx

    def _check_supports(self, red_in_full: np.ndarray):
        full, red = self.full, self.reduced
        bad = np.flatnonzero(np.any(full.fixed[red_in_full] != red.fixed, axis=1))
        if bad.size:
            self._fail(f"node {red.node_ids[bad[0]]!r} is supported differently from the "
                       f"full model")
        supported = np.flatnonzero(full.fixed.any(axis=1))
        absent = np.setdiff1d(supported, red_in_full)
        if absent.size:
            self._fail(f"supported node {full.node_ids[absent[0]]!r} of the full model is "
                       f"not a node of the reduced model")

    def _check_actuators(self):
        def table(m: Model) -> dict:
            return {m.rod_ids[i]: (frozenset(m.node_ids[j] for j in m.rod_nodes[i]),
                                   _bound(m.min_length[i]), _bound(m.max_length[i]))
                    for i in m.rods_of_kind("actuator")}
        a_full, a_red = table(self.full), table(self.reduced)
        for rid in sorted(set(a_full) ^ set(a_red)):
            side = "full" if rid in a_full else "reduced"
            self._fail(f"actuator {rid!r} is only in the {side} model (actuators must be the "
                       f"same in both)")
        for rid in a_full:
            if a_full[rid][0] != a_red[rid][0]:
                self._fail(f"actuator {rid!r} joins {sorted(a_red[rid][0])} here but "
                           f"{sorted(a_full[rid][0])} in the full model")
            if a_full[rid][1:] != a_red[rid][1:]:
                self._fail(f"actuator {rid!r}: min_length/max_length differ from the full "
                           f"model's")

    def _build_maps(self, red_in_full: np.ndarray):
        full, red, dim = self.full, self.reduced, self.full.dim
        comps_full, comps_red = full.components, red.components
        extra = [c for c in comps_red if c not in comps_full]
        if extra:
            self._fail(f"component {extra[0]!r} is not a component of the full model")
        names = tuple(comps_full)
        if not names:
            self._fail("the full model has no components (give its rods a component)")
        full_of_red = dict(zip(red_in_full.tolist(), range(red.n_nodes)))
        pair_node, pair_comp, ref_red, ref_comp = [], [], [], []
        for k, name in enumerate(names):
            nodes = np.unique(full.rod_nodes[comps_full[name]])
            if name not in comps_red:
                self._fail(f"component {name!r} has no rods, hence no reference points")
            refs = np.unique(red.rod_nodes[comps_red[name]])
            outside = np.setdiff1d(red_in_full[refs], nodes)
            if outside.size:
                self._fail(f"reference point {full.node_ids[outside[0]]!r} of component "
                           f"{name!r} is not a node of that component in the full model")
            unref = np.setdiff1d(np.intersect1d(nodes, red_in_full), red_in_full[refs])
            if unref.size:
                self._fail(f"node {full.node_ids[unref[0]]!r} belongs to component {name!r} "
                           f"in the full model but to none of its rods here")
            P = red.coords[refs] - red.coords[refs].mean(axis=0)
            spread = np.linalg.svd(P, compute_uv=False)   # len(refs) >= 2: a rod has 2 ends
            if len(refs) < dim or spread[dim - 2] <= self.tol:
                need = "2 distinct" if dim == 2 else "3 non-collinear"
                self._fail(f"component {name!r} has too few reference points to fix its "
                           f"position (needs {need}, has {len(refs)})")
            pair_node.append(nodes)
            pair_comp.append(np.full(len(nodes), k))
            ref_red.append(refs)
            ref_comp.append(np.full(len(refs), k))
        self.components = names
        self._pair_node = np.concatenate(pair_node)
        self._pair_comp = np.concatenate(pair_comp)
        self._ref_red = np.concatenate(ref_red)
        self._ref_comp = np.concatenate(ref_comp)
        self._n_refs = np.bincount(self._ref_comp, minlength=len(names))

        loose = np.setdiff1d(np.arange(full.n_nodes), self._pair_node)
        unknown = [full.node_ids[i] for i in loose if i not in full_of_red]
        if unknown:
            self._fail(f"node {unknown[0]!r} of the full model is in no component and not "
                       f"in the reduced model, so nothing places it")
        self._copy_full = loose
        self._copy_red = np.array([full_of_red[i] for i in loose], dtype=np.intp)

        # reference frames, centred on each component's reference centroid
        self._c0 = self._centroids(red.coords[self._ref_red])
        self._P0 = red.coords[self._ref_red] - self._c0[self._ref_comp]
        self._X0 = full.coords[self._pair_node] - self._c0[self._pair_comp]

    def _centroids(self, points: np.ndarray) -> np.ndarray:
        sums = np.zeros((len(self.components), self.full.dim))
        np.add.at(sums, self._ref_comp, points)
        return sums / self._n_refs[:, None]

    # -- per configuration ---------------------------------------------------------------
    def place(self, reduced_coords) -> Placement:
        """Place the full model from solved reduced-model coordinates (n_red, dim)."""
        q = np.asarray(reduced_coords, dtype=float)
        shape = self.reduced.coords.shape
        if q.shape != shape or not np.all(np.isfinite(q)):
            self._fail(f"reduced coordinates must be finite, of shape {shape}, got {q.shape}")
        Q = q[self._ref_red]
        c = self._centroids(Q)
        R = rigid_rotations(self._P0, Q - c[self._ref_comp], self._ref_comp,
                            len(self.components))
        t = c - np.einsum("kij,kj->ki", R, self._c0)

        fitted = np.einsum("pij,pj->pi", R[self._ref_comp], self._P0) + c[self._ref_comp]
        residual = np.zeros(len(self.components))
        np.maximum.at(residual, self._ref_comp, np.linalg.norm(fitted - Q, axis=1))
        worst = int(np.argmax(residual))
        if residual[worst] > self.tol:
            self._fail(f"the solution deforms or mirrors component "
                       f"{self.components[worst]!r}: rigid-fit residual {residual[worst]:.3g} m "
                       f"(tolerance {self.tol:.3g} m)")

        placed = np.einsum("pij,pj->pi", R[self._pair_comp], self._X0) + c[self._pair_comp]
        x = np.empty_like(self.full.coords)
        x[self._copy_full] = q[self._copy_red]
        x[self._pair_node] = placed
        gaps = np.zeros(self.full.n_nodes)
        np.maximum.at(gaps, self._pair_node, np.linalg.norm(placed - x[self._pair_node], axis=1))
        node = int(np.argmax(gaps))
        if gaps[node] > self.tol:
            owners = [self.components[k] for k in self._pair_comp[self._pair_node == node]]
            self._fail(f"node {self.full.node_ids[node]!r}, shared by components "
                       f"{', '.join(owners)}, is placed {gaps[node]:.3g} m apart by them "
                       f"(tolerance {self.tol:.3g} m)")
        return Placement(x=x, model=self.full.with_coords(x), components=self.components,
                         rotation=R, translation=t, residual=residual, gap=float(gaps.max()))


def rigid_rotations(P: np.ndarray, Q: np.ndarray, group: np.ndarray, n_groups: int) -> np.ndarray:
    """Best proper rotations ``R_k`` (n_groups, dim, dim) with ``Q_p ≈ R_k P_p`` for p in k.

    ``P`` and ``Q`` (n, dim) are point sets already centred per group. Kabsch: with
    ``H_k = Σ_p P_p Q_pᵀ = U S Vᵀ``, ``R_k = V diag(1, …, 1, d) Uᵀ``, ``d = sign det(V Uᵀ)``,
    the sign fix that keeps det R = +1; it is also what makes the rotation unique when the
    points span only a line (2D) or a plane (3D), since the last singular value is then zero.
    """
    dim = P.shape[1]
    H = np.zeros((n_groups, dim, dim))
    np.add.at(H, group, P[:, :, None] * Q[:, None, :])
    U, _, Vt = np.linalg.svd(H)
    V, Ut = np.swapaxes(Vt, 1, 2), np.swapaxes(U, 1, 2)
    D = np.ones((n_groups, dim))
    D[:, -1] = np.where(np.linalg.det(V @ Ut) < 0, -1.0, 1.0)
    return (V * D[:, None, :]) @ Ut


def place_full_model(full: Model, reduced: Model, reduced_coords,
                     rtol: float = RIGID_RTOL) -> Model:
    """The full model at the configuration of ``reduced_coords`` (n_red, dim).

    One-off form of ``ReducedPair(full, reduced, rtol).place(reduced_coords).model``; build a
    :class:`ReducedPair` once to place many configurations.
    """
    return ReducedPair(full, reduced, rtol).place(reduced_coords).model


def _bound(value: float):
    """A stroke bound comparable with ``==`` (NaN, i.e. no bound, becomes None)."""
    return None if np.isnan(value) else float(value)
