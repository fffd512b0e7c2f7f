"""Sampling designs: which actuator settings (or trajectory points) a campaign solves.

A full grid over a actuators with n levels each has nᵃ settings (4 actuators × 9 levels:
6,561), so beside it a study can ask for a space-filling design of any size n over the
actuators' box (:class:`ActuatorBox`) — the stroke ``[min_length, max_length]`` of every
actuator, or a box given per actuator:

* ``"grid"`` — n levels per actuator (``numpy.linspace``, the midpoint when n = 1), nᵃ
  settings;
* ``"sobol"`` — the first n points of a scrambled Sobol' sequence (``scipy.stats.qmc.Sobol``;
  n a power of 2, which keeps its balance properties);
* ``"lhs"`` — a Latin hypercube of n points (``scipy.stats.qmc.LatinHypercube``): each
  actuator's range cut into n equal strata, one point in each.

The scrambling and the strata are drawn from ``numpy.random.default_rng(seed)``, so a design
depends on its seed alone. A design's settings are solved by the direct problem one after the
other, each warm-started from the last (:mod:`placement.campaign.phases.configurations`), so they are
put in an order of short steps: a grid in boustrophedon order (:func:`snake`), where
consecutive settings differ in one actuator by one level; Sobol' and LHS points in a
nearest-neighbour chain (:func:`chain`) that starts at the point nearest to the model's own
actuator lengths.

A precision-point trajectory (a polyline through its points) can be sampled the same way in
its parameter t ∈ [0, 1], the arc length along the polyline over its total length
(:func:`trajectory_points`); the targets are visited in increasing t.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.stats import qmc

DESIGNS = ("grid", "sobol", "lhs")


@dataclass(frozen=True, eq=False)
class ActuatorBox:
    """A box of actuator lengths: ``actuators`` (ids) vary over ``[lower, upper]`` (m);
    ``fixed`` ``{id: length}`` are held at one length. Unit coordinates z ∈ [0, 1]^d map to
    lengths ``lower + z (upper − lower)``."""

    actuators: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    fixed: dict

    @classmethod
    def from_ranges(cls, ranges: dict) -> ActuatorBox:
        """From ``{id: (lo, hi)}``; an actuator with ``lo == hi`` is held fixed."""
        varying = {r: (lo, hi) for r, (lo, hi) in ranges.items() if hi > lo}
        return cls(actuators=tuple(varying),
                   lower=np.array([lo for lo, _ in varying.values()], dtype=float),
                   upper=np.array([hi for _, hi in varying.values()], dtype=float),
                   fixed={r: float(lo) for r, (lo, hi) in ranges.items() if hi <= lo})

    @property
    def dim(self) -> int:
        return len(self.actuators)

    def lengths(self, z) -> np.ndarray:
        """Lengths (…, d) of unit points z (…, d)."""
        return self.lower + np.asarray(z, dtype=float) * (self.upper - self.lower)

    def unit(self, lengths) -> np.ndarray:
        """Unit coordinates (…, d) of lengths (…, d) of the varying actuators."""
        return (np.asarray(lengths, dtype=float) - self.lower) / (self.upper - self.lower)

    def setting(self, lengths) -> dict:
        """``{id: length}`` of every actuator of the box for lengths (d,) of the varying ones."""
        return {**self.fixed, **{r: float(x) for r, x in zip(self.actuators, lengths)}}

    def describe(self) -> str:
        parts = [f"{r} {lo:g}-{hi:g} m" for r, lo, hi in zip(self.actuators, self.lower,
                                                             self.upper)]
        parts += [f"{r} = {x:g} m" for r, x in self.fixed.items()]
        return ", ".join(parts)


def unit_design(kind: str, n: int, dim: int, seed) -> np.ndarray:
    """Points (N, dim) in the unit box: ``grid`` (N = n^dim, boustrophedon order), ``sobol``
    or ``lhs`` (N = n, in the order drawn)."""
    if kind == "grid":
        levels = np.linspace(0.0, 1.0, n) if n > 1 else np.array([0.5])
        return np.array(snake([levels.tolist()] * dim), dtype=float).reshape(-1, dim)
    rng = np.random.default_rng(seed)
    if kind == "sobol":
        return qmc.Sobol(dim, scramble=True, rng=rng).random(n)
    if kind == "lhs":
        return qmc.LatinHypercube(dim, rng=rng).random(n)
    raise ValueError(f"unknown design {kind!r} (use {', '.join(DESIGNS)})")


def box_settings(box: ActuatorBox, kind: str, n: int, seed, start) -> tuple[dict, ...]:
    """The settings of a design over ``box``, in solving order (module docstring).

    ``start``: lengths (d,) of the varying actuators where the solving starts (the model's
    own); a grid keeps its boustrophedon order, the other designs are chained from there.
    """
    z = unit_design(kind, n, box.dim, seed)
    if kind != "grid":
        z = z[chain(z, box.unit(start))]
    return tuple(box.setting(x) for x in box.lengths(z))


def chain(points: np.ndarray, start: np.ndarray) -> np.ndarray:
    """Order (N,) of a nearest-neighbour chain through ``points`` (N, d): first the point
    nearest to ``start`` (d,), then always the nearest one not yet visited (Euclidean; ties
    to the lower index)."""
    points = np.asarray(points, dtype=float)
    left = np.ones(len(points), dtype=bool)
    order = np.empty(len(points), dtype=np.intp)
    here = np.asarray(start, dtype=float)
    for k in range(len(points)):
        d = np.where(left, np.einsum("ij,ij->i", points - here, points - here), np.inf)
        order[k] = int(np.argmin(d))
        left[order[k]] = False
        here = points[order[k]]
    return order


def snake(axes: list[list[float]]) -> list[tuple]:
    """Product of ``axes`` in which consecutive entries differ in one axis by one step."""
    if len(axes) == 1:
        return [(x,) for x in axes[0]]
    inner = snake(axes[1:])
    out = []
    for k, x in enumerate(axes[0]):
        out += [(x, *rest) for rest in (inner if k % 2 == 0 else inner[::-1])]
    return out


def trajectory_points(points, kind: str, n: int, seed) -> np.ndarray:
    """n targets (n, dim) on the polyline through ``points`` (k, dim), at parameters t of a
    one-dimensional design (``grid``: equally spaced from 0 to 1), sorted by t."""
    points = np.asarray(points, dtype=float)
    t = np.sort(unit_design(kind, n, 1, seed)[:, 0])
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
    s = t * arc[-1]
    return np.column_stack([np.interp(s, arc, points[:, d]) for d in range(points.shape[1])])
