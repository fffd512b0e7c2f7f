"""The plots of a campaign, drawn from its CSV files alone (``vgt report FOLDER``).

Reads, in the output folder: ``placements.csv`` (one row per method and u; the row with
``featured`` true is the placement the geometry plots show), ``scenarios.csv`` (β of each
best placement in every scenario), ``history.csv`` (per generation), ``nodes.csv`` (the
featured placement's worst configuration: coordinates, supports, displacements before and
after the correction) and ``rods.csv`` (ends, kind, candidate and chosen flags). No model
file is needed. Writes (matplotlib, PNG, atomically; 3D trusses in their x-y projection):

* ``truss.png`` — the truss at its worst configuration, candidate and chosen links drawn;
* ``deformed.png`` — the deformed shape before and after correction, magnified (the factor
  is in the title);
* ``convergence.png`` — the GA's best and population mean against evaluations (first start),
  the baselines' search paths, every method's result as a point at its number of
  evaluations and the reference placement as a dashed line;
* ``beta_scenarios.png`` — β of each method's placement in every scenario (featured u);
* ``beta_u.png`` — the objective against the number of links u, per method.

With the residual measure (``measure``/``unit`` columns of ``placements.csv``) the objective
axes and ``beta_scenarios.png`` show the residual; with a requirement (``requirement``)
``beta_u.png`` draws it as a line; with force or stroke limits (``links.csv`` has
``saturated``) ``truss.png`` marks the chosen links that sit at their bound in some scenario.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure


from placement.errors import ReportError

from placement.campaign.outputs import write_figure

PLOTS = ("truss.png", "deformed.png", "convergence.png", "beta_scenarios.png", "beta_u.png")
#: the largest magnified displacement, as a fraction of the truss's size
MAGNIFIED_FRACTION = 0.08



#: columns read as text whatever they look like (ids such as "01" stay as written)
_TEXT = {c: str for c in ("method", "links", "configuration", "load_set", "worst_configuration",
                          "worst_load_set", "node", "rod", "node_a", "node_b", "kind",
                          "component", "supported", "objective_kind", "aggregate",
                          "measure", "unit", "limit")}


def _read(folder: Path, name: str) -> pd.DataFrame:
    path = folder / name
    try:
        return pd.read_csv(path, keep_default_na=False, na_values=[""], dtype=_TEXT)
    except FileNotFoundError:
        raise ReportError(f"{folder}: {name} is missing (is this the output folder of "
                          f"`vgt place`?)") from None
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise ReportError(f"{path}: not a readable CSV file ({exc})") from None


def _columns(frame: pd.DataFrame, name: str, cols) -> None:
    missing = [c for c in cols if c not in frame.columns]
    if missing:
        raise ReportError(f"{name}: column {missing[0]!r} is missing")


def draw_report(folder) -> list[Path]:
    """Draw every plot of the results folder from its CSV files; return the PNG paths."""
    folder = Path(folder)
    if not folder.is_dir():
        raise ReportError(f"{folder}: no such results folder")
    placements = _read(folder, "placements.csv")
    _columns(placements, "placements.csv", ("method", "u", "links", "objective",
                                            "objective_kind", "aggregate", "evaluations",
                                            "worst_configuration", "worst_load_set",
                                            "worst_beta", "featured"))
    scenarios = _read(folder, "scenarios.csv")
    _columns(scenarios, "scenarios.csv", ("method", "u", "scenario", "configuration",
                                          "load_set", "beta"))
    history = _read(folder, "history.csv")
    _columns(history, "history.csv", ("method", "u", "generation", "evaluations", "best",
                                      "mean"))
    nodes = _read(folder, "nodes.csv")
    rods = _read(folder, "rods.csv")
    _columns(rods, "rods.csv", ("rod", "node_a", "node_b", "kind", "candidate", "chosen"))
    featured = placements[placements["featured"].astype(bool)]
    if len(featured) != 1:
        raise ReportError(f"placements.csv: expected one featured row, found {len(featured)}")
    feat = featured.iloc[0]
    shape = _Shape(nodes, rods)
    residual = "measure" in placements.columns and feat["measure"] == "residual"
    what = f"residual ({feat['unit']})" if residual else "β"
    label = f"{feat['aggregate']} {what} over the scenarios ({feat['objective_kind']} objective)"
    shape.saturated = _saturated(folder, feat, shape)
    figures = {
        "truss.png": _truss_figure(shape, feat),
        "deformed.png": _deformed_figure(shape, feat),
        "convergence.png": _convergence_figure(history, placements, int(feat["u"]), label),
        "beta_scenarios.png": _scenario_figure(scenarios, int(feat["u"]),
                                               feat["unit"] if residual else None),
        "beta_u.png": _u_figure(placements, label),
    }
    return [write_figure(folder / name, fig) for name, fig in figures.items()]


def _saturated(folder: Path, feat, shape) -> dict:
    """{rod id: (scenarios at the bound, scenarios)} of the featured placement's links that
    sit at their bound in some scenario (``links.csv`` with limits); {} without limits."""
    path = folder / "links.csv"
    if not path.is_file():
        return {}
    links = _read(folder, "links.csv")
    if "saturated" not in links.columns:
        return {}
    rows = links[(links["method"] == feat["method"]) & (links["u"] == int(feat["u"]))]
    counts = rows.groupby("link", sort=False)["saturated"].agg(["sum", "size"])
    return {str(k): (int(s), int(n)) for k, (s, n) in counts.iterrows() if s > 0}


class _Shape:
    """Node coordinates, displacements and rod ends (index pairs) from nodes/rods.csv;
    ``saturated`` the chosen links at a limit (:func:`_saturated`)."""

    def __init__(self, nodes: pd.DataFrame, rods: pd.DataFrame):
        self.dim = 3 if "z" in nodes.columns else 2
        axes = "xyz"[:self.dim]
        _columns(nodes, "nodes.csv", ["node", *axes, *(f"u{a}_before" for a in axes),
                                      *(f"u{a}_after" for a in axes), "supported"])
        self.ids = nodes["node"].astype(str).tolist()
        index = {n: i for i, n in enumerate(self.ids)}
        self.x = nodes[list(axes)].to_numpy(float)
        self.before = nodes[[f"u{a}_before" for a in axes]].to_numpy(float)
        self.after = nodes[[f"u{a}_after" for a in axes]].to_numpy(float)
        self.supported = nodes["supported"].fillna("").astype(str).to_numpy()
        self.precision = (nodes["precision"].astype(bool).to_numpy()
                          if "precision" in nodes.columns else np.zeros(len(nodes), bool))
        try:
            self.ends = np.array([[index[a], index[b]] for a, b in
                                  zip(rods["node_a"].astype(str), rods["node_b"].astype(str))])
        except KeyError as exc:
            raise ReportError(f"rods.csv: node {exc.args[0]!r} is not in nodes.csv") from None
        self.rod_ids = rods["rod"].astype(str).to_numpy()
        self.kind = rods["kind"].astype(str).to_numpy()
        self.candidate = rods["candidate"].astype(bool).to_numpy()
        self.chosen = rods["chosen"].astype(bool).to_numpy()
        self.size = float(np.ptp(self.x, axis=0).max()) or 1.0
        self.saturated: dict = {}

    def segments(self, x: np.ndarray, mask=None) -> np.ndarray:
        ends = self.ends if mask is None else self.ends[mask]
        return x[ends][:, :, :2]


def _panel_size(shape: _Shape, box: float = 7.0) -> tuple[float, float]:
    """(width, height) in inches of one truss panel: the truss's aspect ratio fitted into a
    ``box``-inch square, never narrower than 3 in or lower than 2 in."""
    lo, hi = shape.x[:, :2].min(axis=0), shape.x[:, :2].max(axis=0)
    w, h = np.maximum(hi - lo, 0.05 * shape.size)
    k = box / max(w, h)
    return max(float(w * k), 3.0), max(float(h * k), 2.0)


def _truss_axes(ax, title: str, *coords):
    """Equal-aspect axes whose limits hold every point set in ``coords`` (with a margin)."""
    pts = np.vstack([c[:, :2] for c in coords])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    pad = 0.06 * max(float((hi - lo).max()), 1e-12)
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - pad, hi[1] + pad)
    ax.set_aspect("equal", adjustable="box")
    ax.set_title(title, fontsize=9)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.grid(alpha=0.2)


def _draw_truss(ax, shape: _Shape, x: np.ndarray, labels=True):
    plain = ~shape.candidate & ~shape.chosen
    actuator = shape.kind == "actuator"
    styles = [(plain & ~actuator, "0.55", 0.8, "rods"),
              (actuator, "tab:green", 2.2, "actuators"),
              (shape.candidate & ~shape.chosen & ~actuator, "tab:blue", 1.0, "candidate links"),
              (shape.chosen, "tab:red", 3.0, "chosen active links")]
    for mask, color, width, label in styles:
        if mask.any():
            ax.add_collection(LineCollection(shape.segments(x, mask), colors=color,
                                             linewidths=width, label=label))
    sup = shape.supported != ""
    ax.plot(x[sup, 0], x[sup, 1], "k^", ms=8, label="supports")
    if shape.precision.any():
        ax.plot(x[shape.precision, 0], x[shape.precision, 1], "o", mfc="none", mec="m",
                ms=10, mew=1.5, label="precision points")
    at_limit = np.isin(shape.rod_ids, list(shape.saturated)) & shape.chosen
    if at_limit.any():
        ax.add_collection(LineCollection(shape.segments(x, at_limit), colors="tab:orange",
                                         linewidths=1.4, linestyles="dashed",
                                         label="chosen links at their force/stroke limit"))
    if labels:
        mid = x[shape.ends[shape.chosen]].mean(axis=1)
        for (px, py, *_), rid in zip(mid, shape.rod_ids[shape.chosen]):
            text = rid
            if rid in shape.saturated:
                text += " (at limit in {}/{})".format(*shape.saturated[rid])
            ax.annotate(text, (px, py), color="tab:red", fontsize=7, xytext=(3, 3),
                        textcoords="offset points")


def _truss_figure(shape: _Shape, feat) -> Figure:
    w, h = _panel_size(shape)
    fig = Figure(figsize=(w + 2.5, h + 1.0), layout="constrained")
    ax = fig.add_subplot()
    residual = (f"residual {float(feat['worst_residual']):.4g} {feat['unit']}, "
                if "worst_residual" in feat.index else "")
    _truss_axes(ax, f"{feat['method']}, u = {int(feat['u'])}: {feat['links']}\n"
                f"worst scenario: configuration {feat['worst_configuration']}, load set "
                f"{feat['worst_load_set']} ({residual}β = {float(feat['worst_beta']):.4g})",
                shape.x)
    _draw_truss(ax, shape, shape.x)
    fig.legend(*ax.get_legend_handles_labels(), loc="outside right center", fontsize=8)
    return fig


def _deformed_figure(shape: _Shape, feat) -> Figure:
    peak = float(np.linalg.norm(shape.before, axis=1).max())
    scale = _round_scale(MAGNIFIED_FRACTION * shape.size / peak) if peak > 0 else 1.0
    w, h = _panel_size(shape, 6.0)
    stacked = w > 1.6 * h
    fig = Figure(figsize=(w + 0.5, 2 * h + 1.5) if stacked else (2 * w + 0.5, h + 1.5),
                 layout="constrained")
    axes = fig.subplots(2, 1) if stacked else fig.subplots(1, 2)
    drawn = [shape.x, shape.x + scale * shape.before, shape.x + scale * shape.after]
    for ax, field, what in zip(axes, (shape.before, shape.after),
                               ("before correction", "after correction")):
        largest = float(np.linalg.norm(field, axis=1).max())
        _truss_axes(ax, f"{what}:\nlargest displacement {largest:.3g} m", *drawn)
        ax.add_collection(LineCollection(shape.segments(shape.x), colors="0.75",
                                         linewidths=0.8, linestyles="dashed"))
        _draw_truss(ax, shape, shape.x + scale * field, labels=False)
    fig.suptitle(f"Deformed shape, displacements magnified × {scale:g} (undeformed: dashed)\n"
                 f"{feat['method']}, u = {int(feat['u'])}, configuration "
                 f"{feat['worst_configuration']}, load set {feat['worst_load_set']}",
                 fontsize=10)
    return fig


def _round_scale(value: float) -> float:
    """``value`` rounded down to 1, 2 or 5 times a power of ten (a readable factor)."""
    exp = np.floor(np.log10(value))
    for m in (5.0, 2.0, 1.0):
        if m * 10 ** exp <= value:
            return float(m * 10 ** exp)
    return float(10 ** exp)


def _convergence_figure(history, placements, u: int, label: str) -> Figure:
    """GA best and mean per generation (start 0) against evaluations; the other methods'
    search paths (best so far) and their results as points; references as dashed lines."""
    fig = Figure(figsize=(8, 5), layout="constrained")
    ax = fig.add_subplot()
    colors = _method_colors(placements)
    h = history[(history["u"] == u) & (history["method"] != "reference")]
    h = h[h["start"] == 0] if "start" in h.columns else h
    for method, run in h.groupby("method", sort=False):
        if len(run) < 2:
            continue
        ax.plot(run["evaluations"], run["best"], "-", lw=2 if method == "ga" else 1.2,
                color=colors[method], label=f"{method}: best so far")
        if method == "ga":
            ax.plot(run["evaluations"], run["mean"], ":", lw=1, color=colors[method],
                    label="ga: population mean")
    rows = placements[placements["u"] == u]
    for _, row in rows.iterrows():
        if row["method"] == "reference":
            ax.axhline(row["objective"], ls="--", color="0.4",
                       label=f"reference placement ({float(row['objective']):.4g})")
        else:
            ax.plot([row["evaluations"]], [row["objective"]], "o", ms=7,
                    color=colors[row["method"]],
                    label=f"{row['method']}: result ({float(row['objective']):.4g})")
    ax.set_xscale("log")
    _log_if_wide(ax, np.concatenate([h["best"].to_numpy(float), h["mean"].to_numpy(float),
                                     rows["objective"].to_numpy(float)]))
    ax.set_xlabel("placements evaluated")
    ax.set_ylabel(label)
    ax.set_title(f"Convergence, u = {u}", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return fig


def _log_if_wide(ax, values: np.ndarray) -> None:
    """A logarithmic y axis when the (positive) values span more than a decade."""
    values = values[np.isfinite(values)]
    if values.size and values.min() > 0 and values.max() > 10 * values.min():
        ax.set_yscale("log")


def _method_colors(frame) -> dict:
    """One colour per method, in order of first appearance (the study's method order)."""
    methods = list(dict.fromkeys(frame["method"]))
    return {m: f"C{k % 10}" for k, m in enumerate(methods)}


def _scenario_figure(scenarios, u: int, unit: str | None = None) -> Figure:
    """β (or, with ``unit``, the residual) of each method's placement in every scenario."""
    fig = Figure(figsize=(max(6.0, 0.03 * scenarios["scenario"].nunique() + 5), 4.5),
                 layout="constrained")
    ax = fig.add_subplot()
    s = scenarios[scenarios["u"] == u]
    colors = _method_colors(scenarios)
    column, what = ("beta", "β") if unit is None else ("residual", "residual")
    for method, rows in s.groupby("method", sort=False):
        ax.plot(rows["scenario"], rows[column], "o-", ms=4, lw=1, color=colors[method],
                label=method)
    ax.set_xlabel("scenario (configuration × load set)")
    ax.set_ylabel("β = residual / initial" if unit is None else f"residual after correction "
                  f"({unit})")
    ax.set_ylim(bottom=0)
    ax.set_title(f"{what} of each method's placement in every scenario, u = {u}", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return fig


def _u_figure(placements, label: str) -> Figure:
    fig = Figure(figsize=(7, 4.5), layout="constrained")
    ax = fig.add_subplot()
    colors = _method_colors(placements)
    for method, rows in placements.groupby("method", sort=False):
        rows = rows.sort_values("u")
        ax.plot(rows["u"], rows["objective"], "s" if method == "reference" else "o-",
                ms=8 if method == "reference" else 5, color=colors[method], label=method)
    values = placements["objective"].to_numpy(float)
    if "requirement" in placements.columns:
        need = float(placements["requirement"].iloc[0])
        unit = placements["unit"].iloc[0] if "unit" in placements.columns else ""
        ax.axhline(need, ls="--", color="k", lw=1.2, label=f"requirement ({need:g} {unit})")
        values = np.append(values, need)
    ax.set_xlabel("number of active links u")
    ax.set_ylabel(label)
    _log_if_wide(ax, values)
    ax.set_title("Objective against the number of active links", fontsize=10)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    return fig
