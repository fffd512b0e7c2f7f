"""Truss drawings: the views' projections, one scale on every panel, labels that do not
collide, the magnification, loads as arrows — and ``vgt plot``."""

import itertools
import re

import numpy as np
import pytest
from matplotlib.text import Annotation, Text

from placement.campaign.report import truss_views as tv
from placement.errors import ReportError
from vgtcli import main
from vgtcore import Statics, load_model

from repo import ROOT

MAST = ROOT / "studies" / "models" / "mast6.toml"

MODELS = MAST.parent


@pytest.fixture(scope="module")
def mast():
    return load_model(MAST)


def test_projections_are_orthonormal_and_the_iso_view_looks_along_its_diagonal():
    for view, P in tv._PROJECTIONS.items():
        np.testing.assert_allclose(P @ P.T, np.eye(2), atol=1e-15, err_msg=view)
    line_of_sight = np.array([1.0, -1.0, 1.0]) / np.sqrt(3)
    np.testing.assert_allclose(tv._PROJECTIONS["iso"] @ line_of_sight, 0, atol=1e-15)
    # the three axes look alike in the isometric view: equal projected lengths
    lengths = np.linalg.norm(tv._PROJECTIONS["iso"], axis=0)
    np.testing.assert_allclose(lengths, np.sqrt(2 / 3), rtol=1e-15)
    x = np.random.default_rng(0).normal(size=(5, 3))
    np.testing.assert_array_equal(tv.project(x, "xz"), x[:, [0, 2]])


def test_views_of_a_2d_and_a_3d_truss(mast):
    flat = tv.TrussShape.from_model(load_model(MODELS / "warren8.toml"))
    assert tv.views_of(flat) == ("xy",)
    with pytest.raises(ReportError, match="only the view 'xy'"):
        tv.views_of(flat, "iso")
    shape = tv.TrussShape.from_model(mast)
    assert tv.views_of(shape) == ("xz", "yz", "xy", "iso")
    assert tv.views_of(shape, "iso") == ("iso",)
    with pytest.raises(ReportError, match="expected one of"):
        tv.views_of(shape, "front")


def _scales(fig):
    """Data units per pixel, (x, y), of every axes with a truss on it."""
    renderer = fig.canvas.get_renderer()
    out = []
    for ax in fig.axes:
        box = ax.get_window_extent(renderer)
        (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
        out.append(((x1 - x0) / box.width, (y1 - y0) / box.height))
    return np.array(out)


def test_every_panel_has_one_scale_and_holds_its_view(mast):
    shape = tv.TrussShape.from_model(mast)
    x = shape.coords
    delta = Statics(mast).displacements("tip_torsion").reshape(x.shape)
    for fig in (tv.structure_figure(shape, "t"),
                tv.deformed_figure(shape, [("a", delta), ("b", 0.5 * delta)], "t")):
        fig.canvas.draw()
        scales = _scales(fig)
        np.testing.assert_allclose(scales, scales[0, 0], rtol=1e-9)
        for ax in fig.axes:
            view = next(v for v in tv.VIEWS if tv._TITLES[v] in ax.get_title()
                        or tv._SHORT[v] in ax.get_title())
            p = tv.project(x, view)
            (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
            assert x0 < p[:, 0].min() and p[:, 0].max() < x1
            assert y0 < p[:, 1].min() and p[:, 1].max() < y1
    assert len(fig.axes) == 8                       # two states × four views


def test_labels_never_overlap_and_say_how_many_are_left_out(mast):
    shape = tv.TrussShape.from_model(mast)
    fig = tv.structure_figure(shape, "ids", ids=True)
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    for ax in fig.axes:
        labels = [a for a in ax.texts if isinstance(a, Annotation)]
        boxes = [Text.get_window_extent(a, renderer) for a in labels]   # text, not leader
        frame = ax.get_window_extent(renderer)
        for a, b in itertools.combinations(boxes, 2):
            assert not a.overlaps(b)
        assert all(frame.x0 <= b.x0 and b.x1 <= frame.x1 and frame.y0 <= b.y0
                   and b.y1 <= frame.y1 for b in boxes)
        notes = [t.get_text() for t in ax.texts if not isinstance(t, Annotation)]
        left_out = int(re.match(r"(\d+) label", notes[0]).group(1)) if notes else 0
        assert len(labels) + left_out == mast.n_rods + mast.n_nodes
        assert {a.get_text() for a in labels} <= set(mast.rod_ids) | set(mast.node_ids)


def test_magnification_is_a_round_factor_drawing_the_peak_near_8_percent(mast):
    shape = tv.TrussShape.from_model(mast)
    delta = Statics(mast).displacements("tip_x").reshape(shape.coords.shape)
    scale = tv.magnification(shape, delta, 0.3 * delta)
    peak = np.linalg.norm(delta, axis=1).max()
    mantissa = scale / 10 ** np.floor(np.log10(scale))
    assert min(abs(mantissa - m) for m in (1, 2, 5)) < 1e-9
    drawn = scale * peak / shape.size
    assert drawn <= tv.MAGNIFIED_FRACTION < 2.5 * drawn


def test_load_arrows_point_along_the_projected_forces(mast):
    shape = tv.TrussShape.from_model(mast)
    forces = mast.load_case("tip_torsion").forces
    fig = tv.structure_figure(shape, "loads", view="xy", forces=forces)
    quiver = next(c for c in fig.axes[0].collections if hasattr(c, "U"))
    loaded = np.flatnonzero(np.any(forces != 0, axis=1))
    expected = forces[loaded][:, :2] * (0.15 * shape.size / np.linalg.norm(forces, axis=1).max())
    np.testing.assert_allclose(np.column_stack([quiver.U, quiver.V]), expected, rtol=1e-12)


def test_vgt_plot_draws_a_model_and_its_deformed_shape(tmp_path, capsys):
    for argv in (["plot", str(MAST), "--ids"], ["plot", str(MAST), "--case", "tip_x",
                                                 "--view", "iso"],
                 ["plot", str(MODELS / "vgt4.toml"), "--loads", "tip_down"]):
        out = tmp_path / f"{len(argv)}.png"
        assert main(argv + ["--output", str(out)]) == 0
        assert capsys.readouterr().out.strip() == str(out)
        assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert main(["plot", str(MAST), "--output", str(tmp_path / "m.svg")]) == 0
    assert (tmp_path / "m.svg").read_text().lstrip().startswith("<?xml")


@pytest.mark.parametrize("argv, words", [
    (["plot", str(MODELS / "warren8.toml"), "--view", "iso"], ["only the view 'xy'"]),
    (["plot", str(MAST), "--case", "nope"], ["unknown load case 'nope'"]),
    (["plot", str(MAST), "--output", "m.txt"], ["--output", ".png"]),
    (["plot", str(MAST), "--case", "tip_x", "--loads", "tip_y"], ["exclude each other"]),
])
def test_vgt_plot_bad_input_is_one_line_exit_2(argv, words, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and all(w in err for w in words), err


def test_the_readme_plot_examples_run(tmp_path, monkeypatch):
    """Every ``vgt plot`` line of README.md, run from the repository root (outputs moved
    into a temporary folder)."""
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    lines = re.findall(r"^vgt plot .*$", readme, flags=re.M)
    assert len(lines) >= 2
    monkeypatch.chdir(ROOT)
    for k, line in enumerate(lines):
        argv = line.split("#")[0].split()[1:]
        argv = [str(tmp_path / f"{k}_{a.split('/')[-1]}") if i and argv[i - 1] == "--output"
                else a for i, a in enumerate(argv)]
        assert main(argv) == 0, line
