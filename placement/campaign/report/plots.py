"""The plots of a campaign, drawn from its CSV files alone (``vgt report FOLDER``).

Reads, in the output folder (through :mod:`placement.campaign.report.results_folder`, every cell of
the columns read checked by :mod:`placement.campaign.report.results_reader`): ``placements.csv``
(one row per method and u; the row with ``featured`` true is the placement the geometry plots
show), ``scenarios.csv`` (β of each result in every scenario), ``history.csv`` (the search
paths), ``nodes.csv`` (the featured placement's worst configuration: coordinates, supports,
displacements before and after the correction) and ``rods.csv`` (ends, kind, candidate and
chosen flags). No model file is needed: the units are read from the column names (``x_m``,
:mod:`placement.campaign.tables.columns`).
Writes (matplotlib, PNG, atomically), then the HTML page (:mod:`placement.campaign.report.html`):

* ``truss.png`` — the truss at its worst configuration, candidate and chosen links drawn;
  a 3D truss in its front, side, top and isometric views at one scale
  (:mod:`placement.campaign.report.truss_views`);
* ``deformed.png`` — the deformed shape before and after correction, one factor of
  magnification for both, stated in the title;
* ``convergence.png`` — every method's whole search path at the featured u against the
  placements evaluated (log scale): the GA's starts laid end to end, each from its setup
  (single-link profile, elimination seeds) through its generations, best so far and
  population mean, then the final polish to its result; the baselines' paths; every result
  as a marker; the reference placement as a dashed line;
* ``beta_scenarios.png`` — β of each method's placement at the featured u per configuration
  and load set, a heat map per method with the worst scenario marked;
* ``beta_u.png`` — the objective against the number of links u (integer ticks), per method.
* after a refinement, ``refinement.png`` and (two actuators) ``workspace.png``, β over the
  actuator box (:mod:`placement.campaign.report.refinement_plots`).

With the residual measure (``measure``/``unit`` columns of ``placements.csv``) the objective
axes show the residual; with a requirement (``requirement``) ``beta_u.png`` draws it as a
line.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import Normalize
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from placement.campaign.folder.outputs import write_figure
from placement.campaign.report.html import write_html_report
from placement.campaign.report.refinement_plots import refine_figures
from placement.campaign.report.results_folder import Tables, scenario_grid, search_path
from placement.campaign.report.truss_views import deformed_figure, structure_figure
from placement.campaign.tables.columns import beta_label

PLOTS = ("truss.png", "deformed.png", "convergence.png", "beta_scenarios.png", "beta_u.png")
#: markers per method (study order), sizes shrinking so that coinciding ones stay visible
MARKERS = ("o", "s", "D", "^", "v", "P", "X", "*")



def draw_report(folder, view: str = "all") -> list[Path]:
    """Draw every plot of the results folder from its CSV files and write ``report.html``;
    return the paths written. ``view``: the truss views
    (:mod:`~placement.campaign.report.truss_views`)."""
    t = Tables(folder)
    f = t.featured
    figures = {
        "truss.png": structure_figure(t.shape, t.featured_caption(), view,
                                      saturated=t.saturated),
        "deformed.png": deformed_figure(
            t.shape, [("before correction", t.before), ("after correction", t.after)],
            f"Deformed shape: {f['method']}, u = {t.u}, configuration "
            f"{f['worst_configuration']}, load set {f['worst_load_set']}", view),
        "convergence.png": convergence_figure(t),
        "beta_scenarios.png": scenario_figure(t),
        "beta_u.png": u_figure(t),
        **refine_figures(t),
    }
    paths = [write_figure(t.folder / name, fig) for name, fig in figures.items()]
    return paths + [write_html_report(t)]


def method_styles(methods) -> dict:
    """(colour, marker, size) per method in order of first appearance (study order): sizes
    shrink along the list, so a later marker drawn on an earlier one leaves a ring."""
    methods = list(dict.fromkeys(methods))
    return {m: (f"C{k % 10}", MARKERS[k % len(MARKERS)], max(11.0 - 2.2 * k, 4.0))
            for k, m in enumerate(methods)}


# ---------------------------------------------------------------------------------------
# convergence
# ---------------------------------------------------------------------------------------

def convergence_figure(t: Tables) -> Figure:
    """Every method's path at the featured u (see :func:`search_path`), its result as a
    marker at its total evaluations (joined to the path by a thin line: the GA's polish,
    a method's last step), the reference as a dashed line."""
    u = t.u
    fig = Figure(figsize=(9, 5.2), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    styles = method_styles(t.placements["method"])
    rows = t.placements[t.placements["u"] == u]
    for _, row in rows.iterrows():
        method, value = row["method"], float(row["objective"])
        color, marker, size = styles[method]
        if method == "reference":
            ax.axhline(value, ls="--", color="0.4", label=f"reference placement ({value:.4g})")
            continue
        path = search_path(t.history, method, u)
        end = float(row["evaluations"])
        if path["x"].size:
            ax.step(path["x"], path["best"], where="post", color=color, lw=1.6,
                    label=f"{method}: best so far")
            ax.plot([path["x"][-1], end], [path["best"][-1], value], color=color, lw=0.8,
                    ls="-")
            if method == "ga":
                _ga_starts(ax, path, color)
        ax.plot([end], [value], marker, ms=size, color=color, mfc=color if size < 8 else "none",
                mew=1.8, ls="", zorder=5, label=f"{method}: result ({value:.4g}, "
                f"{int(end):,} evaluations)")
    ax.set_xscale("log")
    values = np.concatenate([t.history.loc[t.history["u"] == u, "best"].to_numpy(float),
                             rows["objective"].to_numpy(float)])
    _log_if_wide(ax, values)
    ax.set_xlabel("placements evaluated (a method's starts one after the other)")
    ax.set_ylabel(t.objective_label)
    ax.set_title(f"Convergence of every method, u = {u}", fontsize=10)
    ax.grid(alpha=0.3, which="both")
    fig.legend(loc="outside right upper", fontsize=7)
    return fig


def _ga_starts(ax, path: dict, color) -> None:
    """The GA's population mean, and where each start begins (dotted, numbered): between
    that line and the start's first generation lies its setup (the single-link profile,
    the elimination seeds and the descent of the first best)."""
    ax.plot(path["x"], path["mean"], ":", color=color, lw=0.9, label="ga: population mean")
    for k, (x0, x1) in enumerate(zip(path["offsets"], path["starts"])):
        x0 = max(x0, 1.0)
        ax.axvline(x0, color=color, lw=0.8, ls=(0, (1, 3)),
                   label="ga: a start begins" if k == 0 else None)
        ax.axvspan(x0, x1, ymin=0.0, ymax=0.035, color=color, alpha=0.35, lw=0,
                   label="ga: setup of a start (profile, elimination seeds)" if k == 0
                   else None)
        ax.annotate(f"start {k + 1}", (x0, 1.0), xycoords=("data", "axes fraction"),
                    xytext=(2, -2), textcoords="offset points", fontsize=7, color=color,
                    va="top")


def _log_if_wide(ax, values: np.ndarray) -> None:
    """A logarithmic y axis when the (positive) values span more than a decade."""
    values = values[np.isfinite(values)]
    if values.size and values.min() > 0 and values.max() > 10 * values.min():
        ax.set_yscale("log")


# ---------------------------------------------------------------------------------------
# per scenario, against u
# ---------------------------------------------------------------------------------------

def scenario_figure(t: Tables) -> Figure:
    """One heat map per method at the featured u: β per configuration and load set (the
    longer of the two across), one colour scale for all, the worst scenario of each
    outlined, the values written in the cells when there are at most 60."""
    u = t.u
    methods = list(dict.fromkeys(t.scenarios.loc[t.scenarios["u"] == u, "method"]))
    grids = [scenario_grid(t.scenarios, m, u) for m in methods]
    configs, loads, _ = grids[0]
    across = len(configs) >= len(loads)
    n_x, n_y = (len(configs), len(loads)) if across else (len(loads), len(configs))
    written = n_x * n_y <= 60 and n_x <= 16      # few cells: the values written in them
    cell = 0.75 if written else min(0.3, 11.0 / max(n_x, 1))
    fig = Figure(figsize=(max(n_x * cell + 2.5, 6.0),
                          len(methods) * (max(n_y * cell, 0.5) + 0.9) + 1.2),
                 layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(len(methods), 1, squeeze=False)[:, 0]
    values = np.concatenate([g.ravel() for _, _, g in grids])
    norm = Normalize(np.nanmin(values), np.nanmax(values))
    for ax, method, (cs, ls, grid) in zip(axes, methods, grids):
        img = grid.T if across else grid
        im = ax.imshow(img, aspect="auto", cmap="viridis", norm=norm, interpolation="nearest")
        worst = np.unravel_index(np.nanargmax(img), img.shape)
        ax.add_patch(_outline(worst[1], worst[0]))
        if written:
            for (i, j), v in np.ndenumerate(img):
                ax.text(j, i, f"{v:.3g}", ha="center", va="center", fontsize=7,
                        color="white" if norm(v) < 0.6 else "black")
        xl, yl = (cs, ls) if across else (ls, cs)
        _ticks(ax.set_xticks, ax.set_xticklabels, xl)
        _ticks(ax.set_yticks, ax.set_yticklabels, yl)
        ax.tick_params(labelsize=7)
        ax.set_ylabel("load set" if across else "configuration", fontsize=8)
        ax.set_title(f"{method}: worst {float(np.nanmax(img)):.4g} (outlined), "
                     f"mean {float(np.nanmean(img)):.4g}", fontsize=9)
    axes[-1].set_xlabel("configuration" if across else "load set", fontsize=8)
    fig.colorbar(im, ax=list(axes), label=beta_label(t.featured["objective_kind"]),
                 shrink=0.9)
    fig.suptitle(f"β of each method's placement in every scenario, u = {u}", fontsize=10)
    return fig


def _outline(x: int, y: int):
    from matplotlib.patches import Rectangle
    return Rectangle((x - 0.5, y - 0.5), 1, 1, fill=False, ec="red", lw=2)


def _ticks(set_ticks, set_labels, labels, most: int = 30) -> None:
    """Tick every label, or every k-th when there are more than ``most``."""
    step = max(1, int(np.ceil(len(labels) / most)))
    at = np.arange(0, len(labels), step)
    set_ticks(at)
    set_labels([labels[i] for i in at])


def u_figure(t: Tables) -> Figure:
    """The objective against u per method: integer ticks, shrinking markers so that
    coinciding methods stay visible, the reference as its own marker."""
    fig = Figure(figsize=(7.5, 4.8), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    styles = method_styles(t.placements["method"])
    for method, rows in t.placements.groupby("method", sort=False):
        rows = rows.sort_values("u")
        color, marker, size = styles[method]
        ax.plot(rows["u"], rows["objective"], marker=marker, ms=size, color=color,
                mfc="none" if size >= 8 else color, mew=1.6,
                ls="" if method == "reference" else "-", lw=1, label=method)
    us = sorted(set(t.placements["u"].astype(int)))
    if len(us) <= 20:
        ax.set_xticks(us)                    # every u run
    else:
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel("number of active links u")
    ax.set_ylabel(t.objective_label)
    values = t.placements["objective"].to_numpy(float)
    if "requirement" in t.placements.columns:
        need = float(t.placements["requirement"].iloc[0])
        unit = t.placements["unit"].iloc[0] if "unit" in t.placements.columns else ""
        ax.axhline(need, ls="--", color="k", lw=1.2, label=f"requirement ({need:g} {unit})")
        values = np.append(values, need)
    _log_if_wide(ax, values)
    ax.set_title("Objective against the number of active links", fontsize=10)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    return fig
