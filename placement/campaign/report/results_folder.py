"""A campaign's output folder as a reader sees it: its CSV files, checked (:class:`Tables`).

Both the plots (:mod:`placement.campaign.report.plots`) and the HTML page
(:mod:`placement.campaign.report.html`) read the folder through this module, so that they
need the CSV files only (and ``summary.json`` for the page's provenance) — never the model.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from placement.campaign.report.results_reader import check_table
from placement.campaign.report.truss_views import TrussShape
from placement.campaign.tables.columns import beta_label, read_links
from placement.errors import ReportError

#: columns read as text whatever they look like (ids such as "01" stay as written)
_TEXT = dict.fromkeys(("method", "links", "configuration", "load_set", "worst_configuration",
                       "worst_load_set", "node", "rod", "node_a", "node_b", "kind",
                       "component", "supported", "objective_kind", "aggregate", "link",
                       "source", "status", "reason", "choice", "sampled_links",
                       "refined_links", "start_configuration", "start_load_set",
                       "measure", "unit", "limit", "load_worst_configuration",
                       "load_worst_load_set", "stroke_worst_configuration",
                       "stroke_worst_load_set", "note", "lost_link", "worst_lost_link",
                       "start_lost_link"), str)
#: integer columns that may be empty
_INTEGERS = {"seed": "Int64", "worst_scenario": "Int64"}


def read_table(folder: Path, name: str, cols=()) -> pd.DataFrame:
    """A CSV file of the output folder, with ``cols`` required (one-line errors)."""
    path = folder / name
    try:
        frame = pd.read_csv(path, keep_default_na=False, na_values=[""], dtype=_TEXT)
    except FileNotFoundError:
        raise ReportError(f"{folder}: {name} is missing (is this the output folder of "
                          f"`vgt place`?)") from None
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError,
            ValueError) as exc:
        raise ReportError(f"{path}: not a readable CSV file ({' '.join(str(exc).split())})"
                          ) from None
    missing = [c for c in cols if c not in frame.columns]
    if missing:
        raise ReportError(f"{name}: column {missing[0]!r} is missing")
    check_table(frame, path, name)        # every cell of the columns read is of its kind
    try:
        return frame.astype({c: t for c, t in _INTEGERS.items() if c in frame.columns})
    except (TypeError, ValueError):
        raise ReportError(f"{name}: column seed or worst_scenario holds a non-integer") from None


class Tables:
    """The CSV files a report reads, checked, with the featured row."""

    def __init__(self, folder):
        folder = Path(folder)
        if not folder.is_dir():
            raise ReportError(f"{folder}: no such results folder")
        self.folder = folder
        self.placements = read_table(folder, "placements.csv", (
            "method", "u", "links", "objective", "objective_kind", "aggregate", "evaluations",
            "worst_configuration", "worst_load_set", "worst_beta", "featured"))
        self.scenarios = read_table(folder, "scenarios.csv", (
            "method", "u", "scenario", "configuration", "load_set", "beta"))
        self.history = read_table(folder, "history.csv", (
            "method", "u", "start", "generation", "evaluations", "best", "mean"))
        nodes = read_table(folder, "nodes.csv", ("node", "supported"))
        rods = read_table(folder, "rods.csv", ("rod", "node_a", "node_b", "kind", "candidate",
                                               "chosen"))
        self.shape, self.before, self.after = TrussShape.from_frames(nodes, rods)
        featured = self.placements[self.placements["featured"].astype(bool)]
        if len(featured) != 1:
            raise ReportError(f"placements.csv: expected one featured row, found "
                              f"{len(featured)}")
        self.featured = featured.iloc[0]
        self.u = int(self.featured["u"])
        self.links = {(r["method"], int(r["u"])): read_links(r["links"], "placements.csv")
                      for _, r in self.placements.iterrows()}
        self.link_rows = (read_table(folder, "links.csv") if (folder / "links.csv").is_file()
                          else None)          # force and stroke per link and scenario
        self.sizing = (read_table(folder, "sizing.csv") if (folder / "sizing.csv").is_file()
                       else None)             # worst total load and stroke per u and link
        self.saturated = self._saturated()

    def _saturated(self) -> dict[str, tuple[int, int]]:
        """{link: (scenarios at its bound, scenarios)} of the featured placement's links
        that sit at their force or stroke limit somewhere (``links.csv`` with limits); {}
        without limits."""
        links = self.link_rows
        if links is None or "saturated" not in links.columns:
            return {}
        rows = links[(links["method"] == self.featured["method"]) & (links["u"] == self.u)]
        counts = rows["saturated"].groupby(rows["link"], sort=False).agg(["sum", "size"])
        return {str(k): (int(a), int(n)) for k, (a, n) in counts.iterrows() if a > 0}

    @property
    def residual(self) -> bool:
        """Whether the objective is the residual measure (else β)."""
        return self.featured.get("measure") == "residual"

    @property
    def objective_label(self) -> str:
        """The objective's axis label: ``β (energy ratio), worst scenario``."""
        agg = {"max": "worst scenario", "mean": "mean over the scenarios"}
        if self.residual:
            return (f"residual after correction ({self.featured['unit']}), "
                    f"{agg.get(self.featured['aggregate'], self.featured['aggregate'])}")
        return (f"{beta_label(self.featured['objective_kind'])}, "
                f"{agg.get(self.featured['aggregate'], self.featured['aggregate'])}")

    def featured_caption(self) -> str:
        f = self.featured
        links = ", ".join(self.links[(f["method"], self.u)])
        return (f"{f['method']}, u = {self.u}: {links}\nworst scenario: configuration "
                f"{f['worst_configuration']}, load set {f['worst_load_set']} "
                f"({_residual(f)}{beta_label(f['objective_kind'])} = "
                f"{float(f['worst_beta']):.4g})")


def _residual(featured) -> str:
    """``residual 0.0455 m, `` of a featured row with the residual measure, else ''."""
    cols = [c for c in featured.index if c.startswith("worst_residual")]
    if not cols:
        return ""
    return f"residual {float(featured[cols[0]]):.4g} {featured['unit']}, "




def best_per_u(placements: pd.DataFrame) -> dict[int, str]:
    """{u: the method of the best search result at u} (the smallest objective, the first in
    study order on ties; never the reference)."""
    out = {}
    for u, rows in placements[placements["method"] != "reference"].groupby("u", sort=True):
        out[int(u)] = rows.iloc[int(np.argmin(rows["objective"].to_numpy(float)))]["method"]
    return out


def search_path(history: pd.DataFrame, method: str, u: int) -> dict:
    """A method's whole path at u on one evaluations axis.

    Starts run one after the other on the axis (start k's counts shifted by the totals of
    the starts before it); returns ``x``, ``best`` (best so far over every start up to
    there), ``mean`` (population mean, NaN where the method has none), ``starts`` (the x
    where each start's first recorded step is, after its setup) and ``offsets``."""
    h = history[(history["method"] == method) & (history["u"] == u)]
    xs, best, mean, starts, offsets = [], [], [], [], []
    offset, so_far = 0.0, np.inf
    for _, run in h.groupby("start", sort=True):
        ev = run["evaluations"].to_numpy(float)
        offsets.append(offset)
        starts.append(offset + ev[0])
        so_far = np.minimum.accumulate(np.minimum(run["best"].to_numpy(float), so_far))
        xs.append(offset + ev)
        best.append(so_far)
        mean.append(run["mean"].to_numpy(float))
        offset += ev[-1]
        so_far = so_far[-1]
    if not xs:
        return {"x": np.empty(0), "best": np.empty(0), "mean": np.empty(0), "starts": [],
                "offsets": []}
    return {"x": np.concatenate(xs), "best": np.concatenate(best),
            "mean": np.concatenate(mean), "starts": starts, "offsets": offsets}


def scenario_grid(scenarios: pd.DataFrame, method: str, u: int):
    """(configurations, load sets, β (n_configurations, n_load_sets)) of one result, in the
    order of the scenarios."""
    s = scenarios[(scenarios["method"] == method) & (scenarios["u"] == u)]
    configs = list(dict.fromkeys(s["configuration"]))
    loads = list(dict.fromkeys(s["load_set"]))
    grid = np.full((len(configs), len(loads)), np.nan)
    ci = {c: i for i, c in enumerate(configs)}
    li = {c: i for i, c in enumerate(loads)}
    grid[[ci[c] for c in s["configuration"]], [li[c] for c in s["load_set"]]] = s["beta"]
    return configs, loads, grid


