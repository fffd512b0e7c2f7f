"""sizing.csv: per u, each link of the best placement with its worst total axial load in the
corrected state and its worst stroke, against vgtcore.correct + vgtcore.member_checks run
on every configuration's model for the chosen links, scenario by scenario; with and without
limits, with random load sets left out; read back checked, and shown in report.html."""

import json
import shutil
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from placement.campaign import load_study, run_campaign
from placement.campaign.report.html import write_html_report
from placement.campaign.report.results_folder import Tables
from placement.errors import ReportError
from vgtcore import Statics, correct, model_to_dict
from vgtcore.member_checks import member_checks
from vgtexamples.models import warren

from repo import MODELS

FIG7 = f"""
name = "fig7_sizing"
model = "{(MODELS / 'fig7.toml').as_posix()}"
links = [1, 2]
objective = "points"
methods = ["exhaustive"]
seed = 3
[configurations.trajectory]
node = "P"
points = [[2.75, 2.1], [2.6, 2.25], [2.45, 2.3]]
"""
#: the campaign's forces come from the fast form (eq 25 on Φ and g), the reference's from the
#: direct formulas (eqs 19-30) on coordinates.csv's 12 digits: they agree to the conditioning
#: of the links' problem (the points objective's two links: about 1e-8)
RTOL = 1e-6


def best_links(out: Path) -> dict[int, list[str]]:
    """{u: links} of the best search result of each u, read from placements.csv: the
    smallest objective, the first row on ties, never the reference."""
    p = pd.read_csv(out / "placements.csv")
    p = p[p["method"] != "reference"]
    return {int(u): json.loads(rows["links"].iloc[int(np.argmin(rows["objective"]))])
            for u, rows in p.groupby("u", sort=True)}


def expected(study, out: Path, limits="study") -> dict:
    """{(u, link): (N* per scenario, e per scenario, scenario names)} from vgtcore alone: each
    configuration's model (coordinates.csv), each fixed load set, the study's correction
    (its objective and limits, or ``limits``) by :func:`vgtcore.correct`, the total loads
    and strokes by :func:`vgtcore.member_checks`; scenarios configuration-major. Under
    ``"moved"``: per scenario, how much the correction changed the links' loads (relative)."""
    model = study.model
    coords = pd.read_csv(out / "coordinates.csv", dtype={"configuration": str})
    axes = [a for a in "xyz" if a in coords.columns][:model.dim]
    limits = study.limits.resolved if limits == "study" else limits
    fixed = [s for s in study.loads if not any(model.load_case(c).random for c in s.cases)]
    out_rows = {}
    for u, links in best_links(out).items():
        loads, strokes, names = [], [], []
        for m, rows in coords.groupby("configuration", sort=False):
            conf = model.with_coords(rows[axes].to_numpy(float))
            statics = Statics(conf)
            for s in fixed:
                result = correct(statics, s.cases, links, study.objective, limits=limits)
                checks = member_checks(statics, s.cases, result)
                loads.append(checks.link_loads)
                strokes.append(checks.strokes)
                names.append((m, s.name))
                passive = checks.axial_forces[checks.link_rods]
                out_rows.setdefault("moved", []).append(np.abs(checks.link_loads - passive).max()
                                                        / max(np.abs(passive).max(), 1e-300))
        loads, strokes = np.array(loads), np.array(strokes)
        for j, link in enumerate(links):
            out_rows[(u, link)] = (loads[:, j], strokes[:, j], names)
    return out_rows


def check_worst(row, values, names, value_col, where, extreme_cols):
    """The row's worst value is the largest magnitude over the scenarios, signed, at the
    scenario it names; the largest positive and negative values as magnitudes."""
    peak = np.abs(values).max()
    assert abs(row[value_col]) == pytest.approx(peak, rel=RTOL, abs=1e-300)
    k = names.index((row[f"{where}_worst_configuration"], row[f"{where}_worst_load_set"]))
    assert row[value_col] == pytest.approx(values[k], rel=RTOL)
    assert abs(values[k]) == pytest.approx(peak, rel=RTOL)
    high, low = extreme_cols
    assert row[high] == pytest.approx(max(values.max(), 0.0), rel=RTOL, abs=1e-12 * peak)
    assert row[low] == pytest.approx(max(-values.min(), 0.0), rel=RTOL, abs=1e-12 * peak)


def check_sizing(study, out: Path, force: str, length: str) -> dict:
    """sizing.csv of ``out`` against :func:`expected`; returns the expected values."""
    sizing = pd.read_csv(out / "sizing.csv", dtype={"load_worst_configuration": str,
                                                    "stroke_worst_configuration": str})
    want = expected(study, out)
    keys = {k for k in want if k != "moved"}
    assert set(zip(sizing["u"], sizing["link"])) == keys and len(sizing) == len(keys)
    best = pd.read_csv(out / "placements.csv")
    for _, row in sizing.iterrows():
        loads, strokes, names = want[(row["u"], row["link"])]
        assert row["scenarios"] == len(names)
        check_worst(row, loads, names, f"worst_load_{force}", "load",
                    (f"worst_tension_{force}", f"worst_compression_{force}"))
        check_worst(row, strokes, names, f"worst_stroke_{length}", "stroke",
                    (f"worst_extension_{length}", f"worst_retraction_{length}"))
        method = best[(best["u"] == row["u"]) & (best["method"] == row["method"])]
        assert json.loads(method["links"].iloc[0]) == best_links(out)[row["u"]]
    return want


def test_sizing_of_the_mast_campaign_is_member_checks_in_its_units(mast_run):
    study_file, out, _ = mast_run
    study = load_study(study_file)
    assert study.model.units.force == "kN"
    check_sizing(study, out, "kN", "m")
    sizing = pd.read_csv(out / "sizing.csv", keep_default_na=False)
    assert (sizing["note"] == "").all()
    assert list(sizing.columns[:4]) == ["method", "u", "link", "worst_load_kN"]


def warren_study(folder: Path, loads: str, extra: str = "") -> Path:
    """A 4-bay Warren truss (4 rods redundant) with a thermal case on its chords, the other
    rods candidates, u = 1 and 2 by exhaustive search, in ``folder``; ``loads``: the
    study's load sets, ``extra``: more of the study file."""
    folder.mkdir(exist_ok=True)
    d = model_to_dict(warren(bays=4))
    d["defaults"] = {"alpha": 1.2e-5}
    d["groups"] = {"chords": [f"{c}{i}" for c in "BT" for i in range(4)]}
    d["loads"].append({"name": "hot", "temperature": {"chords": 30.0}})
    (folder / "w.json").write_text(json.dumps(d))
    (folder / "s.toml").write_text(f'''
model = "w.json"
links = [1, 2]
methods = ["exhaustive"]
candidates = {{ kinds = ["rod"], exclude = ["chords"] }}
monte_carlo = {{ samples = 50 }}
loads = {loads}
{extra}''')
    return folder / "s.toml"


@pytest.mark.parametrize("limited", [False, True])
def test_sizing_with_and_without_limits_is_member_checks(tmp_path, limited):
    path = warren_study(tmp_path, '["F1", "hot"]',
                        "[limits]\nmax_force = 3000.0\n" if limited else "")
    run_campaign(path, output=tmp_path / "out", quiet=True, n_jobs=1)
    out = tmp_path / "out"
    study = load_study(path)
    want = check_sizing(study, out, "N", "m")
    assert max(want["moved"]) > 1e-3            # the correction changes what the links carry
    links = pd.read_csv(out / "links.csv")
    if limited:                                  # the bounded forces are the ones used
        assert links["saturated"].any()
        unlimited = load_study(warren_study(tmp_path / "free", '["F1", "hot"]'))
        free = expected(study, out, limits=unlimited.limits.resolved)
        assert any(not np.allclose(free[k][0], want[k][0], rtol=1e-6)
                   for k in want if k != "moved")
    else:
        assert "saturated" not in links.columns


def test_a_statically_determinate_truss_carries_its_passive_loads(tmp_path):
    """fig7 (as many rods as free DOFs): a stroke strains nothing, N*_j = N_j whatever f_j
    is, over three configurations and two load sets (vgtcore.member_checks)."""
    path = tmp_path / "fig7_sizing.toml"
    path.write_text(FIG7, encoding="utf-8")
    run_campaign(path, output=tmp_path / "out", quiet=True, n_jobs=1)
    want = check_sizing(load_study(path), tmp_path / "out", "N", "m")
    assert max(want["moved"]) < 1e-9
    assert (pd.read_csv(tmp_path / "out" / "sizing.csv")["scenarios"] == 6).all()


def test_random_load_sets_are_left_out_with_a_note(tmp_path):
    fab = '{ name = "fab", kind = "random", length_sigma = { default = 1e-4 } }'
    path = warren_study(tmp_path, f'["F1", "hot", {fab}]')
    run_campaign(path, output=tmp_path / "out", quiet=True, n_jobs=1)
    out = tmp_path / "out"
    study = load_study(path)
    want = check_sizing(study, out, "N", "m")               # over F1 and hot only
    assert max(want["moved"]) > 1e-3
    sizing = pd.read_csv(out / "sizing.csv")
    assert (sizing["scenarios"] == 2).all() and len(sizing) == 3
    assert sizing["note"].str.startswith("random load set fab left out").all()
    assert set(sizing["load_worst_load_set"]) <= {"F1", "hot"}
    assert Tables(out).sizing is not None
    # every load set random: no scenario to take a worst over, the numbers empty
    only = warren_study(tmp_path / "only", f"[{fab}]")
    run_campaign(only, output=tmp_path / "only" / "out", quiet=True, n_jobs=1)
    alone = pd.read_csv(tmp_path / "only" / "out" / "sizing.csv")
    assert (alone["scenarios"] == 0).all() and len(alone) == 3
    numbers = [c for c in alone.columns if c.startswith("worst_")]
    assert alone[numbers].isna().all().all()
    assert alone[["load_worst_configuration", "stroke_worst_load_set"]].isna().all().all()
    text = write_html_report(Tables(tmp_path / "only" / "out")).read_text(encoding="utf-8")
    assert "random load set fab left out" in text


def copy_csvs(src: Path, dst: Path) -> Path:
    dst.mkdir()
    for f in src.glob("*.csv"):
        shutil.copy(f, dst / f.name)
    return dst


@pytest.mark.parametrize("column,value,words", [
    ("worst_load_kN", "heavy", "'heavy' is not a number"),
    ("worst_stroke_m", "", "expected a finite number (the row is over 8 scenarios), got an "
                           "empty cell"),
    ("scenarios", "", "expected a finite number, got an empty cell"),
])
def test_the_reader_checks_every_cell_of_sizing_csv(tmp_path, mast_run, column, value, words):
    folder = copy_csvs(mast_run[1], tmp_path / "copy")
    frame = pd.read_csv(folder / "sizing.csv", dtype=str, keep_default_na=False)
    frame.loc[1, column] = value
    frame.to_csv(folder / "sizing.csv", index=False)
    with pytest.raises(ReportError) as info:
        Tables(folder)
    text = str(info.value)
    assert text.startswith(f"{folder / 'sizing.csv'}: column {column!r}, line 3: ")
    assert words in text and "\n" not in text


class _Cells(HTMLParser):
    """The text of the cells of the table with id ``sizing-table``."""

    def __init__(self):
        super().__init__()
        self.rows, self._on, self._cell = [], False, None

    def handle_starttag(self, tag, attrs):
        if tag == "table":
            self._on = dict(attrs).get("id") == "sizing-table"
        elif tag == "tr" and self._on:
            self.rows.append([])
        elif tag in ("td", "th") and self._on:
            self._cell = []

    def handle_endtag(self, tag):
        if tag in ("td", "th") and self._cell is not None:
            self.rows[-1].append("".join(self._cell).strip())
            self._cell = None
        elif tag == "table":
            self._on = False

    def handle_data(self, data):
        if self._cell is not None:
            self._cell.append(data)


def test_report_html_shows_sizing_csv(mast_run, tmp_path):
    out = mast_run[1]
    cells = _Cells()
    cells.feed((out / "report.html").read_text(encoding="utf-8"))
    header, *rows = cells.rows
    assert header[3] == "worst load (kN)" and header[7] == "worst stroke (m)"
    sizing = pd.read_csv(out / "sizing.csv", dtype={"load_worst_configuration": str,
                                                    "stroke_worst_configuration": str})
    assert len(rows) == len(sizing)
    for row, (_, want) in zip(rows, sizing.iterrows()):
        assert [int(row[0]), row[1], row[2]] == [want["u"], want["method"], want["link"]]
        for cell, col in ((3, "worst_load_kN"), (5, "worst_tension_kN"),
                          (6, "worst_compression_kN"), (7, "worst_stroke_m")):
            assert float(row[cell]) == pytest.approx(want[col], rel=1e-5)
        assert row[4] == f"{want['load_worst_configuration']} / {want['load_worst_load_set']}"
        assert row[8] == (f"{want['stroke_worst_configuration']} / "
                          f"{want['stroke_worst_load_set']}")
        assert int(row[9]) == want["scenarios"]
    # a folder written before sizing.csv existed still gets its page, which says so
    old = copy_csvs(out, tmp_path / "old")
    (old / "sizing.csv").unlink()
    text = write_html_report(Tables(old)).read_text(encoding="utf-8")
    assert "sizing.csv is not in the folder." in text and "sizing-table" not in text
