"""A model's declared units: read and written, checked, and used in every label and column
— never in a computation."""

import re

import numpy as np
import pandas as pd
import pytest

from placement.campaign.runner import run_campaign
from vgtcli import main
from vgtcore import ModelError, Statics, load_model, model_from_dict, model_to_dict
from vgtcore.model import SI, Units

from repo import ROOT

MAST = ROOT / "studies" / "models" / "mast6.toml"

MODELS = MAST.parent


def test_units_default_to_si_and_every_bundled_model_stays_valid():
    for path in MODELS.glob("*.toml"):
        model = load_model(path)
        expected = Units("m", "kN") if path.name == "mast6.toml" else SI
        assert model.units == expected, path.name
    assert SI.energy == "J" and Units("mm", "kN").energy == "kN·mm"


def test_units_are_read_and_written_back():
    model = load_model(MODELS / "mast6.toml")
    data = model_to_dict(model)
    assert data["units"] == {"length": "m", "force": "kN"}
    again = model_from_dict(data, source="again")
    assert again.units == model.units
    # an SI model writes no units table, and one key alone keeps the other's default
    assert "units" not in model_to_dict(load_model(MODELS / "warren8.toml"))
    data["units"] = {"length": "mm"}
    assert model_from_dict(data, source="x").units == Units("mm", "N")


@pytest.mark.parametrize("units, words", [
    ({"length": "m m"}, ["units", "length must be a unit name", "'m m'"]),
    ({"force": 3}, ["units", "force must be a unit name", "3"]),
    ({"mass": "kg"}, ["units", "unknown key", "mass"]),
    ("SI", ["units", "must be a table"]),
])
def test_bad_units_are_one_line_naming_the_file_and_the_key(units, words):
    data = model_to_dict(load_model(MODELS / "warren8.toml"))
    data["units"] = units
    with pytest.raises(ModelError) as err:
        model_from_dict(data, source="bad.toml")
    message = str(err.value)
    assert message.startswith("bad.toml: ") and "\n" not in message
    assert all(w in message for w in words), message


def test_text_tables_print_the_models_units(capsys):
    assert main(["static", str(MODELS / "mast6.toml"), "--case", "tip_x"]) == 0
    out = capsys.readouterr().out
    model = load_model(MODELS / "mast6.toml")
    statics = Statics(model)
    energy = statics.energy(statics.displacements("tip_x"))
    first = out.splitlines()[0]
    assert re.search(rf"energy {energy:.6g} kN·m$", first), first
    assert "axial force (kN)" in out and "ux (m)" in out
    assert " J" not in out and "(N)" not in out
    assert main(["correct", str(MODELS / "mast6.toml"), "--case", "tip_x", "--links",
                 "L2a,L2b"]) == 0
    out = capsys.readouterr().out
    assert "force (kN)" in out and "stroke (m)" in out and "kN·m)" in out.splitlines()[0]
    assert main(["static", str(MODELS / "warren8.toml"), "--case", "F1"]) == 0
    out = capsys.readouterr().out
    assert out.splitlines()[0].endswith(" J") and "axial force (N)" in out


def test_units_name_the_columns_and_change_no_number(mast_run, mast_study, tmp_path):
    """The same study on the same numbers declared SI: every table is the same but for
    the unit in its column names."""
    _, out_kn, _ = mast_run
    si_text = re.sub(r"^units = .*$", "", MAST.read_text(encoding="utf-8"), flags=re.M)
    study = mast_study(tmp_path, si_text)
    out_si = tmp_path / "out"
    run_campaign(study, output=out_si, quiet=True)
    renames = {"links.csv": {"force_kN": "force_N"}}
    for name in ("links.csv", "nodes.csv", "placements.csv", "scenarios.csv",
                 "configurations.csv"):
        kn = pd.read_csv(out_kn / name, keep_default_na=False)
        si = pd.read_csv(out_si / name, keep_default_na=False)
        kn = kn.rename(columns=renames.get(name, {}))
        assert list(kn.columns) == list(si.columns), name
        numeric = [c for c in kn.columns if c not in ("seconds",)
                   and pd.api.types.is_float_dtype(kn[c])]
        np.testing.assert_array_equal(kn[numeric].to_numpy(), si[numeric].to_numpy(),
                                      err_msg=name)
    links = pd.read_csv(out_kn / "links.csv")
    assert {"force_kN", "stroke_m"} <= set(links.columns)
    nodes = pd.read_csv(out_kn / "nodes.csv")
    assert {"x_m", "y_m", "z_m", "ux_before_m", "uz_after_m"} <= set(nodes.columns)
    conf = pd.read_csv(out_kn / "configurations.csv")
    assert {"length_L1a_m", "length_L1b_m"} <= set(conf.columns)
