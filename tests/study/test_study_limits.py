"""Study files with real actuators: the [limits], measure and require keys, what a campaign
writes with them, and that a study without them writes what it wrote before they existed."""

import io
import json
import tomllib

import numpy as np
import pandas as pd
import pytest

from placement.campaign import draw_report, run_campaign, study_from_dict
from placement.campaign.report.plots import u_figure
from placement.campaign.report.results_folder import Tables
from placement.campaign.report.truss_views import structure_figure
from placement.errors import StudyError

from repo import MODELS, ROOT

LIMITED = f"""
name = "limited"
model = "{(MODELS / 'fig7.toml').as_posix()}"
links = [1, 3]
objective = "points"
measure = "residual"
require = REQUIRE
methods = ["exhaustive", "greedy+swap", "ga"]
seed = 3
[limits]
max_force = 400.0
max_stroke = 2e-4
rods = {{ c1_4 = {{ max_force = 300.0 }} }}
[configurations.trajectory]
node = "P"
points = [[2.75, 2.1], [2.6, 2.25], [2.45, 2.3]]
[ga]
population = 20
generations = 10
stall = 0
starts = 2
"""


def study(tmp_path, require, name="limited.toml"):
    path = tmp_path / name
    path.write_text(LIMITED.replace("REQUIRE", repr(require)), encoding="utf-8")
    return path


def read(data: dict, tmp_path):
    return study_from_dict(data, tmp_path / "s.toml")


def base(tmp_path) -> dict:
    return {"model": str(MODELS / "warren8.toml"), "objective": "points"}


def test_the_keys_are_read_and_resolved(tmp_path):
    s = read({**base(tmp_path), "measure": "residual", "require": 0.05,
              "limits": {"max_force": 5e4, "rods": {"b5": {"max_stroke": 1e-3}}}}, tmp_path)
    assert (s.measure, s.require) == ("residual", 0.05)
    limits = s.limits.resolved
    i = s.model.rod_index("b5")
    assert np.all(limits.max_force == 5e4) and limits.max_stroke[i] == 1e-3
    assert np.isinf(np.delete(limits.max_stroke, i)).all()
    assert s.limits.record() == {"max_force": 5e4, "rods": {"b5": {"max_stroke": 1e-3}}}
    plain = read(base(tmp_path), tmp_path)
    assert (plain.limits.record(), plain.measure, plain.require) == ({}, "ratio", None)
    assert not plain.limits.resolved.limited(np.arange(plain.model.n_rods))


@pytest.mark.parametrize("extra,message", [
    ({"measure": "absolute"}, "measure: expected one of ratio, residual"),
    ({"require": 0.1}, 'require: a requirement bounds the residual: set measure = "residual"'),
    ({"measure": "residual", "require": -1.0}, "require: expected a positive number, got -1"),
    ({"limits": {"max_force": 0}}, "limits.max_force: expected a positive number, got 0"),
    ({"limits": {"max_torque": 1.0}}, "limits.max_torque: unknown key"),
    ({"limits": {"rods": {"zz": {"max_force": 1.0}}}}, 'limits.rods.zz: unknown rod "zz"'),
    ({"limits": {"rods": {"b5": {}}}}, "limits.rods.b5: give max_force, max_stroke or both"),
    ({"limits": {"rods": {"b5": {"max_stroke": "1 mm"}}}},
     'limits.rods.b5.max_stroke: expected a number, got "1 mm"'),
    ({"limits": {}}, "limits: give max_force, max_stroke or a rods table"),
])
def test_bad_keys_are_one_line_errors(tmp_path, extra, message):
    with pytest.raises(StudyError) as info:
        read({**base(tmp_path), **extra}, tmp_path)
    text = str(info.value)
    assert message in text and text.startswith(str(tmp_path / "s.toml")) and "\n" not in text


def test_the_complete_example_of_the_study_format_reads():
    text = (ROOT / "docs" / "study-format.md").read_text(encoding="utf-8")
    example = text.split("```toml\n", 1)[1].split("```", 1)[0]
    s = study_from_dict(tomllib.loads(example), ROOT / "studies" / "example.toml")
    assert s.measure == "residual" and s.require == 50.0
    c1_t2 = s.model.rod_index("c1_t2")
    assert s.limits.resolved.max_force[c1_t2] == 8000.0


def structure_figure_axes(tables):
    """The axes of the truss figure a report draws for ``tables``."""
    fig = structure_figure(tables.shape, tables.featured_caption(), saturated=tables.saturated)
    return fig.axes


@pytest.mark.slow
def test_a_campaign_with_limits_writes_bounds_residuals_and_the_requirement(tmp_path,
                                                                           same_outputs):
    first = run_campaign(study(tmp_path, 1.0), output=tmp_path / "probe", quiet=True, n_jobs=1)
    worst = {r.u: float(r.per_scenario["residual"].max()) for r in first.results
             if r.method == "exhaustive"}
    need = 0.5 * (worst[1] + worst[2])                    # met at u = 2, not at u = 1
    path = study(tmp_path, need, "met.toml")
    one = run_campaign(path, output=tmp_path / "one", quiet=True, n_jobs=1)
    run_campaign(path, output=tmp_path / "two", quiet=True, n_jobs=2, backend="loky")
    same_outputs(tmp_path / "one", tmp_path / "two")
    out = tmp_path / "one"
    summary = json.loads((out / "summary.json").read_text())
    assert summary["required"]["u"] == 2 and summary["required"]["value"] <= need
    assert summary["measure"] == "residual" and summary["unit"] == "m"
    assert summary["limits"]["limited_candidates"] == one.scenarios.n_candidates
    # links.csv: the bound of the link at that configuration, which limit sets it, |f|/b
    links = pd.read_csv(out / "links.csv", keep_default_na=False)
    assert {"bound_N", "limit", "utilization", "saturated"} <= set(links.columns)
    assert (links["utilization"] <= 1 + 1e-9).all() and links["saturated"].any()
    sc = one.scenarios
    for _, row in links[links["method"] == "exhaustive"].iterrows():
        m, p = sc.configurations.index(row["configuration"]), sc.candidates.index(row["link"])
        assert row["bound_N"] == pytest.approx(sc.bounds[m, p], rel=1e-9)
        force = 300.0 if row["link"] == "c1_4" else 400.0
        assert row["bound_N"] <= force * (1 + 1e-12)
        assert row["limit"] == ("force" if row["bound_N"] == pytest.approx(force) else "stroke")
        assert row["utilization"] == pytest.approx(abs(row["force_N"]) / row["bound_N"],
                                                   rel=1e-9)
        assert row["saturated"] == (row["utilization"] >= 1 - 1e-9)
    # scenarios.csv and placements.csv say which measure a value is
    scen = pd.read_csv(out / "scenarios.csv")
    assert "residual_m" in scen.columns
    places = pd.read_csv(out / "placements.csv")
    assert set(places["measure"]) == {"residual"} and set(places["unit"]) == {"m"}
    assert np.all(places["requirement"] == need)
    assert places["objective"].to_numpy() == pytest.approx(places["worst_residual_m"].to_numpy())
    # the plots: the requirement line, the links at their limit (counted from links.csv)
    tables = Tables(out)
    fig = u_figure(tables)
    assert any(np.allclose(line.get_ydata(), need) for line in fig.axes[0].lines)
    feat = places[places["featured"]].iloc[0]
    rows = links[(links["method"] == feat["method"]) & (links["u"] == feat["u"])]
    expected = {k: (int(g["saturated"].sum()), len(g))
                for k, g in rows.groupby("link") if g["saturated"].any()}
    assert tables.saturated == expected and expected
    assert "at limit in" in " ".join(t.get_text() for ax in
                                     structure_figure_axes(tables) for t in ax.texts)
    assert (out / "truss.png") in draw_report(out)


def test_a_requirement_that_is_not_met_says_by_how_much(tmp_path):
    result = run_campaign(study(tmp_path, 1e-9), output=tmp_path / "out", quiet=True, n_jobs=1)
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["required"] is None
    assert summary["requirement"]["message"].startswith("not met up to u = 3")
    assert "requirement: not met" in result.describe()


def test_a_bundled_study_without_limits_writes_what_it_wrote_before(tmp_path):
    """paper_fig4 uses none of the new keys: its tables are byte for byte the committed ones
    (placements.csv but its `seconds`), and summary.json the same but for timings and
    versions."""
    run_campaign(ROOT / "studies" / "paper_fig4.toml", output=tmp_path / "fig4", quiet=True)
    committed = ROOT / "results" / "paper_fig4"
    for name in sorted(p.name for p in committed.glob("*.csv")):
        new, old = (tmp_path / "fig4" / name).read_text(), (committed / name).read_text()
        if name == "placements.csv":
            new, old = (pd.read_csv(io.StringIO(x)).drop(columns="seconds").to_csv(index=False)
                        for x in (new, old))
        assert new == old, name
    summaries = [json.loads((d / "summary.json").read_text()) for d in (tmp_path / "fig4",
                                                                          committed)]
    for s in summaries:
        for key in ("compute_seconds", "resumed", "versions"):
            s.pop(key)
        for r in s["results"]:
            r.pop("seconds")
    assert summaries[0] == summaries[1]


@pytest.mark.parametrize("extra", [{"limits": {"max_force": 1e3}},
                                   {"measure": "residual", "require": 1e-4}])
def test_refinement_takes_limits_and_the_residual_measure(extra):
    """Refinement maximizes the value the search minimizes (tests/workspace/test_refine_compositions.py
    checks the numbers): a study that asks for it with limits or the residual measure is
    read, not refused."""
    path = ROOT / "studies" / "tilting_mast.toml"
    data = tomllib.loads(path.read_text(encoding="utf-8"))
    assert "refine" in data
    study = study_from_dict({**data, **extra}, path)
    assert study.refine is not None
    if "limits" in extra:
        assert study.limits.resolved.limited(study.candidates)
    else:
        assert (study.measure, study.require) == ("residual", 1e-4)
