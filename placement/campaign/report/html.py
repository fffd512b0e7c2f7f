"""``report.html``: one self-contained page per campaign, for a design review.

Written by ``vgt place`` and ``vgt report`` into the output folder, from its CSV files
(:class:`~placement.campaign.report.results_folder.Tables`) and, for the provenance,
``summary.json``. The page opens offline, from the folder, with no server and no network:
plotly.js is embedded in it (``plotly.offline.get_plotlyjs()``), its interactive figures
are plotly figures, and nothing else is loaded (the links to the copied inputs are
relative). Sections:

1. the study and the model: counts, objective, units, the featured placement;
2. β against u: a table (best per u in bold) and the curve per method;
3. the truss (3D for a 3D model: rotate, zoom) at the featured placement's worst
   configuration, with the best placement of every u — a slider picks u;
4. β per configuration × load set: a heat map per result, a menu picks it;
5. the convergence of every method at each u (menu), on the evaluations axis;
6. the links' forces, strokes and utilization: per best placement, each link's peak
   ``|force|`` and ``|stroke|`` over the scenarios, where they occur, and its mean utilization
   (``|f|`` in a scenario over its peak ``|f|``), with a heat map of the featured placement's;
7. actuator sizing (``sizing.csv``): per u, each link of the best placement with its worst
   total axial load in the corrected state, its largest tension and compression, its worst
   stroke, where the worst load and stroke occur, and over how many scenarios;
8. the provenance: versions, seeds, the inputs with their SHA-256 (and their copies),
   the SHA-256 of every CSV file, the compute time.
"""

from __future__ import annotations

import hashlib
import html
import json
from pathlib import Path

import numpy as np
import pandas as pd
import plotly.graph_objects as go
import plotly.io as pio
from plotly.colors import qualitative
from plotly.offline import get_plotlyjs

from placement.campaign.folder.outputs import write_text
from placement.campaign.report.results_folder import Tables, best_per_u, scenario_grid, search_path
from placement.campaign.report.truss_views import STYLES, roles
from placement.campaign.tables.columns import beta_label, unit_column

#: plotly's options for every figure: no logo, no link to an online editor
_CONFIG = {"displaylogo": False, "responsive": True}
_CSS = """
body { font-family: system-ui, sans-serif; margin: 1.5em auto; max-width: 76em;
       color: #222; padding: 0 1em; }
h1 { font-size: 1.5em; } h2 { font-size: 1.2em; margin-top: 2em; border-bottom: 1px solid #ccc; }
table.data { border-collapse: collapse; font-size: 0.85em; margin: 0.6em 0; }
table.data th, table.data td { border: 1px solid #ddd; padding: 0.2em 0.6em; text-align: right; }
table.data th { background: #f3f3f3; } table.data td.text { text-align: left; }
td.best { font-weight: bold; } p.note { color: #555; font-size: 0.85em; }
code { font-size: 0.9em; }
"""


def write_html_report(t: Tables) -> Path:
    """Write ``report.html`` into the folder of ``t``; return its path."""
    summary = _summary(t.folder)
    sections = [
        ("Study and model", _overview(t, summary)),
        (("The residual" if t.residual else "β") + " against the number of active links u",
         _beta_u(t, summary)),
        ("The truss and the chosen links", _truss(t)),
        ("β in every scenario", _heatmap(t)),
        ("Convergence of the methods", _convergence(t)),
        ("Forces, strokes and utilization of the links", _links(t, t.link_rows)),
        ("Actuator sizing", _sizing(t.sizing)),
        ("Provenance", _provenance(t, summary)),
    ]
    title = html.escape(f"vgt campaign: {summary.get('study', t.folder.name)}")
    body = "\n".join(f'<section id="s{k}"><h2>{html.escape(h)}</h2>\n{content}</section>'
                     for k, (h, content) in enumerate(sections, 1))
    page = (f"<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<title>{title}</title><style>{_CSS}</style>\n"
            f"<script type=\"text/javascript\">{get_plotlyjs()}</script></head>\n"
            f"<body><h1>{title}</h1>\n<p>{html.escape(summary.get('description', ''))}</p>\n"
            f"{body}\n</body></html>\n")
    return write_text(t.folder / "report.html", page)


def _summary(folder: Path) -> dict:
    """summary.json, or {} when the folder has none (``vgt report`` needs the CSVs only)."""
    try:
        return json.loads((folder / "summary.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}


# ---------------------------------------------------------------------------------------
# html helpers
# ---------------------------------------------------------------------------------------

def table(header: list, rows: list, text_cols=(0,), best=None, table_id: str = "") -> str:
    """An html table (class ``data``); ``best``: set of (row, column) cells in bold."""
    best = best or set()
    head = "".join(f"<th>{html.escape(str(h))}</th>" for h in header)
    lines = []
    for i, row in enumerate(rows):
        cells = []
        for j, v in enumerate(row):
            cls = " ".join(c for c, on in (("text", j in text_cols), ("best", (i, j) in best))
                           if on)
            cells.append(f'<td class="{cls}">{html.escape(_fmt(v))}</td>')
        lines.append("<tr>" + "".join(cells) + "</tr>")
    ident = f' id="{table_id}"' if table_id else ""
    head = f"<thead><tr>{head}</tr></thead>" if any(str(h) for h in header) else ""
    return (f'<table class="data"{ident}>{head}<tbody>' + "".join(lines)
            + "</tbody></table>")


def _fmt(v) -> str:
    if isinstance(v, (float, np.floating)):
        return "" if not np.isfinite(v) else f"{float(v):.6g}"
    if v is None or v is pd.NA:
        return ""
    return str(v)


def figure(fig: go.Figure, div_id: str, height: int = 520) -> str:
    """A plotly figure as a div (plotly.js is in the page's head)."""
    top = fig.layout.margin.t if fig.layout.margin.t is not None else 50
    fig.update_layout(height=height, margin=dict(l=60, r=30, t=top, b=50),
                      template="plotly_white")
    return pio.to_html(fig, full_html=False, include_plotlyjs=False, div_id=div_id,
                       config=_CONFIG)


def note(text: str) -> str:
    return f'<p class="note">{html.escape(text)}</p>'


def _menu(labels: list[str], visible: list[np.ndarray], active: int, prefix: str,
          slider: bool = False) -> dict:
    """A dropdown (or slider) whose k-th entry shows the traces ``visible[k]``."""
    steps = [dict(label=lab, method="update", args=[{"visible": list(map(bool, vis))}])
             for lab, vis in zip(labels, visible)]
    if slider:
        return {"sliders": [dict(active=active, steps=steps, currentvalue={"prefix": prefix},
                                 pad={"t": 30})]}
    return {"updatemenus": [dict(buttons=steps, active=active, x=0.08, y=1.02,
                                 xanchor="left", yanchor="bottom", direction="down")],
            "annotations": [dict(text=prefix, x=0.0, y=1.04, xref="paper", yref="paper",
                                 showarrow=False, xanchor="left", yanchor="bottom")],
            "margin": dict(t=80)}


# ---------------------------------------------------------------------------------------
# the sections
# ---------------------------------------------------------------------------------------

def _overview(t: Tables, summary: dict) -> str:
    p, f, shape = t.placements, t.featured, t.shape
    kinds = pd.Series(shape.kind).value_counts()
    us = sorted(set(p["u"].astype(int)))
    length = shape.unit
    force = summary.get("units", {}).get("force", "?")
    rows = [
        ("model", summary.get("model", "(no summary.json)")),
        ("dimension", f"{shape.dim}D: {len(shape.node_ids)} nodes, {len(shape.rod_ids)} rods ("
         + ", ".join(f"{n} {k}" for k, n in kinds.items()) + ")"),
        ("candidate rods", int(shape.candidate.sum())),
        ("configurations", t.scenarios["configuration"].nunique()),
        ("load sets", ", ".join(dict.fromkeys(t.scenarios["load_set"]))),
        ("scenarios", t.scenarios["scenario"].nunique()),
        ("objective", f"{f['objective_kind']}: "
         + (f"residual after correction ({f['unit']})" if t.residual
            else beta_label(f['objective_kind']))
         + f", {f['aggregate']} over the scenarios"),
        *_actuator_rows(summary),
        ("u", f"{us[0]} … {us[-1]}" if len(us) > 1 else us[0]),
        ("methods", ", ".join(dict.fromkeys(p["method"]))),
        ("units", f"length {length}, force {force}"),
        ("featured placement", f"{f['method']}, u = {t.u}: "
         + ", ".join(t.links[(f['method'], t.u)])
         + f" — objective {float(f['objective']):.6g}, worst in configuration "
           f"{f['worst_configuration']}, load set {f['worst_load_set']}"),
    ]
    return table(["", ""], rows, text_cols=(0, 1), table_id="overview")


def _actuator_rows(summary: dict) -> list:
    """The overview's rows on force/stroke limits and the requirement (none without)."""
    rows = []
    limits = summary.get("limits")
    if limits:
        rows.append(("force / stroke limits", f"{limits['limited_candidates']} candidate rods "
                     f"limited, bounds {limits['bound_min']:.4g} … {limits['bound_max']:.4g} "
                     f"{summary.get('units', {}).get('force', '')}"))
    if "requirement" in summary:
        rows.append(("requirement", summary["requirement"]["message"]))
    return rows


def _beta_u(t: Tables, summary: dict) -> str:
    p = t.placements
    methods = list(dict.fromkeys(p["method"]))
    best = best_per_u(p)
    us = sorted(best)
    rows, bold = [], set()
    for i, u in enumerate(us):
        at = p[p["u"] == u].set_index("method")["objective"]
        row = [u] + [float(at[m]) if m in at.index else None for m in methods]
        winner = best[u]
        rows.append(row + [winner, ", ".join(t.links[(winner, u)])])
        bold.add((i, 1 + methods.index(winner)))
    fig = go.Figure()
    colors = _colors(methods)
    for k, m in enumerate(methods):
        rows_m = p[p["method"] == m].sort_values("u")
        fig.add_trace(go.Scatter(x=rows_m["u"], y=rows_m["objective"], name=m,
                                 line=dict(color=colors[m]),
                                 mode="markers" if m == "reference" else "lines+markers",
                                 marker=dict(size=max(14 - 3 * k, 5), symbol=k,
                                             line=dict(width=1.5))))
    need = summary.get("requirement")
    if need:
        fig.add_hline(y=need["value"], line=dict(dash="dash", color="black", width=1.2),
                      annotation_text=f"requirement ({need['value']:g} {need['unit']})")
    fig.update_layout(xaxis=dict(title="number of active links u", dtick=1),
                      yaxis=dict(title=t.objective_label))
    header = ["u"] + methods + ["best", "links of the best"]
    return (table(header, rows, text_cols=(len(header) - 2, len(header) - 1), best=bold,
                  table_id="beta-u") + figure(fig, "beta-u-plot", 420))


def _truss(t: Tables) -> str:
    f = t.featured
    return (note(f"Geometry of configuration {f['worst_configuration']} (the featured "
                 f"placement's worst scenario). Drag to rotate, scroll to zoom; the slider "
                 f"picks u and shows that u's best placement; hover a rod for its id.")
            + figure(truss_plot(t), "truss-view", 720))


def truss_plot(t: Tables) -> go.Figure:
    """The truss with every u's best placement, one trace of chosen links per u that a
    slider shows (the featured u at first); Scatter3d for a 3D model, one scale on every
    axis."""
    shape, p = t.shape, t.placements
    best = best_per_u(p)
    us = sorted(best)
    fig = go.Figure()
    base = 0
    for role, mask in roles(shape).items():
        if role != "chosen" and mask.any():
            color, width, label = STYLES[role]
            fig.add_trace(_lines(shape, mask, _css_color(color), width + 1, label))
            base += 1
    fig.add_trace(_points(shape.coords[shape.supported], "supports", "black", "diamond"))
    base += 1
    index = {r: i for i, r in enumerate(shape.rod_ids)}
    for u in us:
        chosen = np.zeros(len(shape.rod_ids), bool)
        chosen[[index[r] for r in t.links[(best[u], u)]]] = True
        fig.add_trace(_lines(shape, chosen, "#d62728", 7,
                             f"chosen links, u = {u} ({best[u]})", visible=u == t.u))
    visible = [np.r_[np.ones(base, bool), np.array(us) == u] for u in us]
    fig.update_layout(**_menu([str(u) for u in us], visible, us.index(t.u), "u = ",
                              slider=True), legend=dict(x=0, y=1))
    if shape.dim == 3:
        unit = shape.unit
        span = np.maximum(np.ptp(shape.coords, axis=0), 1e-9)
        ratio = span / span.max()             # one scale on every axis, the longest 1
        fig.update_layout(scene=dict(
            aspectmode="manual", aspectratio=dict(zip("xyz", ratio.tolist())),
            camera=dict(eye=dict(x=1.0, y=-1.0, z=0.55)),
            xaxis_title=f"x ({unit})", yaxis_title=f"y ({unit})", zaxis_title=f"z ({unit})"))
    else:
        fig.update_layout(xaxis=dict(title=f"x ({shape.unit})"),
                          yaxis=dict(title=f"y ({shape.unit})", scaleanchor="x"))
    return fig


def _lines(shape, mask, color: str, width: float, name: str, visible: bool = True):
    """The rods of ``mask`` as one line trace (segments split by gaps), hover: rod id."""
    ends = shape.ends[mask]
    ids = np.array(shape.rod_ids)[mask]
    n = len(ends)
    xyz = np.full((3 * n, shape.dim), np.nan)
    xyz[0::3], xyz[1::3] = shape.coords[ends[:, 0]], shape.coords[ends[:, 1]]
    text = np.repeat(ids, 3).astype(object)
    common = dict(mode="lines", name=name, text=text, hoverinfo="text+name",
                  line=dict(color=color, width=width), visible=visible)
    if shape.dim == 3:
        return go.Scatter3d(x=xyz[:, 0], y=xyz[:, 1], z=xyz[:, 2], **common)
    return go.Scatter(x=xyz[:, 0], y=xyz[:, 1], **common)


def _points(x: np.ndarray, name: str, color: str, symbol: str):
    common = dict(mode="markers", name=name, marker=dict(color=color, size=6, symbol=symbol))
    if x.shape[1] == 3:
        return go.Scatter3d(x=x[:, 0], y=x[:, 1], z=x[:, 2], **common)
    return go.Scatter(x=x[:, 0], y=x[:, 1], **common)


def _colors(methods) -> dict:
    """One colour per method, in order of first appearance (as in the PNG plots)."""
    return {m: qualitative.D3[k % len(qualitative.D3)]
            for k, m in enumerate(dict.fromkeys(methods))}


def _css_color(mpl: str) -> str:
    """A matplotlib colour name of the drawings as CSS."""
    from matplotlib.colors import to_hex
    return to_hex(mpl)


def _heatmap(t: Tables) -> str:
    s = t.scenarios
    results = list(dict.fromkeys(zip(s["method"], s["u"].astype(int))))
    fig = go.Figure()
    zmin, zmax = float(s["beta"].min()), float(s["beta"].max())
    featured = (t.featured["method"], t.u)
    label = beta_label(t.featured["objective_kind"]).replace(" (", "<br>(")
    for m, u in results:
        configs, loads, grid = scenario_grid(s, m, u)
        fig.add_trace(go.Heatmap(z=grid.T, x=configs, y=loads, zmin=zmin, zmax=zmax,
                                 colorscale="Viridis", visible=(m, u) == featured,
                                 colorbar=dict(title=label), name=f"{m}, u = {u}",
                                 hovertemplate="configuration %{x}<br>load set %{y}<br>"
                                               "β = %{z:.6g}<extra></extra>"))
    visible = [np.arange(len(results)) == k for k in range(len(results))]
    active = results.index(featured)
    fig.update_layout(**_menu([f"{m}, u = {u}" for m, u in results], visible, active,
                              "result:"),
                      xaxis=dict(title="configuration", type="category"),
                      yaxis=dict(title="load set", type="category", autorange="reversed"))
    return (note(f"{beta_label(t.featured['objective_kind'])} of one result in every "
                 f"scenario; one colour scale for all results; the menu picks the result.")
            + figure(fig, "scenario-heatmap", 460))


def _convergence(t: Tables) -> str:
    """Every method's path at each u (:func:`search_path`: a method's starts one after the
    other) and its result; the reference as a dashed line; a menu picks u."""
    p = t.placements
    us = sorted(set(p["u"].astype(int)))
    colors = _colors(p["method"])
    right = max(float(p["evaluations"].max()), 10.0)
    fig = go.Figure()
    owner = []
    for u in us:
        for k, (_, row) in enumerate(p[p["u"] == u].iterrows()):
            m, value = row["method"], float(row["objective"])
            if m == "reference":
                traces = [go.Scatter(x=[1, right], y=[value, value], mode="lines",
                                     line=dict(dash="dash", color="#666"),
                                     name=f"reference placement ({value:.4g})")]
            else:
                path = search_path(t.history, m, u)
                traces = [go.Scatter(x=np.r_[path["x"], row["evaluations"]],
                                     y=np.r_[path["best"], value], mode="lines",
                                     line=dict(shape="hv", color=colors[m]),
                                     name=f"{m}: best so far")] if path["x"].size else []
                traces.append(go.Scatter(x=[row["evaluations"]], y=[value], mode="markers",
                                         marker=dict(size=max(14 - 3 * k, 5), color=colors[m],
                                                     symbol=k),
                                         name=f"{m}: result ({value:.4g})"))
            for trace in traces:
                trace.visible = u == t.u
                fig.add_trace(trace)
                owner.append(u)
    owner = np.array(owner)
    fig.update_layout(**_menu([f"u = {u}" for u in us], [owner == u for u in us],
                              us.index(t.u), "u:"),
                      xaxis=dict(title="placements evaluated (a method's starts one after "
                                       "the other)", type="log"),
                      yaxis=dict(title=t.objective_label))
    return figure(fig, "convergence-plot", 460)


def _links(t: Tables, links) -> str:
    if links is None:
        return note("links.csv is not in the folder.")
    force_col, force_unit = unit_column(links.columns, "force", "links.csv")
    stroke_col, stroke_unit = unit_column(links.columns, "stroke", "links.csv")
    best = best_per_u(t.placements)
    bounded = "utilization" in links.columns        # force/stroke limits: |f| / b
    rows = []
    for u in sorted(best):
        sub = links[(links["method"] == best[u]) & (links["u"] == u)]
        for link, g in sub.groupby("link", sort=False):
            f, e = g[force_col].abs().to_numpy(float), g[stroke_col].abs().to_numpy(float)
            at = g.iloc[int(np.argmax(f))]
            util = (g["utilization"].to_numpy(float) if bounded
                    else f / f.max() if f.max() > 0 else np.zeros_like(f))
            rows.append([u, best[u], link, float(f.max()),
                         f"{at['configuration']} / {at['load_set']}",
                         float(e.max()), float(np.mean(util))])
    header = ["u", "method", "link", f"peak |force| ({force_unit})", "at (configuration / "
              "load set)", f"peak |stroke| ({stroke_unit})", "mean utilization"]
    what = ("|force| over the link's bound (its force or stroke limit, links.csv)"
            if bounded else "|force| over that peak")
    return (note("Per u, the best placement's links: the largest |force| and |stroke| over "
                 "all scenarios and where the force peaks; utilization in a scenario is "
                 f"{what}, averaged over the scenarios.")
            + '<div style="max-height: 32em; overflow-y: auto; display: inline-block">'
            + table(header, rows, text_cols=(1, 2, 4), table_id="links-table") + "</div>"
            + _utilization_map(t, links, force_col, force_unit))


def _sizing(sizing) -> str:
    """The rows of sizing.csv: per u and link, the worst total axial load and stroke."""
    if sizing is None:
        return note("sizing.csv is not in the folder.")
    load_col, force = unit_column(sizing.columns, "worst_load", "sizing.csv")
    stroke_col, length = unit_column(sizing.columns, "worst_stroke", "sizing.csv")
    tension, _ = unit_column(sizing.columns, "worst_tension", "sizing.csv")
    compression, _ = unit_column(sizing.columns, "worst_compression", "sizing.csv")
    rows = [[int(r["u"]), r["method"], r["link"], float(r[load_col]),
             _where(r["load_worst_configuration"], r["load_worst_load_set"]),
             float(r[tension]), float(r[compression]), float(r[stroke_col]),
             _where(r["stroke_worst_configuration"], r["stroke_worst_load_set"]),
             int(r["scenarios"])] for _, r in sizing.iterrows()]
    header = ["u", "method", "link", f"worst load ({force})", "at (configuration / load set)",
              f"tension ({force})", f"compression ({force})", f"worst stroke ({length})",
              "at (configuration / load set)", "scenarios"]
    notes = [str(n) for n in dict.fromkeys(sizing["note"].dropna()) if str(n)]
    return (note("Per u, the best placement's links: the total axial load each actuator "
                 "carries in the corrected state (its passive force plus the correction, "
                 "tension positive; not the correction force of the table above), the "
                 "largest of it in magnitude with its scenario, the largest tension and "
                 "compression, and the largest stroke (positive extends the link) with its "
                 "scenario, over the scenarios counted.")
            + "".join(note(n) for n in notes)
            + '<div style="max-height: 32em; overflow-y: auto; display: inline-block">'
            + table(header, rows, text_cols=(1, 2, 4, 8), table_id="sizing-table") + "</div>")


def _where(configuration, load_set) -> str:
    """``m2 / tip`` of a scenario, empty without one."""
    if pd.isna(configuration) or pd.isna(load_set):
        return ""
    return f"{configuration} / {load_set}"


def _utilization_map(t: Tables, links, force_col: str, unit: str) -> str:
    f = t.featured
    sub = links[(links["method"] == f["method"]) & (links["u"] == t.u)]
    names = list(dict.fromkeys(sub["link"]))
    labels = list(dict.fromkeys(sub["configuration"] + " / " + sub["load_set"]))
    force = sub[force_col].to_numpy(float).reshape(len(labels), len(names)).T
    if "utilization" in sub.columns:                # force/stroke limits: |f| / b
        util = sub["utilization"].to_numpy(float).reshape(len(labels), len(names)).T
    else:
        peak = np.abs(force).max(axis=1, keepdims=True)
        util = np.divide(np.abs(force), peak, out=np.zeros_like(force), where=peak > 0)
    fig = go.Figure(go.Heatmap(z=util, x=labels, y=names, zmin=0, zmax=1, colorscale="Blues",
                               customdata=force, colorbar=dict(title="utilization"),
                               hovertemplate="link %{y}<br>%{x}<br>force %{customdata:.4g} "
                                             + unit + "<br>utilization %{z:.2f}<extra></extra>"))
    fig.update_layout(title=f"Utilization of the featured placement's links ({f['method']}, "
                            f"u = {t.u}) in every scenario",
                      xaxis=dict(title="scenario (configuration / load set)", type="category"),
                      yaxis=dict(title="link", type="category"))
    return figure(fig, "utilization-map", 420)


def _provenance(t: Tables, summary: dict) -> str:
    parts = []
    versions = summary.get("versions", {})
    parts.append(table(["package", "version"], sorted(versions.items()), text_cols=(0, 1),
                       table_id="versions") if versions else note("No summary.json: the "
                                                                  "versions are not known."))
    seeds = t.placements[["method", "u", "seed"]].astype({"seed": "Int64"})
    parts.append(note(f"Study seed {summary.get('seed', '?')}; each seeded method's base "
                      f"seed, per row of placements.csv (empty: the method draws nothing):"))
    per = seeds.groupby("method", sort=False)["seed"].first()
    parts.append(table(["method", "seed"], [[m, s] for m, s in per.items()],
                       table_id="seeds"))
    inputs = summary.get("inputs", {})
    rows = [[path, d.get("sha256", ""), d.get("copy", "")] for path, d in inputs.items()]
    parts.append("<p>Inputs (paths relative to the study file; copies in this folder):</p>"
                 + _inputs_table(rows))
    csvs = sorted(t.folder.glob("*.csv"))
    parts.append(table(["output file", "SHA-256"],
                       [[c.name, hashlib.sha256(c.read_bytes()).hexdigest()] for c in csvs],
                       text_cols=(0, 1), table_id="outputs"))
    parts.append(note(f"Compute time {summary.get('compute_seconds', float('nan')):.1f} s; "
                      f"resumed: {summary.get('resumed', '?')}."))
    return "\n".join(parts)


def _inputs_table(rows: list) -> str:
    lines = "".join(f'<tr><td class="text">{html.escape(p)}</td><td class="text"><code>'
                    f'{html.escape(h)}</code></td><td class="text"><a href="'
                    f'{html.escape(c)}">{html.escape(c)}</a></td></tr>' for p, h, c in rows)
    return ('<table class="data" id="inputs"><thead><tr><th>input</th><th>SHA-256</th>'
            f'<th>copy</th></tr></thead><tbody>{lines}</tbody></table>')
