"""report.html in a real browser: headless Chromium opens it from the folder (file://, no
server, no network), and the test asserts no console errors, every plot drawn, the 3D view
on a WebGL canvas, the tables filled, and saves a screenshot.

Needs Debian's ``chromium`` (``apt-get install chromium``); skipped without it. Set
``VGT_SCREENSHOTS=DIR`` to keep the screenshots.
"""

import os
import shutil
import time

import numpy as np
import pytest
from matplotlib.image import imread

from placement.campaign.runner import run_campaign

from headless import Page, chromium
from repo import ROOT

MAST = ROOT / "studies" / "models" / "mast6.toml"

pytestmark = pytest.mark.skipif(chromium() is None, reason="no chromium on PATH (install "
                                "Debian's: apt-get install chromium)")

STATE = """(() => {
  const plots = [...document.querySelectorAll('.js-plotly-plot')];
  const gl = document.querySelector('#truss-view canvas');
  const box = document.getElementById('truss-view').getBoundingClientRect();
  return {plots: plots.length, drawn: plots.filter(d => d._fullLayout).length,
          webgl: !!gl && gl.width > 0 && gl.height > 0,
          truss: [box.left + window.scrollX, box.top + window.scrollY, box.width, box.height],
          visible: document.getElementById('truss-view').data
                     .filter(t => t.visible === true).map(t => t.name),
          rows: Object.fromEntries([...document.querySelectorAll('table.data')]
                  .map(t => [t.id, t.tBodies[0].rows.length])),
          notes: [...document.querySelectorAll('.js-plotly-plot')]
                  .filter(d => /WebGL is not supported/.test(d.textContent)).length};
})()"""


@pytest.fixture(scope="module")
def flat_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("flat")
    shutil.copy(ROOT / "studies" / "models" / "fig7.toml", tmp / "model.toml")
    (tmp / "tiny.toml").write_text(
        'name = "tiny"\nmodel = "model.toml"\nlinks = [1, 2]\nobjective = "points"\n'
        'methods = ["greedy+swap"]\n[configurations]\nsequence = [{ a1 = 0.95 }, '
        '{ a2 = 0.85 }]\n', encoding="utf-8")
    run_campaign(tmp / "tiny.toml", output=tmp / "out", quiet=True)
    return tmp / "out"


def _open(folder, shot):
    with Page(chromium()) as page:
        page.open(folder / "report.html")
        end = time.monotonic() + 60
        while True:
            state = page.evaluate(STATE)
            if state["plots"] and state["drawn"] == state["plots"] or time.monotonic() > end:
                break
            time.sleep(0.25)
        page.screenshot(shot)
        errors = page.errors()
    return state, errors


@pytest.mark.parametrize("which", ["3d", "2d"])
def test_report_opens_in_chromium_without_errors(which, mast_run, flat_run, tmp_path):
    folder = mast_run[1] if which == "3d" else flat_run
    shot = tmp_path / f"report_{which}.png"
    state, errors = _open(folder, shot)
    assert errors == []
    assert state["plots"] == state["drawn"] == 5 and state["notes"] == 0
    if which == "3d":
        assert state["webgl"]                     # the 3D view is drawn on a WebGL canvas
        assert state["visible"][-1] == "chosen links, u = 2 (ga)"
    us = 2
    assert state["rows"]["beta-u"] == us and state["rows"]["overview"] == 11
    assert state["rows"]["links-table"] == 1 + 2 and state["rows"]["inputs"] == 2
    image = imread(shot)
    assert image.shape[0] > 2000 and image.shape[1] >= 1000
    x, y, w, h = (int(round(v)) for v in state["truss"])
    r, g, b = np.moveaxis(image[y:y + h, x:x + w, :3], -1, 0)
    drawn = (r + g + b) < 2.9                     # not white: rods, axes, legend
    red = (np.abs(r - 0.84) < 0.12) & (g < 0.35) & (b < 0.35)   # the chosen links' colour
    assert drawn.mean() > 0.01 and red.sum() > 100
    if os.environ.get("VGT_SCREENSHOTS"):
        shutil.copy(shot, os.environ["VGT_SCREENSHOTS"])
