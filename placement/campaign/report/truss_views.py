"""Truss drawings in 2D and 3D: the views, their equal scale, labels that do not collide.

A :class:`TrussShape` is what a drawing needs — node coordinates, rod ends, kinds, the
candidate and chosen flags, supports, precision points, ids and the length unit — built
from a campaign's ``nodes.csv`` / ``rods.csv`` (:meth:`TrussShape.from_frames`, no model
needed) or from a model (:meth:`TrussShape.from_model`, ``vgt plot``).

A 2D truss has one view, ``xy``. A 3D truss is drawn in orthographic views — ``xz``
(front: x to the right, z up), ``yz`` (side), ``xy`` (top) — and ``iso``, the isometric
view from the (+x, −y, +z) octant (right = (1, 1, 0)/√2, up = (−1, 1, 2)/√6); ``all`` puts
the four on one figure. Every panel of a figure has the same scale (one length per inch):
the panels sit in a row (a truss taller than wide) or a column, each given room in
proportion to its view, and once the layout is fixed every panel's limits are set to the
one scale that lets each hold its view (:func:`finish`).

Labels (the chosen links' ids, or every id with ``vgt plot --ids``) are placed after the
layout is fixed, in screen space: each is tried beside its anchor, then further out with a
leader line, and left out when every place overlaps a label already placed or leaves the
panel; the number left out is said in the panel's corner.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.ticker import MaxNLocator
from matplotlib.transforms import Bbox

from placement.campaign.tables.columns import unit_column
from placement.errors import ReportError

#: the view names: orthographic projections and the isometric view (3D), ``xy`` (2D)
VIEWS = ("xz", "yz", "xy", "iso")
#: the 2 × 3 projection of each view: rows are the screen's right and up directions
_PROJECTIONS = {
    "xz": np.array([[1.0, 0, 0], [0, 0, 1]]),
    "yz": np.array([[0, 1.0, 0], [0, 0, 1]]),
    "xy": np.array([[1.0, 0, 0], [0, 1, 0]]),
    "iso": np.array([[1 / np.sqrt(2), 1 / np.sqrt(2), 0],
                     [-1 / np.sqrt(6), 1 / np.sqrt(6), 2 / np.sqrt(6)]]),
}
_TITLES = {"xz": "front (x–z)", "yz": "side (y–z)", "xy": "top (x–y)",
           "iso": "isometric (from +x, −y, +z)"}
_SHORT = {"xz": "front x–z", "yz": "side y–z", "xy": "top x–y", "iso": "isometric"}
#: the largest magnified displacement, as a fraction of the truss's size
MAGNIFIED_FRACTION = 0.08
#: rod styles by role: (colour, line width, legend label)
STYLES = {"rod": ("0.55", 0.8, "rods"), "actuator": ("tab:green", 2.2, "actuators"),
          "spring": ("tab:orange", 1.6, "springs"),
          "candidate": ("tab:blue", 1.0, "candidate links"),
          "chosen": ("tab:red", 3.0, "chosen active links")}
#: the chosen links that sit at a force or stroke limit: drawn dashed over the chosen style
AT_LIMIT = ("tab:orange", 1.4, "chosen links at their force/stroke limit")


@dataclass(frozen=True)
class TrussShape:
    """Node coordinates (n, dim), rod ends (b, 2) and the flags a drawing shows."""

    coords: np.ndarray
    ends: np.ndarray
    kind: np.ndarray
    node_ids: tuple
    rod_ids: tuple
    supported: np.ndarray
    precision: np.ndarray
    candidate: np.ndarray
    chosen: np.ndarray
    unit: str = "m"

    @property
    def dim(self) -> int:
        return self.coords.shape[1]

    @property
    def size(self) -> float:
        return float(np.ptp(self.coords, axis=0).max()) or 1.0

    @classmethod
    def from_model(cls, model) -> TrussShape:
        """A model as it is: no candidates, nothing chosen."""
        precision = np.zeros(model.n_nodes, dtype=bool)
        precision[[p.node for p in model.precision_points]] = True
        none = np.zeros(model.n_rods, dtype=bool)
        return cls(model.coords, model.rod_nodes, np.array(model.kind), tuple(model.node_ids),
                   tuple(model.rod_ids), model.fixed.any(axis=1), precision, none, none.copy(),
                   model.units.length)

    @classmethod
    def from_frames(cls, nodes: pd.DataFrame, rods: pd.DataFrame, where: str = "nodes.csv"):
        """``nodes.csv`` and ``rods.csv`` of a campaign; returns (shape, before, after): the
        displacements (n, dim) before and after the correction."""
        dim = 3 if any(c.startswith("z_") for c in nodes.columns) else 2
        cols = [unit_column(nodes.columns, a, where) for a in "xyz"[:dim]]
        unit = cols[0][1]
        fields = {}
        for state in ("before", "after"):
            fields[state] = nodes[[unit_column(nodes.columns, f"u{a}_{state}", where)[0]
                                   for a in "xyz"[:dim]]].to_numpy(float)
        ids = nodes["node"].astype(str).tolist()
        index = {n: i for i, n in enumerate(ids)}
        try:
            ends = np.array([[index[a], index[b]] for a, b in
                             zip(rods["node_a"].astype(str), rods["node_b"].astype(str))])
        except KeyError as exc:
            raise ReportError(f"rods.csv: node {exc.args[0]!r} is not in nodes.csv") from None
        precision = (nodes["precision"].astype(bool).to_numpy()
                     if "precision" in nodes.columns else np.zeros(len(nodes), bool))
        shape = cls(nodes[[c for c, _ in cols]].to_numpy(float), ends,
                    rods["kind"].astype(str).to_numpy(), tuple(ids),
                    tuple(rods["rod"].astype(str)),
                    nodes["supported"].fillna("").astype(str).to_numpy() != "", precision,
                    rods["candidate"].astype(bool).to_numpy(),
                    rods["chosen"].astype(bool).to_numpy(), unit)
        return shape, fields["before"], fields["after"]


def views_of(shape: TrussShape, view: str = "all") -> tuple[str, ...]:
    """The views to draw: ``all`` (every view of the truss's dimension) or one name."""
    if shape.dim == 2:
        if view not in ("all", "xy"):
            raise ReportError(f"view {view!r}: a 2D truss has only the view 'xy'")
        return ("xy",)
    if view == "all":
        return VIEWS
    if view not in VIEWS:
        raise ReportError(f"view {view!r}: expected one of all, {', '.join(VIEWS)}")
    return (view,)


def project(x: np.ndarray, view: str) -> np.ndarray:
    """Screen coordinates (n, 2) of points ``x`` (n, dim) in ``view``."""
    return x if x.shape[1] == 2 else x @ _PROJECTIONS[view].T


def magnification(shape: TrussShape, *fields) -> float:
    """A readable factor (1, 2 or 5 × 10^k) that draws the largest displacement of
    ``fields`` at about ``MAGNIFIED_FRACTION`` of the truss's size."""
    peak = max(float(np.linalg.norm(f, axis=1).max()) for f in fields)
    if not peak > 0:
        return 1.0
    value = MAGNIFIED_FRACTION * shape.size / peak
    exp = np.floor(np.log10(value))
    for m in (5.0, 2.0, 1.0):
        if m * 10 ** exp <= value:
            return float(m * 10 ** exp)
    return float(10 ** exp)


# ---------------------------------------------------------------------------------------
# figures: panels at one scale
# ---------------------------------------------------------------------------------------

@dataclass
class Panel:
    """One axes of a truss figure: its view, the point sets it must hold, its title."""

    view: str
    points: list
    title: str = ""


def truss_figure(rows: list[list[Panel]], unit: str, box: float = 9.0):
    """A figure of panels (``rows`` of :class:`Panel`: e.g. one row per state, one panel
    per view), to be drawn at one scale; returns (figure, axes as ``rows``). Call
    :func:`finish` when everything is drawn.

    When the views are taller than wide the rows are laid out as given (panels side by
    side, as wide as their views); otherwise transposed (panels stacked, as tall as their
    views); the figure is about ``box`` inches along its longer side.
    """
    ext = [[_extent(p) for p in row] for row in rows]
    spans = np.array([hi - lo for row in ext for lo, hi in row])
    pad = 0.08 * max(float(spans.max()), 1e-12)
    tall = spans[:, 1].max() >= spans[:, 0].max()
    cells = {((r, j) if tall else (j, r)): (r, j) for r, row in enumerate(rows)
             for j in range(len(row))}
    n_r, n_c = 1 + max(g[0] for g in cells), 1 + max(g[1] for g in cells)

    def span(g, axis):
        lo, hi = ext[cells[g][0]][cells[g][1]]
        return hi[axis] - lo[axis] + 2 * pad

    widths = [max(span(g, 0) for g in cells if g[1] == c) for c in range(n_c)]
    heights = [max(span(g, 1) for g in cells if g[0] == r) for r in range(n_r)]
    scale = box / max(sum(widths), sum(heights))
    fig = Figure(figsize=(max(scale * sum(widths) + 0.8 * n_c + 0.6, 4.5),
                          max(scale * sum(heights) + 0.7 * n_r + 1.4, 3.5)),
                 layout="constrained")
    FigureCanvasAgg(fig)
    gs = fig.add_gridspec(n_r, n_c, width_ratios=widths, height_ratios=heights)
    axes = [[None] * len(row) for row in rows]
    for g, (r, j) in cells.items():
        ax = fig.add_subplot(gs[g])
        view = rows[r][j].view
        ax.set_title(rows[r][j].title or (_TITLES[view] if len(rows[0]) > 1 or view != "xy"
                                           else ""), fontsize=9)
        if view != "iso":
            ax.set_xlabel(f"{view[0]} ({unit})", fontsize=8)
            ax.set_ylabel(f"{view[1]} ({unit})", fontsize=8)
        else:
            ax.set_xticks([])
            ax.set_yticks([])
            ax.set_xlabel(f"same scale as the other views ({unit})", fontsize=7)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.2)
        lo, hi = ext[r][j]
        ax.set_xlim(lo[0] - pad, hi[0] + pad)
        ax.set_ylim(lo[1] - pad, hi[1] + pad)
        ax._vgt_extent = (lo - pad, hi + pad)          # what finish() must keep in view
        axes[r][j] = ax
    return fig, axes


def finish(fig, axes, labels: list = ()) -> None:
    """Fix the layout (one draw, then no layout engine), give every panel the same scale —
    the largest length per pixel any panel needs to hold its extent — centred on its
    extent, then place the ``labels`` (:func:`place_labels`)."""
    fig.canvas.draw()
    fig.set_layout_engine("none")
    renderer = fig.canvas.get_renderer()
    flat = [ax for row in axes for ax in row]
    boxes = [ax.get_window_extent(renderer) for ax in flat]
    per_px = max(max((hi[0] - lo[0]) / b.width, (hi[1] - lo[1]) / b.height)
                 for ax, b in zip(flat, boxes) for lo, hi in [ax._vgt_extent])
    for ax, b in zip(flat, boxes):
        c = 0.5 * (ax._vgt_extent[0] + ax._vgt_extent[1])
        ax.set_xlim(c[0] - 0.5 * b.width * per_px, c[0] + 0.5 * b.width * per_px)
        ax.set_ylim(c[1] - 0.5 * b.height * per_px, c[1] + 0.5 * b.height * per_px)
        if ax.get_xticks().size:                            # not the isometric view
            ax.xaxis.set_major_locator(MaxNLocator(max(2, int(b.width / 70))))
            ax.yaxis.set_major_locator(MaxNLocator(max(2, int(b.height / 70))))
    place_labels(fig, list(labels))


def _extent(panel: Panel):
    pts = np.vstack([project(p, panel.view) for p in panel.points])
    return pts.min(axis=0), pts.max(axis=0)


# ---------------------------------------------------------------------------------------
# what a panel shows
# ---------------------------------------------------------------------------------------

def roles(shape: TrussShape) -> dict[str, np.ndarray]:
    """Rod masks by role, in drawing order (later ones on top): plain rods, springs,
    actuators, candidate links, chosen links."""
    plain = ~shape.candidate & ~shape.chosen
    return {"rod": plain & (shape.kind == "rod"), "spring": plain & (shape.kind == "spring"),
            "actuator": ~shape.chosen & (shape.kind == "actuator"),
            "candidate": shape.candidate & ~shape.chosen & (shape.kind != "actuator"),
            "chosen": shape.chosen}


def draw_truss(ax, shape: TrussShape, x: np.ndarray, view: str, faint: bool = False) -> None:
    """The rods of ``shape`` at coordinates ``x`` (n, dim) by role, its supports and
    precision points, projected to ``view``; ``faint``: the undeformed shape, dashed."""
    p = project(x, view)
    if faint:
        ax.add_collection(LineCollection(p[shape.ends], colors="0.75", linewidths=0.8,
                                         linestyles="dashed", zorder=1))
        return
    for role, mask in roles(shape).items():
        if mask.any():
            color, width, _ = STYLES[role]
            ax.add_collection(LineCollection(p[shape.ends[mask]], colors=color,
                                             linewidths=width, zorder=2))
    sup = shape.supported
    ax.plot(p[sup, 0], p[sup, 1], "k^", ms=7, zorder=4)
    if shape.precision.any():
        ax.plot(p[shape.precision, 0], p[shape.precision, 1], "o", mfc="none", mec="m",
                ms=10, mew=1.5, zorder=4)


def draw_arrows(ax, x: np.ndarray, forces: np.ndarray, view: str, length: float) -> None:
    """Arrows of the nodal ``forces`` (n, dim) at ``x``, the largest ``length`` long
    (projected to ``view``: a force along the line of sight is drawn as a dot)."""
    loaded = np.flatnonzero(np.any(forces != 0, axis=1))
    if loaded.size == 0:
        return
    tail = project(x[loaded], view)
    d = project(arrow_tips(x, forces, length)[loaded], view) - tail
    ax.quiver(tail[:, 0], tail[:, 1], d[:, 0], d[:, 1], angles="xy", scale_units="xy",
              scale=1, color="tab:purple", width=0.006, zorder=5)
    ax.plot(tail[:, 0], tail[:, 1], ".", color="tab:purple", ms=4, zorder=5)


def arrow_tips(x: np.ndarray, forces: np.ndarray, length: float) -> np.ndarray:
    """The arrow tips (n, dim) of :func:`draw_arrows`: ``x`` plus the forces scaled so that
    the largest is ``length`` long (``x`` itself where there is no force)."""
    peak = float(np.linalg.norm(forces, axis=1).max())
    return x + forces * (length / peak) if peak > 0 else x.copy()


def legend_handles(shape: TrussShape, loads: bool = False, undeformed: bool = False) -> list:
    """Legend entries for what the drawings of ``shape`` show."""
    handles = [Line2D([], [], color=STYLES[r][0], lw=STYLES[r][1], label=STYLES[r][2])
               for r, mask in roles(shape).items() if mask.any()]
    if undeformed:
        handles.append(Line2D([], [], color="0.75", lw=0.8, ls="--", label="undeformed"))
    if shape.supported.any():
        handles.append(Line2D([], [], color="k", marker="^", ls="", label="supports"))
    if shape.precision.any():
        handles.append(Line2D([], [], marker="o", mfc="none", mec="m", mew=1.5, ms=9, ls="",
                              label="precision points"))
    if loads:
        handles.append(Line2D([], [], color="tab:purple", marker=r"$\rightarrow$", ms=12,
                              ls="", label="loads"))
    return handles


def add_legend(fig, handles: list) -> None:
    """The legend under the panels, inside the figure, in as few rows as fit."""
    fig.legend(handles=handles, loc="outside lower center", fontsize=8,
               ncols=min(len(handles), 4), frameon=False)


# ---------------------------------------------------------------------------------------
# labels that do not collide
# ---------------------------------------------------------------------------------------

#: label places tried around an anchor, in points: beside it, then further with a leader
_RINGS = (5.0, 16.0, 30.0, 46.0)
_DIRECTIONS = np.array([[1, 1], [1, -1], [-1, 1], [-1, -1], [1, 0], [-1, 0], [0, 1],
                        [0, -1]], dtype=float)


def place_labels(fig, requests: list) -> None:
    """Place labels on their axes without overlaps; ``requests``: (axes, anchors (k, 2) in
    data coordinates, texts, colour) each, on a figure whose layout is fixed (:func:`finish`),
    so that screen positions stay where they were measured."""
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    taken, omitted = [], {}
    for ax, anchors, texts, color in requests:
        box = ax.get_window_extent(renderer)
        omitted.setdefault(ax, 0)
        order = np.lexsort((anchors[:, 0], -anchors[:, 1])) if len(anchors) else []
        for k in order:
            if not _place_one(ax, anchors[k], str(texts[k]), color, box, taken, renderer):
                omitted[ax] += 1
    for ax, n in omitted.items():
        if n:
            ax.text(0.01, 0.01, f"{n} label{'s' * (n > 1)} left out (no room)",
                    transform=ax.transAxes, fontsize=6, color="0.3", va="bottom")


def _place_one(ax, anchor, text: str, color, box, taken: list, renderer) -> bool:
    """Try the places of :data:`_RINGS` × :data:`_DIRECTIONS` around ``anchor``; draw the
    label at the first whose text box (measured once, moved arithmetically on screen) is
    inside ``box`` and overlaps nothing in ``taken``."""
    probe = ax.text(0, 0, text, fontsize=7)
    size = probe.get_window_extent(renderer)
    probe.remove()
    w, h = size.width, size.height
    px = ax.figure.dpi / 72.0                                    # pixels per point
    x, y = ax.transData.transform(anchor)
    for ring in _RINGS:
        for dx, dy in _DIRECTIONS:
            x0 = x + dx * ring * px - (0.0 if dx > 0 else w if dx < 0 else 0.5 * w)
            y0 = y + dy * ring * px - (0.0 if dy > 0 else h if dy < 0 else 0.5 * h)
            bb = Bbox.from_bounds(x0, y0, w, h).expanded(1.12, 1.25)
            inside = (bb.x0 >= box.x0 and bb.x1 <= box.x1 and bb.y0 >= box.y0
                      and bb.y1 <= box.y1)
            if inside and not any(bb.overlaps(t) for t in taken):
                ax.annotate(text, anchor, xytext=(dx * ring, dy * ring),
                            textcoords="offset points", fontsize=7, color=color, zorder=6,
                            ha="left" if dx > 0 else "right" if dx < 0 else "center",
                            va="bottom" if dy > 0 else "top" if dy < 0 else "center",
                            bbox=dict(boxstyle="square,pad=0.05", fc="white", ec="none",
                                      alpha=0.75),
                            arrowprops=None if ring == _RINGS[0] else
                            dict(arrowstyle="-", color=color, lw=0.5, shrinkA=0, shrinkB=1))
                taken.append(bb)
                return True
    return False


# ---------------------------------------------------------------------------------------
# the two drawings: the truss, its deformed shapes
# ---------------------------------------------------------------------------------------

def structure_figure(shape: TrussShape, title: str, view: str = "all", ids: bool = False,
                     forces: np.ndarray | None = None,
                     saturated: dict | None = None) -> Figure:
    """The truss in its views: rods by role, supports, precision points, the chosen links'
    ids (every node and rod id with ``ids``) and, given nodal ``forces`` (n, dim), the loads
    as arrows (the largest 15 % of the truss's size long). ``saturated``: {link: (scenarios
    at its limit, scenarios)} of chosen links at a force or stroke limit, drawn dashed over
    and labelled with the count."""
    saturated = saturated or {}
    views = views_of(shape, view)
    extra = [] if forces is None else [arrow_tips(shape.coords, forces, 0.15 * shape.size)]
    fig, axes = truss_figure([[Panel(v, [shape.coords, *extra]) for v in views]], shape.unit)
    requests = []
    for ax, v in zip(axes[0], views):
        draw_truss(ax, shape, shape.coords, v)
        at_limit = np.isin(shape.rod_ids, list(saturated)) & shape.chosen
        if at_limit.any():
            ax.add_collection(LineCollection(project(shape.coords, v)[shape.ends[at_limit]],
                                             colors=AT_LIMIT[0], linewidths=AT_LIMIT[1],
                                             linestyles="dashed", zorder=3))
        if forces is not None:
            draw_arrows(ax, shape.coords, forces, v, 0.15 * shape.size)
        requests += _label_requests(ax, shape, shape.coords, v, ids, saturated)
    fig.suptitle(title, fontsize=10)
    handles = legend_handles(shape, loads=forces is not None)
    if saturated:
        handles.append(Line2D([], [], color=AT_LIMIT[0], lw=AT_LIMIT[1], ls="--",
                              label=AT_LIMIT[2]))
    add_legend(fig, handles)
    finish(fig, axes, requests)
    return fig


def deformed_figure(shape: TrussShape, states: list[tuple[str, np.ndarray]], title: str,
                    view: str = "all", forces: np.ndarray | None = None) -> Figure:
    """The deformed shapes ``states`` ((caption, displacements (n, dim)) each) over the
    undeformed truss (dashed), all magnified by one factor chosen by :func:`magnification`
    and stated in the title with the largest displacement of each: one row of views per
    state, or with one view the states side by side. ``forces``: nodal loads drawn as
    arrows on the deformed shapes."""
    views = views_of(shape, view)
    scale = magnification(shape, *(f for _, f in states))
    drawn = [shape.coords + scale * f for _, f in states]
    largest = [f"{float(np.linalg.norm(f, axis=1).max()):.3g} {shape.unit} {caption}"
               for caption, f in states]
    tips = [] if forces is None else [arrow_tips(x, forces, 0.15 * shape.size) for x in drawn]
    cells = [[(Panel(v, [shape.coords, *drawn, *tips], caption if len(views) == 1 else
                     _TITLES[v] if len(states) == 1 else f"{caption}\n{_SHORT[v]}"), v, x)
              for v in views] for (caption, _), x in zip(states, drawn)]
    if len(views) == 1:                 # one view: the states side by side (or stacked)
        cells = [[row[0] for row in cells]]
    fig, axes = truss_figure([[c[0] for c in row] for row in cells], shape.unit)
    for row, ax_row in zip(cells, axes):
        for (_, v, x), ax in zip(row, ax_row):
            draw_truss(ax, shape, shape.coords, v, faint=True)
            draw_truss(ax, shape, x, v)
            if forces is not None:
                draw_arrows(ax, x, forces, v, 0.15 * shape.size)
    fig.suptitle(f"{title}\nlargest displacement {', '.join(largest)}; drawn magnified "
                 f"× {scale:g} (undeformed: dashed)", fontsize=10)
    add_legend(fig, legend_handles(shape, loads=forces is not None, undeformed=True))
    finish(fig, axes)
    return fig


def _label_requests(ax, shape: TrussShape, x: np.ndarray, view: str, ids: bool,
                    saturated: dict | None = None) -> list:
    """The labels of one panel: the chosen links' ids (with the scenarios in which a link
    sits at its limit, from ``saturated``); with ``ids`` every rod's and node's."""
    p = project(x, view)
    mid = p[shape.ends].mean(axis=1)
    rods = np.ones(len(shape.ends), bool) if ids else shape.chosen
    saturated = saturated or {}
    text = [f"{r} (at limit in {saturated[r][0]}/{saturated[r][1]})" if r in saturated else r
            for r in np.array(shape.rod_ids)[rods]]
    out = [(ax, mid[rods], np.array(text),
            STYLES["chosen"][0] if not ids else "0.15")]
    if ids:
        out.append((ax, p, np.array(shape.node_ids), "tab:blue"))
    return out
