"""The strokes between the sampled configurations: an interpolant over the actuator box.

The compensation tables (:mod:`placement.campaign.phases.compensation`) hold the exact
strokes ``e(q)`` of a placement at the sampled settings q of the actuator box; a controller
needs them at any q. The strokes are smooth functions of q wherever the direct position
problem is (the configuration, K and the correction of eqs 19-27 are), so they are
interpolated, every link and load set at once (one column each), by one of:

* ``linear`` — ``scipy.interpolate.RegularGridInterpolator(method="linear")`` on a grid:
  multilinear on each cell, exact at the nodes, never overshoots, error O(h²) in the grid
  step h; needs 2 levels per actuator.
* ``cubic`` — ``RegularGridInterpolator(method="cubic")``: the tensor-product cubic spline
  (not-a-knot) through the nodes, error O(h⁴) for smooth strokes; needs 4 levels per
  actuator. Its coefficients are solved with ``scipy.sparse.linalg.spsolve`` (a direct
  solve: the default iterative solver leaves the spline off the nodes by its tolerance).
* ``thin-plate`` — ``scipy.interpolate.RBFInterpolator(kernel="thin_plate_spline",
  degree=1)`` on scattered settings (a Sobol' or LHS design, a grid with holes, the
  configurations a refinement added): the smoothest interpolant (least bending energy)
  through the points, exact at them and exact for strokes linear in q, with no shape
  parameter to tune; in unit coordinates of the box, so that no actuator's range weighs more.
  Identical settings are taken once.

``auto`` (:func:`resolve`) takes ``cubic`` on a complete grid of 4 or more levels per
actuator, ``linear`` on a coarser complete grid, and ``thin-plate`` otherwise. The error is
not assumed: the compensation phase measures it on a fresh Sobol' sample.
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import RBFInterpolator, RegularGridInterpolator
from scipy.sparse.linalg import spsolve

#: the interpolants a compensation table is built with (``auto`` resolved)
KINDS = ("linear", "cubic", "thin-plate")
#: the interpolants on a grid, and the fewest levels per actuator each needs
GRID_KINDS = {"linear": 2, "cubic": 4}
#: the scipy call behind each interpolant (summary.json records it)
SCIPY = {"linear": "scipy.interpolate.RegularGridInterpolator(method='linear')",
         "cubic": "scipy.interpolate.RegularGridInterpolator(method='cubic', "
                  "solver=scipy.sparse.linalg.spsolve)",
         "thin-plate": "scipy.interpolate.RBFInterpolator(kernel='thin_plate_spline', "
                       "degree=1), in unit coordinates of the box"}


def grid_axes(points: np.ndarray) -> list[np.ndarray] | None:
    """The levels of every axis of ``points`` (n, d) when they fill a grid (every
    combination of the levels present, no other point), else None."""
    points = np.asarray(points, dtype=float)
    levels = [np.unique(points[:, i]) for i in range(points.shape[1])]
    index = np.column_stack([np.searchsorted(x, points[:, i]) for i, x in enumerate(levels)])
    filled = np.zeros([len(x) for x in levels], dtype=bool)
    filled[tuple(index.T)] = True
    return levels if filled.all() else None


def resolve(requested: str, grid: bool, points: np.ndarray) -> str:
    """The interpolant used for ``requested`` (``auto`` or one of :data:`KINDS`): ``grid``
    says the settings are a grid design, ``points`` (n, d) the design settings that were
    assembled (``auto``: module docstring)."""
    if requested != "auto":
        return requested
    axes = grid_axes(points) if grid else None
    if axes is None or min(len(x) for x in axes) < GRID_KINDS["linear"]:
        return "thin-plate"
    return "cubic" if min(len(x) for x in axes) >= GRID_KINDS["cubic"] else "linear"


class StrokeInterpolant:
    """The interpolant ``kind`` (:data:`KINDS`) of ``values`` (n, m) given at settings
    ``points`` (n, d) of a box ``[lower, upper]`` (d,); called with settings (k, d) it gives
    (k, m). Settings a round-off outside the box are taken at its faces; the callers refuse
    any further out."""

    def __init__(self, kind: str, lower, upper, points, values):
        if kind not in KINDS:
            raise ValueError(f"unknown interpolant {kind!r} (use {', '.join(KINDS)})")
        self.kind = kind
        self.lower = np.asarray(lower, dtype=float)
        self.upper = np.asarray(upper, dtype=float)
        points = np.asarray(points, dtype=float)
        values = np.asarray(values, dtype=float)
        if kind in GRID_KINDS:
            axes = grid_axes(points)
            if axes is None:
                raise ValueError("the settings do not fill a grid")
            index = tuple(np.searchsorted(x, points[:, i]) for i, x in enumerate(axes))
            grid = np.empty([len(x) for x in axes] + [values.shape[1]])
            grid[index] = values
            self.axes = axes
            options = {"solver": spsolve} if kind == "cubic" else {}
            self._f = RegularGridInterpolator(tuple(axes), grid, method=kind, **options)
        else:
            _, first = np.unique(points, axis=0, return_index=True)
            keep = np.sort(first)
            self.axes = None
            self._f = RBFInterpolator(self._unit(points[keep]), values[keep],
                                      kernel="thin_plate_spline", degree=1)

    def _unit(self, lengths: np.ndarray) -> np.ndarray:
        return (lengths - self.lower) / (self.upper - self.lower)

    def __call__(self, lengths) -> np.ndarray:
        q = np.atleast_2d(np.asarray(lengths, dtype=float))
        if self.axes is not None:
            lo = np.array([x[0] for x in self.axes])
            hi = np.array([x[-1] for x in self.axes])
            return self._f(np.clip(q, lo, hi))
        return self._f(self._unit(np.clip(q, self.lower, self.upper)))
