"""Fixtures shared by the test modules (no test module imports another).

``same_outputs``: the comparison of two campaign output folders, value for value, timings
aside (the campaign and cluster tests compare runs with it); ``mast_study``: a function
that writes a small 3D campaign on the bundled mast (kilonewtons) into a folder;
``mast_run``: that campaign, run once.
"""

import json
from pathlib import Path

import pandas as pd
import pytest

from placement.campaign.runner import run_campaign

from repo import ROOT

CSV_FILES = ("placements.csv", "scenarios.csv", "history.csv", "links.csv",
             "configurations.csv", "coordinates.csv", "nodes.csv", "rods.csv", "sizing.csv")
#: columns that measure time, not results
TIMING = ("seconds", "compute_seconds", "resumed")


def _same_outputs(a: Path, b: Path):
    """Every CSV file and summary.json equal, value for value, except the timings."""
    for name in CSV_FILES:
        fa, fb = pd.read_csv(a / name), pd.read_csv(b / name)
        keep = [c for c in fa.columns if c not in TIMING]
        assert list(fa.columns) == list(fb.columns), name
        pd.testing.assert_frame_equal(fa[keep], fb[keep], check_exact=True, obj=name)
    sa, sb = (json.loads((d / "summary.json").read_text()) for d in (a, b))
    for s in (sa, sb):
        for key in TIMING:
            s.pop(key, None)
        for r in s["results"]:
            r.pop("seconds")
    assert sa == sb


@pytest.fixture(scope="session")
def same_outputs():
    """``same_outputs(a, b)`` asserts that two campaign folders hold the same results."""
    return _same_outputs


MAST = ROOT / "studies" / "models" / "mast6.toml"

MAST_STUDY = """
name = "mast_tiny"
model = "mast6.toml"
links = [1, 2]
methods = ["ga", "greedy+swap"]
seed = 11
reference = ["L2a", "L2b"]
[configurations]
grid = { L1a = [0.97, 1.03] }
[ga]
population = 16
generations = 5
starts = 2
"""


def write_mast_study(folder: Path, model_text: str | None = None) -> Path:
    """The tiny mast study and a copy of the model (``model_text`` in place of it) in
    ``folder``; returns the study file."""
    (folder / "mast6.toml").write_text(model_text if model_text is not None
                                       else MAST.read_text(encoding="utf-8"), encoding="utf-8")
    study = folder / "mast_tiny.toml"
    study.write_text(MAST_STUDY, encoding="utf-8")
    return study


@pytest.fixture(scope="session")
def mast_run(tmp_path_factory):
    """(study file, output folder, CampaignResult) of the tiny 3D mast campaign."""
    tmp = tmp_path_factory.mktemp("mast")
    study = write_mast_study(tmp)
    out = tmp / "out"
    result = run_campaign(study, output=out, quiet=True)
    return study, out, result


@pytest.fixture(scope="session")
def mast_study():
    """``mast_study(folder, model_text=None)`` writes the tiny mast study (see
    :func:`write_mast_study`) and returns its path."""
    return write_mast_study
