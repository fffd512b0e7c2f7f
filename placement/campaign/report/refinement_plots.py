"""The plots of a refinement (:mod:`placement.campaign.phases.refine`), from its CSV files alone.

* ``refinement.png`` — per u: the objective of the sampled choice on the sampled
  configurations (what a sampled study promises), its worst found by the refinement and the
  check, the refined choice's objective and its worst on the check sample;
* ``workspace.png`` — with two actuators in the box: the value of the sampled and of the
  refined choice at the featured u over the actuator box (the check sample, coloured by it),
  with the sampled configurations, the settings that could not be assembled and the
  configurations the refinement added.

The value is what the search minimized — β, or with the residual measure the residual
(check.csv's ``residual_<unit>`` column, whose unit labels the axes); under one-failure, of
the worst single link lost.
"""

from __future__ import annotations

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from placement.campaign.report.results_folder import read_table
from placement.campaign.tables.columns import read_links, unit_column


def refine_figures(t) -> dict:
    """``{name: Figure}`` of the refinement plots of the results folder read by ``t`` (a
    :class:`~placement.campaign.report.results_folder.Tables`; none without ``refinement.csv``),
    at the featured u."""
    folder = t.folder
    if not (folder / "refinement.csv").is_file():
        return {}
    table = read_table(folder, "refinement.csv", (
        "u", "sampled_links", "sampled_objective", "sampled_worst", "refined_links",
        "refined_objective", "check_worst"))
    check = read_table(folder, "check.csv", ("u", "status", "choice", "beta"))
    value = _value_column(check)
    figures = {"refinement.png": _rounds_figure(table, value)}
    axes = [c for c in check.columns if c.startswith("length_")]
    if len(axes) == 2:
        configs = read_table(folder, "configurations.csv", ("status", "source"))
        figures["workspace.png"] = _workspace_figure(check, configs, table, t.u, axes, value)
    return figures


def _value_column(check) -> tuple[str, str]:
    """(column, name) of the value in check.csv: ``beta`` (β), or the residual's column
    (``residual (J)``) when the study minimized the residual."""
    if not any(c.startswith("residual_") for c in check.columns):
        return "beta", "β"
    column, unit = unit_column(check.columns, "residual", "check.csv")
    return column, f"residual ({unit})"


def _axis_label(column: str) -> str:
    """``length_a1_m`` → ``a1 (m)``."""
    name, _, unit = column[len("length_"):].rpartition("_")
    return f"{name} ({unit})" if name else column


def _rounds_figure(table, value) -> Figure:
    fig = Figure(figsize=(7.5, 4.5), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    u = table["u"].to_numpy(int)
    lines = (("sampled_objective", "o-", "C0", "sampled choice, on the sampled configurations"),
             ("sampled_worst", "v--", "C0", "sampled choice, worst found"),
             ("refined_objective", "s-", "C3", "refined choice, with the added configurations"),
             ("check_worst", "x", "C3", "refined choice, worst on the check sample"))
    for column, style, color, label in lines:
        ax.plot(u, table[column].to_numpy(float), style, color=color, ms=6, label=label)
    ax.set_xticks(u)
    ax.set_xlabel("number of active links u")
    ax.set_ylabel(f"worst-case {value[1]}")
    ax.set_title("Refinement: the worst case between the samples", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return fig


def _workspace_figure(check, configs, table, u: int, axes, value) -> Figure:
    fig = Figure(figsize=(11, 4.8), layout="constrained")
    FigureCanvasAgg(fig)
    column, name = value
    rows = check[(check["u"] == u) & (check["status"] == "ok")]
    lo, hi = float(rows[column].min()), float(rows[column].max())
    row = table[table["u"] == u].iloc[0]
    solved = configs["status"] == "ok"
    marks = ((configs[solved & (configs["source"] != "refined")], "o", "white", "sampled"),
             (configs[~solved], "X", "black", "cannot be assembled"),
             (configs[configs["source"] == "refined"], "*", "red", "added by refinement"))
    for k, choice in enumerate(("sampled", "refined")):
        ax = fig.add_subplot(1, 2, k + 1)
        points = rows[rows["choice"] == choice]
        dots = ax.scatter(points[axes[0]], points[axes[1]], c=points[column], s=28,
                          vmin=lo, vmax=hi, cmap="viridis")
        for frame, marker, color, label in marks:
            ax.scatter(frame[axes[0]], frame[axes[1]], marker=marker, s=110 if marker == "*"
                       else 60, c=color, edgecolors="black", linewidths=0.8, label=label)
        worst = points.loc[points[column].idxmax()] if len(points) else None
        links = ", ".join(read_links(row[f"{choice}_links"], "refinement.csv"))
        title = f"{choice} choice ({links})"
        if worst is not None:
            shown = format(float(worst[column]), ".4f" if column == "beta" else ".4g")
            title += f": check max {name.split(' ')[0]} = {shown}"
        ax.set_title(title, fontsize=9)
        ax.set_xlabel(_axis_label(axes[0]))
        ax.set_ylabel(_axis_label(axes[1]))
        fig.colorbar(dots, ax=ax, label=f"worst {name} over the load sets, u = {u}")
    handles, labels = ax.get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=3, fontsize=8)
    return fig
