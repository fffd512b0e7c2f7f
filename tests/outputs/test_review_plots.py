"""The campaign plots a reviewer reads, checked against the CSV files they are drawn from:
whole search histories, heat maps per configuration × load set, integer u ticks, the
measure and unit of β on the axes, a 3D truss in its views."""

import numpy as np
import pytest
from matplotlib.image import AxesImage

from placement.campaign.report import plots as report
from placement.campaign.report.results_folder import Tables, best_per_u, scenario_grid, search_path


@pytest.fixture(scope="module")
def tables(mast_run):
    return Tables(mast_run[1])


def test_search_path_lays_the_starts_end_to_end(tables):
    h = tables.history
    ga = h[(h["method"] == "ga") & (h["u"] == 2)]
    path = search_path(h, "ga", 2)
    last = ga.groupby("start")["evaluations"].last().to_numpy()
    first = ga.groupby("start")["evaluations"].first().to_numpy()
    assert ga["start"].nunique() == 2
    np.testing.assert_array_equal(path["offsets"], np.r_[0, np.cumsum(last)[:-1]])
    np.testing.assert_array_equal(path["starts"], path["offsets"] + first)
    assert path["x"][-1] == last.sum() and len(path["x"]) == len(ga)
    assert np.all(np.diff(path["x"]) > 0) and np.all(np.diff(path["best"]) <= 0)
    np.testing.assert_array_equal(path["best"], np.minimum.accumulate(ga["best"].to_numpy()))
    # the GA's result (after its polish) costs at least every start's evaluations
    result = tables.placements.query("method == 'ga' and u == 2").iloc[0]
    assert result["evaluations"] >= last.sum()


def test_convergence_plot_shows_each_methods_whole_history(tables):
    fig = report.convergence_figure(tables)
    ax = fig.axes[0]
    lines = {line.get_label(): line for line in ax.get_lines()}
    for method in ("ga", "greedy+swap"):
        path = search_path(tables.history, method, tables.u)
        drawn = lines[f"{method}: best so far"]
        np.testing.assert_array_equal(drawn.get_xdata(), path["x"])
        row = tables.placements.query(f"method == '{method}' and u == {tables.u}").iloc[0]
        marker = next(v for k, v in lines.items() if k.startswith(f"{method}: result"))
        assert marker.get_xdata()[0] == row["evaluations"]
    assert ax.get_xscale() == "log"
    assert ax.get_ylabel() == "β (energy ratio), worst scenario"
    assert "reference placement" in " ".join(lines)


def test_scenario_heat_maps_hold_every_value_of_scenarios_csv(tables):
    fig = report.scenario_figure(tables)
    images = [im for ax in fig.axes for im in ax.get_images() if isinstance(im, AxesImage)]
    s = tables.scenarios[tables.scenarios["u"] == tables.u]
    methods = list(dict.fromkeys(s["method"]))
    assert len(images) == len(methods) == 3                 # ga, greedy+swap, reference
    for im, method in zip(images, methods):
        configs, loads, grid = scenario_grid(tables.scenarios, method, tables.u)
        pivot = (s[s["method"] == method].pivot(index="configuration", columns="load_set",
                                                values="beta").loc[configs, loads])
        np.testing.assert_array_equal(grid, pivot.to_numpy())
        across = len(configs) >= len(loads)        # the longer of the two runs across
        np.testing.assert_array_equal(im.get_array(), grid.T if across else grid)
    ax = fig.axes[0]
    assert not across                              # this study: 2 configurations, 4 load sets
    assert [t.get_text() for t in ax.get_xticklabels()] == loads
    assert [t.get_text() for t in ax.get_yticklabels()] == configs
    cbar = fig.axes[-1]
    assert cbar.get_ylabel() == "β (energy ratio)"


def test_u_plot_has_integer_ticks_and_visible_coinciding_markers(tables):
    fig = report.u_figure(tables)
    ax = fig.axes[0]
    ticks = ax.get_xticks()
    lo, hi = ax.get_xlim()
    inside = ticks[(ticks >= lo) & (ticks <= hi)]
    np.testing.assert_array_equal(inside, np.round(inside))
    sizes = {line.get_label(): line.get_markersize() for line in ax.get_lines()}
    assert sizes["ga"] > sizes["greedy+swap"] > sizes["reference"]


def test_best_per_u_is_the_smallest_search_result(tables):
    p = tables.placements
    for u, method in best_per_u(p).items():
        rows = p[(p["u"] == u) & (p["method"] != "reference")]
        assert rows.set_index("method").loc[method, "objective"] == rows["objective"].min()


def test_points_objective_says_what_beta_is(tmp_path):
    from placement.campaign.tables.columns import beta_label
    assert beta_label("points") == "β (ratio of squared displacements)"
    assert beta_label("energy") == "β (energy ratio)"


def test_3d_truss_plot_has_the_four_views(mast_run):
    folder = mast_run[1]
    t = Tables(folder)
    paths = report.draw_report(folder)
    assert [p.name for p in paths] == list(report.PLOTS) + ["report.html"]
    from placement.campaign.report.truss_views import structure_figure
    fig = structure_figure(t.shape, t.featured_caption())
    titles = [ax.get_title() for ax in fig.axes]
    assert titles == ["front (x–z)", "side (y–z)", "top (x–y)", "isometric (from +x, −y, +z)"]
    chosen = {text.get_text() for ax in fig.axes for text in ax.texts}
    assert chosen <= set(t.links[(t.featured["method"], t.u)]) | {
        text.get_text() for ax in fig.axes for text in ax.texts if "left out" in text.get_text()}


def test_vgt_report_view_draws_only_that_view(mast_run, monkeypatch, tmp_path):
    import shutil

    from vgtcli import main
    folder = tmp_path / "copy"
    shutil.copytree(mast_run[1], folder)
    drawn = {}
    original = report.write_figure

    def keep(path, fig, *args, **kwargs):
        drawn[path.name] = fig
        return original(path, fig, *args, **kwargs)
    monkeypatch.setattr(report, "write_figure", keep)
    assert main(["report", str(folder), "--view", "iso"]) == 0
    assert [ax.get_title() for ax in drawn["truss.png"].axes] == [
        "isometric (from +x, −y, +z)"]
    assert len(drawn["deformed.png"].axes) == 2              # before and after, one view
    assert main(["report", str(folder), "--view", "front"]) == 2
