"""report.html: self-contained, and every number in it is the one in the CSV files."""

import hashlib
import json
from html.parser import HTMLParser

import numpy as np
import pandas as pd
import pytest
from plotly.offline import get_plotlyjs

from placement.campaign.report.html import truss_plot
from placement.campaign.report.results_folder import Tables, best_per_u


class _Page(HTMLParser):
    """Tags with their attributes, and the text of every table's cells by table id."""

    def __init__(self):
        super().__init__()
        self.tags, self.tables, self._table, self._row, self._cell = [], {}, None, None, None

    def handle_starttag(self, tag, attrs):
        self.tags.append((tag, dict(attrs)))
        if tag == "table":
            self._table = self.tables.setdefault(dict(attrs).get("id", ""), [])
        elif tag == "tr" and self._table is not None:
            self._row = []
            self._table.append(self._row)
        elif tag in ("td", "th") and self._row is not None:
            self._cell = []

    def handle_endtag(self, tag):
        if tag in ("td", "th") and self._cell is not None:
            self._row.append("".join(self._cell).strip())
            self._cell = None
        elif tag == "table":
            self._table = None

    def handle_data(self, data):
        if self._cell is not None:
            self._cell.append(data)


@pytest.fixture(scope="module")
def page(mast_run):
    out = mast_run[1]
    text = (out / "report.html").read_text(encoding="utf-8")
    parsed = _Page()
    parsed.feed(text)
    return out, text, parsed


def test_the_page_loads_nothing_from_outside(page):
    out, text, parsed = page
    assert get_plotlyjs() in text                         # plotly.js itself, inline
    for tag, attrs in parsed.tags:
        assert "src" not in attrs, (tag, attrs)           # every script is inline
        assert tag != "link", attrs                       # no stylesheet from elsewhere
        if "href" in attrs:                               # links: to the copied inputs
            assert ":" not in attrs["href"] and (out / attrs["href"]).is_file(), attrs


def test_beta_u_table_is_placements_csv(page, mast_run):
    out, _, parsed = page
    placements = pd.read_csv(out / "placements.csv")
    header, *rows = parsed.tables["beta-u"]
    methods = header[1:-2]
    assert methods == list(dict.fromkeys(placements["method"]))
    for row in rows:
        u = int(row[0])
        for m, cell in zip(methods, row[1:]):
            value = placements.query(f"method == '{m}' and u == {u}")["objective"]
            if cell:
                assert float(cell) == pytest.approx(float(value.iloc[0]), rel=1e-5)
            else:
                assert value.empty
        best = best_per_u(placements)[u]
        assert row[-2] == best
        assert row[-1] == ", ".join(json.loads(placements.query(
            f"method == '{best}' and u == {u}")["links"].iloc[0]))


def test_links_table_peaks_are_those_of_links_csv(page):
    out, _, parsed = page
    links = pd.read_csv(out / "links.csv")
    best = best_per_u(pd.read_csv(out / "placements.csv"))
    header, *rows = parsed.tables["links-table"]
    assert header[3] == "peak |force| (kN)" and header[5] == "peak |stroke| (m)"
    assert len(rows) == sum(best)                          # u links per u
    for row in rows:
        u, method, link = int(row[0]), row[1], row[2]
        sub = links[(links["method"] == method) & (links["u"] == u) & (links["link"] == link)]
        f = sub["force_kN"].abs()
        assert method == best[u]
        assert float(row[3]) == pytest.approx(f.max(), rel=1e-5)
        assert float(row[5]) == pytest.approx(sub["stroke_m"].abs().max(), rel=1e-5)
        assert float(row[6]) == pytest.approx((f / f.max()).mean(), rel=1e-5)
        at = sub.loc[f.idxmax()]
        assert row[4] == f"{at['configuration']} / {at['load_set']}"


def test_provenance_lists_the_hashes(page):
    out, _, parsed = page
    summary = json.loads((out / "summary.json").read_text())
    _, *inputs = parsed.tables["inputs"]
    assert {r[0]: r[1] for r in inputs} == {k: v["sha256"] for k, v in
                                             summary["inputs"].items()}
    _, *outputs = parsed.tables["outputs"]
    for name, digest in outputs:
        assert digest == hashlib.sha256((out / name).read_bytes()).hexdigest()
    versions = dict(parsed.tables["versions"][1:])
    assert versions == {k: str(v) for k, v in summary["versions"].items()}


def test_truss_view_has_each_us_best_links_and_one_scale(mast_run):
    t = Tables(mast_run[1])
    fig = truss_plot(t)
    best = best_per_u(t.placements)
    chosen = [tr for tr in fig.data if tr.name.startswith("chosen links")]
    assert len(chosen) == len(best) == len(fig.layout.sliders[0].steps)
    for trace, (u, method) in zip(chosen, sorted(best.items())):
        assert trace.type == "scatter3d"
        assert sorted(trace.text[::3]) == sorted(t.links[(method, u)])
        assert trace.visible == (u == t.u)
    span = np.ptp(t.shape.coords, axis=0)
    ratio = fig.layout.scene.aspectratio
    np.testing.assert_allclose([ratio.x, ratio.y, ratio.z], span / span.max())
