"""Export to OpenSees and ParaView: the OpenSeesPy script reproduces vgt's statics (run in a
child process, tests/support/opensees_run.py), the VTK file holds the rods, kinds, links,
displacements and axial forces of vgt's statics and correction, and a campaign exports its
best placements."""

import json
from pathlib import Path

import meshio
import numpy as np
import pytest

from placement import build_study, run_study
from vgtcli import main
from vgtcore import ModelError, Statics, correct, load_model, model_to_dict
from vgtcore.export import opensees_script
from vgtcore.model import ROD_KINDS
from vgtexamples.models import tower3d

from opensees_run import run_opensees
from repo import MODELS


def strained_model(folder: Path) -> Path:
    """A model file: the 3D tower (statically indeterminate, so initial strains stress it) with
    alpha and density per rod, a thermal case, a length-error case, a mixed one (forces,
    self-weight, temperatures, length errors) and a random case."""
    base = model_to_dict(tower3d(levels=3, seed=3))
    rng = np.random.default_rng(3)
    rods = [r["id"] for r in base["rods"]]
    for r in base["rods"]:
        r["alpha"] = float(rng.uniform(0.5e-5, 2.5e-5))
        r["density"] = 2700.0
    errors = {r: float(x) for r, x in zip(rods[::2], rng.normal(0, 2e-4, len(rods[::2])))}
    base["groups"] = {"sun": rods[::3]}
    base["loads"] += [
        {"name": "hot", "temperature": {"sun": 60.0, "default": -10.0}},
        {"name": "made", "length_errors": errors},
        {"name": "mixed", "forces": base["loads"][0]["forces"], "gravity": [0.0, 0.0, -9.81],
         "temperature": {"sun": 30.0}, "length_errors": errors},
        {"name": "fab", "kind": "random", "length_sigma": {"default": 1e-4}}]
    path = folder / "strained.json"
    path.write_text(json.dumps(base), encoding="utf-8")
    return path


@pytest.mark.parametrize("name, cases", [
    ("vgt4", None), ("warren8", ["1.2*F1+-0.4*F2"]), ("fig7", ["payload"]),
    ("warren8", ["F1", "1.2*F1+-0.4*F2", "F1"]),          # several --case, one of them twice
    ("strained", None), ("strained", ["hot", "made", "0.5*mixed+2*L1"]),
    ("mast12", None)])                                  # a thermal case beside a random one
def test_opensees_script_reproduces_vgt_static(name, cases, tmp_path, capsys):
    """Every case the script holds (every fixed case, or each --case) has vgt's displacements
    and axial forces: temperatures and length errors are initial strains in OpenSees too, so
    the rods' forces are not k·elongation."""
    model_path = strained_model(tmp_path) if name == "strained" else MODELS / f"{name}.toml"
    argv = ["export", str(model_path), "--to", "opensees", "-o", str(tmp_path / "ops.py")]
    for case in cases or ():
        argv += ["--case", case]
    assert main(argv) == 0
    assert capsys.readouterr().out.strip() == str(tmp_path / "ops.py")
    got_cases = run_opensees(tmp_path / "ops.py")["cases"]
    model = load_model(model_path)
    fixed = [c.name for c in model.loads if not c.random]
    assert list(got_cases) == (list(dict.fromkeys(cases)) if cases else fixed)
    for c, got in got_cases.items():
        assert main(["static", str(model_path), "--case", c, "--json"]) == 0
        ours = json.loads(capsys.readouterr().out)
        d = np.array([ours["displacements"][n] for n in model.node_ids])
        theirs = np.array([got["displacements"][n] for n in model.node_ids])
        np.testing.assert_allclose(theirs, d, rtol=0, atol=1e-9 * np.abs(d).max(), err_msg=c)
        N = np.array([ours["axial_forces"][r] for r in model.rod_ids])
        assert np.abs(N).max() > 1.0, c
        np.testing.assert_allclose([got["axial_forces"][r] for r in model.rod_ids], N,
                                   rtol=0, atol=1e-9 * np.abs(N).max(), err_msg=c)


def test_random_cases_are_skipped_with_a_note(tmp_path, capsys):
    """A model with a random case exports its fixed cases; the random one is named in one
    note on stderr and in a comment of the script, never in its CASES."""
    out = tmp_path / "ops.py"
    assert main(["export", str(MODELS / "mast12.toml"), "--to", "opensees", "-o", str(out),
                 "--json"]) == 0
    printed, err = capsys.readouterr()
    assert err.count("\n") == 1 and err.startswith("vgt: note: ")
    assert "random load case 'fabrication' not exported" in err
    assert json.loads(printed)["cases"] == ["tip", "sun"]
    assert json.loads(printed)["skipped_random"] == ["fabrication"]
    text = out.read_text()
    compile(text, str(out), "exec")
    assert "'tip': {" in text and "'sun': {" in text
    mentions = [line for line in text.splitlines() if "fabrication" in line]
    assert mentions and all(line.lstrip().startswith("#") for line in mentions)


@pytest.mark.parametrize("case, words", [
    ("fabrication", "load case 'fabrication' is random"),
    ("tip+fabrication", "load combination 'tip+fabrication' holds the random case "
                        "'fabrication'")])
def test_asking_a_random_case_is_refused(case, words, tmp_path, capsys):
    out = tmp_path / "ops.py"
    assert main(["export", str(MODELS / "mast12.toml"), "--to", "opensees", "--case", "tip",
                 "--case", case, "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and words in err, err
    assert "OpenSees' static analysis has no random loads" in err
    assert not out.exists()


def test_opensees_script_lists_the_links_and_refuses_unknown_ones():
    model = load_model(MODELS / "warren8.toml")
    text = opensees_script(model, "F1", ["b5", "t4"])
    assert "ACTIVE_LINKS = ['b5', 't4']" in text
    assert "'F1': {\n        'forces': {'T2': [0.0, -10000.0]},\n        'initial_strains': {}," \
        in text
    compile(text, "ops.py", "exec")
    with pytest.raises(ModelError, match="unknown rod 'zz'"):
        opensees_script(model, None, ["zz"])


def test_vtk_file_holds_vgt_statics_and_correction(tmp_path, capsys):
    path = tmp_path / "vgt4.vtu"
    model_path = MODELS / "vgt4.toml"
    case, links = "1.2*tip_down+self_weight", ["c1_t2", "c2_b2", "c3_d2"]
    assert main(["export", str(model_path), "--to", "vtk", "--case", case, "--links",
                 ",".join(links), "-o", str(path), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["file"] == str(path)
    mesh = meshio.read(path)
    model = load_model(model_path)
    np.testing.assert_array_equal(mesh.points[:, :2], model.coords)
    np.testing.assert_array_equal(mesh.cells_dict["line"], model.rod_nodes)
    cell = {k: v[0] for k, v in mesh.cell_data.items()}
    assert [ROD_KINDS[k] for k in cell["kind"]] == list(model.kind)
    assert sorted(np.array(model.rod_ids)[cell["active_link"] == 1]) == sorted(links)
    statics = Statics(model)
    delta = statics.displacements(case)
    np.testing.assert_allclose(mesh.point_data["displacement"][:, :2],
                               delta.reshape(-1, 2), rtol=1e-14, atol=0)
    np.testing.assert_allclose(cell["axial_force"], statics.axial_forces(delta), rtol=1e-14)
    fixed = correct(statics, case, links).corrected.reshape(-1, 2)
    np.testing.assert_allclose(mesh.point_data["displacement_corrected"][:, :2], fixed,
                               rtol=1e-14, atol=1e-18)
    np.testing.assert_array_equal(mesh.point_data["supported"], model.fixed.sum(axis=1))


def test_export_at_a_configuration_and_bad_requests(tmp_path, capsys):
    fig7 = str(MODELS / "fig7.toml")
    assert main(["direct", fig7, "--set", "a1=0.9", "--json"]) == 0
    (tmp_path / "m.json").write_text(capsys.readouterr().out)
    out = tmp_path / "m.vtu"
    assert main(["export", fig7, "--to", "vtk", "--configuration", str(tmp_path / "m.json"),
                 "-o", str(out)]) == 0
    capsys.readouterr()
    x = json.loads((tmp_path / "m.json").read_text())["nodes"]
    model = load_model(fig7)
    np.testing.assert_array_equal(meshio.read(out).points[:, :2],
                                  [x[n] for n in model.node_ids])
    for argv, words in ((["--to", "vtk", "-o", str(tmp_path / "x.txt")], "must end in .vtu"),
                        (["--to", "stl"], "invalid choice"),
                        (["--to", "vtk", "--case", "nope"], "unknown load case 'nope'"),
                        (["--to", "vtk", "--case", "payload", "--case", "payload+side"],
                         "--to vtk: one --case at most"),
                        (["--to", "opensees", "--links", "a1,zz"], "unknown rod 'zz'")):
        assert main(["export", fig7, *argv]) == 2
        err = capsys.readouterr().err
        assert words in err and err.count("\n") == 1


def test_campaign_exports_its_best_placements(tmp_path):
    study = build_study(load_model(MODELS / "warren8.toml"), links=[1, 2], objective="points",
                        methods=["exhaustive"], loads=["F1+F2", "2*F1+F2"],
                        export=["vtk", "opensees"])
    result = run_study(study, output=tmp_path / "out", plots=False)
    model = study.model
    for u, row in result.best.iterrows():
        mesh = meshio.read(tmp_path / "out" / f"best_u{u}.vtu")
        chosen = sorted(np.array(model.rod_ids)[mesh.cell_data["active_link"][0] == 1])
        assert chosen == sorted(row["links"])
        load = next(l for l in study.loads if l.name == row["worst_load_set"])
        delta = Statics(model).displacements(load.cases)
        np.testing.assert_allclose(mesh.point_data["displacement"][:, :2], delta.reshape(-1, 2),
                                   rtol=1e-14)
        text = (tmp_path / "out" / f"best_u{u}_opensees.py").read_text()
        assert f"ACTIVE_LINKS = {sorted(row['links'])!r}" in text
        assert f"{row['worst_load_set']!r}: {{" in text
