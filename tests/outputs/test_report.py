"""``vgt report`` redraws every plot from the CSV files alone (no model file needed)."""

import json
import shutil
import struct
import zlib
from pathlib import Path

import pandas as pd
import pytest

from placement.campaign.report import plots as report
from placement.campaign.runner import run_campaign
from vgtcli import main

from repo import MODELS

STUDY = """
name = "tiny"
model = "model.toml"
links = [1, 2]
objective = "points"
methods = ["ga", "greedy+swap"]
seed = 3
reference = ["c1_4", "c2_1"]
[configurations]
sequence = [{ a1 = 0.95 }, { a2 = 0.85 }, { a3 = 0.75 }]
[ga]
population = 12
generations = 6
"""


def png_size(path: Path) -> tuple[int, int]:
    """(width, height) of a PNG, after checking its signature and the IHDR chunk's CRC."""
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", f"{path.name} is not a PNG"
    length, kind = struct.unpack(">I4s", data[8:16])
    assert kind == b"IHDR" and length == 13
    body = data[16:16 + length]
    (crc,) = struct.unpack(">I", data[16 + length:20 + length])
    assert zlib.crc32(kind + body) == crc
    assert data.endswith(b"IEND\xaeB`\x82")
    return struct.unpack(">II", body[:8])


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("report")
    shutil.copy(MODELS / "fig7.toml", tmp / "model.toml")
    (tmp / "tiny.toml").write_text(STUDY, encoding="utf-8")
    out = tmp / "out"
    run_campaign(tmp / "tiny.toml", output=out, quiet=True)
    return tmp, out


def test_campaign_writes_every_plot(finished):
    _, out = finished
    for name in report.PLOTS:
        w, h = png_size(out / name)
        assert w > 100 and h > 100


def test_report_redraws_the_plots_from_csv_only(finished, capsys, monkeypatch):
    tmp, out = finished
    alone = tmp / "alone"
    alone.mkdir()
    for csv in out.glob("*.csv"):                 # the CSV files and nothing else
        shutil.copy(csv, alone / csv.name)
    (tmp / "model.toml").rename(tmp / "gone.toml")  # the model file is not there any more

    import vgtcore.model
    from vgtcli.main import build_parser
    build_parser()      # the command modules imported first: they keep the real load_model
    def no_models(*args, **kwargs):
        raise AssertionError("vgt report read a model file")
    monkeypatch.setattr(vgtcore.model, "load_model", no_models)

    assert main(["report", str(alone)]) == 0
    printed = capsys.readouterr().out.split()
    assert sorted(Path(p).name for p in printed) == sorted(report.PLOTS + ("report.html",))
    for name in report.PLOTS:
        w, h = png_size(alone / name)
        assert w > 100 and h > 100
    # deleting the PNGs of the original folder and redrawing them gives them back
    for png in out.glob("*.png"):
        png.unlink()
    assert main(["report", str(out)]) == 0
    assert all((out / name).is_file() for name in report.PLOTS)
    (tmp / "gone.toml").rename(tmp / "model.toml")


def test_plot_data_is_in_the_csv_files(finished):
    _, out = finished
    nodes = pd.read_csv(out / "nodes.csv")
    rods = pd.read_csv(out / "rods.csv")
    placements = pd.read_csv(out / "placements.csv")
    featured = placements[placements["featured"]]
    assert len(featured) == 1 and featured.iloc[0]["u"] == 2
    chosen = set(rods.loc[rods["chosen"], "rod"])
    assert chosen == set(json.loads(featured.iloc[0]["links"]))
    assert set(rods["node_a"]) | set(rods["node_b"]) <= set(nodes["node"])
    assert {"ux_before_m", "uy_before_m", "ux_after_m", "uy_after_m"} <= set(nodes.columns)
    # the points objective of the featured placement: its worst β is the corrected share of
    # the precision point's squared displacement (eqs 28-30, weight 1)
    p = nodes[nodes["precision"]]
    before = (p[["ux_before_m", "uy_before_m"]] ** 2).to_numpy().sum()
    after = (p[["ux_after_m", "uy_after_m"]] ** 2).to_numpy().sum()
    assert after / before == pytest.approx(featured.iloc[0]["worst_beta"], rel=1e-6, abs=1e-14)


def test_missing_csv_is_one_line(tmp_path, capsys):
    assert main(["report", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "placements.csv is missing" in err and len(err.strip().splitlines()) == 1
