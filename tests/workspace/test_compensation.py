"""Compensation tables on the tilting mast (vgtexamples.models.tilting_mast, the bundled
studies/models/tilting_mast.json) over a box it assembles everywhere (a1 1.1-1.3 m, a2
0.92-1.3 m): compensation.csv is the exact correction (vgtcore.correct, member_checks) at
every configuration; the interpolant is the table at the sampled settings; its measured
error is what an independent computation finds — the Sobol' sample drawn again, each point
solved from the model's own geometry, the strokes interpolated by scipy from the CSV file and
applied as free elongations (vgtcore.initial_strain) — and falls as the grid grows; `vgt
compensate` prints the interpolant; the answers do not depend on n_jobs or on a resume; bad
keys are refused in one line."""

import json
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy.interpolate import RBFInterpolator, RegularGridInterpolator
from scipy.sparse.linalg import spsolve
from scipy.stats import qmc

import placement.campaign.phases.compensation as compensation_module
from placement import run_study
from placement.campaign import study_from_dict
from placement.campaign.runner import run_campaign
from placement.errors import StudyError
from vgtcli import main
from vgtcore import Statics, VGTError, correct, load_model, member_checks
from vgtcore.correction.applied import apply_strokes
from vgtcore.correction.direct import influence_matrix
from vgtcore.initial_strain import equivalent_forces
from vgtcore.position import solve_direct
from vgtexamples.models import tilting_mast, with_errors

from repo import ROOT

MODEL = ROOT / "studies" / "models" / "tilting_mast.json"
LOADS = ("down_right", "down_left")
BOX = {"a1": (1.1, 1.3), "a2": (0.92, 1.3)}


def study_text(configurations: str, links="2", candidates='["leg", "tl"]',
               compensation="check = 64", extra="") -> str:
    return (f'model = "{MODEL}"\nlinks = {links}\nmethods = ["exhaustive"]\n'
            f'candidates = {candidates}\n{extra}\n[configurations]\n{configurations}\n'
            f'[compensation]\n{compensation}\n')


def grid(n: int) -> str:
    return f'grid = {{ a1 = {{ steps = {n}, from = 1.1 }}, a2 = {{ steps = {n} }} }}'


def run(folder: Path, text: str, **kwargs) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "study.toml"
    path.write_text(text, encoding="utf-8")
    run_campaign(path, output=folder / "out", quiet=True, plots=False, **kwargs)
    return folder / "out"


@pytest.fixture(scope="module")
def grids(tmp_path_factory):
    """n -> the output folder of the n × n grid (one placement: leg + tl)."""
    tmp = tmp_path_factory.mktemp("compensation")
    return {n: run(tmp / f"g{n}", study_text(grid(n))) for n in (3, 5, 9)}


@pytest.fixture(scope="module")
def sobol(tmp_path_factory):
    """n -> the output folder of a Sobol' design of n settings (thin-plate spline)."""
    tmp = tmp_path_factory.mktemp("compensation_sobol")
    return {n: run(tmp / f"s{n}", study_text(
        f'sampling = "sobol"\nn = {n}\nbox = {{ a1 = [1.1, 1.3] }}', extra="seed = 5"))
        for n in (16, 64, 256)}


def table(out: Path) -> pd.DataFrame:
    return pd.read_csv(out / "compensation.csv", dtype={"configuration": str})


def error_row(out: Path, u: int = 2) -> dict:
    frame = pd.read_csv(out / "compensation_error.csv")
    return frame[frame["u"] == u].iloc[0].to_dict()


def scipy_interpolant(out: Path, u: int = 2):
    """Strokes (k, L·u) at lengths (k, 2), built with scipy from compensation.csv alone, as
    docs/campaign.md says: cubic / linear on the grid, thin-plate spline in unit
    coordinates on every configuration."""
    summary = json.loads((out / "summary.json").read_text())["compensation"]
    rows = table(out)
    rows = rows[rows["u"] == u]
    per = len(LOADS) * u
    points = rows[["length_a1_m", "length_a2_m"]].to_numpy()[::per]
    values = rows["stroke_m"].to_numpy().reshape(-1, per)
    kind = summary["interpolant"]
    if kind == "thin-plate":
        lo, hi = np.array(summary["box"]["lower"]), np.array(summary["box"]["upper"])
        f = RBFInterpolator((points - lo) / (hi - lo), values, kernel="thin_plate_spline",
                            degree=1)
        return lambda q: f((np.atleast_2d(q) - lo) / (hi - lo))
    a1, a2 = np.unique(points[:, 0]), np.unique(points[:, 1])
    grid_values = np.empty((a1.size, a2.size, per))
    grid_values[np.searchsorted(a1, points[:, 0]), np.searchsorted(a2, points[:, 1])] = values
    f = RegularGridInterpolator((a1, a2), grid_values, method=kind,
                                **({"solver": spsolve} if kind == "cubic" else {}))
    return lambda q: f(np.atleast_2d(q))


def cli_json(capsys, *args) -> dict:
    assert main(["compensate", *map(str, args), "--json"]) == 0
    return json.loads(capsys.readouterr().out)


# -- the state of given strokes (vgtcore) ---------------------------------------------------

@pytest.mark.parametrize("objective", ["energy", "points", "component"])
def test_applied_strokes_are_free_elongations_and_the_exact_ones_give_the_correction(objective):
    model = load_model(ROOT / "studies" / "models" / "vgt4.toml")
    statics = Statics(model)
    links = ["c1_t2", "c2_b2", "c1_b1"]
    exact = correct(statics, "tip_down", links, objective)
    same = apply_strokes(statics, "tip_down", links, exact.strokes, objective)
    assert same.beta == pytest.approx(exact.beta, rel=1e-12, abs=1e-14)
    assert same.energy_before == pytest.approx(exact.energy_before, rel=1e-12)
    e = exact.strokes * (1 + 0.05 * np.arange(1, 4))
    other = apply_strokes(statics, "tip_down", links, e, objective)
    assert other.beta > exact.beta                       # eq 25 is the minimum over f
    # the strokes as free elongations of the link rods: K δ* = F + Σ k e h (initial_strain)
    e0 = np.zeros(model.n_rods)
    e0[model.rod_indices(links)] = e
    F = model.case_vector("tip_down")
    after = statics.solve(F + equivalent_forces(model, e0))
    np.testing.assert_allclose(other.corrected, after, rtol=1e-9, atol=1e-12 * np.abs(after).max())
    if objective == "energy":       # v(f) − v(f*) = ½ Δfᵀ A Δf, A = Uᵀ K U (eq 26)
        U = influence_matrix(statics, model.rod_indices(links))
        df = other.forces - exact.forces
        assert other.energy_after - exact.energy_after == pytest.approx(
            0.5 * df @ (U.T @ (statics.K @ U)) @ df, rel=1e-6)
        assert other.energy_after == pytest.approx(statics.energy(after), rel=1e-12)


# -- compensation.csv -------------------------------------------------------------------------

def test_the_table_is_the_exact_correction_at_every_configuration(grids):
    out = grids[5]
    model = load_model(MODEL)
    rows = table(out)
    coords = pd.read_csv(out / "coordinates.csv", dtype={"configuration": str})
    links_csv = pd.read_csv(out / "links.csv", dtype={"configuration": str})
    assert sorted(rows["u"].unique()) == [2] and len(rows) == 25 * 2 * 2
    for name, block in rows.groupby("configuration", sort=False):
        x = coords[coords["configuration"] == name][["x", "y"]].to_numpy()
        conf = model.with_coords(x)
        for a in ("a1", "a2"):        # the setting is the configuration's
            assert conf.lengths[conf.rod_index(a)] == pytest.approx(
                block[f"length_{a}_m"].iloc[0], abs=1e-9)
        statics = Statics(conf)
        for ls, part in block.groupby("load_set", sort=False):
            links = list(part["link"])
            exact = correct(statics, ls, links, "energy")
            checks = member_checks(statics, ls, exact)
            np.testing.assert_allclose(part["stroke_m"], exact.strokes, rtol=1e-12)
            np.testing.assert_allclose(part["force_N"], exact.forces, rtol=1e-12)
            np.testing.assert_allclose(part["link_load_N"], checks.link_loads, rtol=1e-10)
            assert part["beta"].iloc[0] == pytest.approx(exact.beta, rel=1e-12)
            fast = links_csv[(links_csv["configuration"] == name)
                             & (links_csv["load_set"] == ls)].set_index("link")
            np.testing.assert_allclose(part["stroke_m"], fast.loc[links, "stroke_m"],
                                       rtol=1e-8)         # the fast form, 10 digits


def test_random_load_sets_are_left_out_with_the_reason(tmp_path):
    model = with_errors(tilting_mast())
    data = {"model": "m.json", "links": 1, "methods": ["exhaustive"], "candidates": ["tl", "tr"],
            "loads": ["down_right", "fab"],
            "configurations": {"grid": {"a1": {"steps": 2, "from": 1.1},
                                        "a2": {"steps": 2}}},
            "compensation": {"check": 4}}
    out = tmp_path / "out"
    result = run_study(study_from_dict(data, tmp_path / "s.toml", models={"model": model}),
                       output=out, plots=False)
    assert set(table(out)["load_set"]) == {"down_right"}
    assert len(result.tables["compensation"]) == 4 and len(result.tables["compensation_error"]) == 1
    record = json.loads((out / "summary.json").read_text())["compensation"]
    assert record["load_sets"] == ["down_right"] and record["interpolant"] == "linear"
    assert "zero mean" in record["left_out"]["fab"]
    data["loads"] = ["fab"]
    with pytest.raises(StudyError, match="every load set is random"):
        study_from_dict(data, tmp_path / "s.toml", models={"model": model})


# -- the interpolant ---------------------------------------------------------------------------

def test_the_interpolant_gives_the_table_at_the_sampled_settings(grids, sobol, capsys):
    for out in (grids[3], grids[5], sobol[16]):
        rows = table(out)
        scale = rows["stroke_m"].abs().max()
        for name in rows["configuration"].unique()[::3]:
            block = rows[rows["configuration"] == name]
            got = cli_json(capsys, out, "--u", 2, "--at",
                           f"a1={float(block['length_a1_m'].iloc[0])!r},"
                           f"a2={float(block['length_a2_m'].iloc[0])!r}")
            for _, row in block.iterrows():
                assert got["strokes"][row["load_set"]][row["link"]] == pytest.approx(
                    row["stroke_m"], abs=1e-12 * scale)


def test_vgt_compensate_prints_the_interpolant(grids, sobol, capsys):
    rng = np.random.default_rng(1)
    for out, kind in ((grids[3], "linear"), (grids[9], "cubic"), (sobol[64], "thin-plate")):
        f = scipy_interpolant(out)
        for q in rng.uniform([1.1, 0.92], [1.3, 1.3], size=(4, 2)):
            at = f"a1={float(q[0])!r},a2={float(q[1])!r}"
            got = cli_json(capsys, out, "--u", 2, "--at", at)
            assert got["interpolant"] == kind and got["links"] == ["leg", "tl"]
            want = f(q)[0].reshape(2, 2)
            for l, ls in enumerate(LOADS):
                np.testing.assert_allclose([got["strokes"][ls][k] for k in ("leg", "tl")],
                                           want[l], rtol=1e-12, atol=1e-18)
            assert main(["compensate", str(out), "--u", "2", "--at", at,
                         "--load-set", "down_left"]) == 0
            text = capsys.readouterr().out
            printed = [float(x) for x in re.findall(r"down_left\s+\S+\s+(\S+)", text)]
            np.testing.assert_allclose(printed, want[1], rtol=1e-8)


def test_vgt_compensate_refuses_in_one_line(grids, tmp_path, capsys):
    out = grids[3]
    cases = [([str(tmp_path), "--u", "2", "--at", "a1=1.2,a2=1"], "needs a [compensation]"),
             ([str(out), "--u", "2", "--at", "a1=1.0,a2=1"], "outside the box [1.1, 1.3] m"),
             ([str(out), "--u", "2", "--at", "a1=1.2"], "give a2 too"),
             ([str(out), "--u", "2", "--at", "a1=1.2,a3=1"], "a3 is not an actuator"),
             ([str(out), "--u", "1", "--at", "a1=1.2,a2=1"], "no u = 1 (it has u = 2)"),
             ([str(out), "--u", "2", "--at", "a1=1.2,a2=x"], "is not a number"),
             ([str(out), "--u", "2", "--at", "a1=1.2,a2=1", "--load-set", "wind"],
              "the table has down_right, down_left")]
    for args, words in cases:
        assert main(["compensate", *args]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and err.startswith("vgt: error:") and words in err, err


# -- the measured error ----------------------------------------------------------------------

def test_the_error_is_the_beta_of_the_interpolated_strokes_on_the_sobol_sample(grids):
    """Everything again, independently: the Sobol' sample (seed [0, 3]), each point solved
    from the model's own geometry, the exact correction, the strokes interpolated by scipy
    from the CSV file and applied as free elongations, β of that state."""
    out = grids[5]
    model = load_model(MODEL)
    f = scipy_interpolant(out)
    z = qmc.Sobol(2, scramble=True, rng=np.random.default_rng(np.random.SeedSequence([0, 3])))
    lo, hi = np.array([1.1, 0.92]), np.array([1.3, 1.3])
    excess, stroke_error = [], []
    S = model.rod_indices(["leg", "tl"])
    for q in lo + z.random(64) * (hi - lo):
        conf = model.with_coords(solve_direct(model, {"a1": q[0], "a2": q[1]}, tol=1e-12).x)
        statics = Statics(conf)
        e = f(q)[0].reshape(2, 2)
        for l, ls in enumerate(LOADS):
            exact = correct(statics, ls, ["leg", "tl"], "energy")
            F = conf.case_vector(ls)
            e0 = np.zeros(conf.n_rods)
            e0[S] = e[l]
            before = statics.energy(statics.solve(F))
            after = statics.energy(statics.solve(F + equivalent_forces(conf, e0)))
            excess.append(after / before - exact.beta)
            stroke_error += list(np.abs(e[l] - exact.strokes))
    row = error_row(out)
    assert row["points"] == row["usable"] == 64 and row["skipped"] == 0
    assert row["beta_excess_max"] == pytest.approx(max(excess), rel=1e-6)
    assert row["beta_excess_mean"] == pytest.approx(np.mean(excess), rel=1e-6)
    assert row["stroke_error_max_m"] == pytest.approx(max(stroke_error), rel=1e-6)
    assert row["stroke_error_mean_m"] == pytest.approx(np.mean(stroke_error), rel=1e-6)
    assert min(excess) > -1e-12                     # the exact strokes are the optimum
    summary = json.loads((out / "summary.json").read_text())["compensation"]
    assert summary["per_u"][0]["beta_excess_max"] == row["beta_excess_max"]
    assert summary["check"] == {"points": 64, "usable": 64, "skipped": 0, "seed": [0, 3]}


def test_the_error_falls_as_the_sample_grows(grids, sobol):
    for folders, kinds in ((grids, ["linear", "cubic", "cubic"]),
                           (sobol, ["thin-plate"] * 3)):
        rows = [error_row(out) for out in folders.values()]
        assert [r["interpolant"] for r in rows] == kinds
        for key in ("beta_excess_max", "beta_excess_mean", "stroke_error_max_m",
                    "stroke_error_mean_m"):
            values = [r[key] for r in rows]
            assert values[0] > values[1] > values[2] > 0, (key, values)


def test_unreachable_check_points_are_skipped_and_counted(tmp_path):
    """The study's own box (a1 from 0.9 m): its corner cannot be assembled; the grid has holes,
    so auto takes the thin-plate spline on the settings it has."""
    out = run(tmp_path, study_text(
        'grid = { a1 = { steps = 4 }, a2 = { steps = 4 } }\nunreachable = "skip"'))
    row = error_row(out)
    assert row["interpolant"] == "thin-plate"
    assert 0 < row["skipped"] < 64 and row["usable"] + row["skipped"] == 64
    summary = json.loads((out / "summary.json").read_text())
    assert summary["compensation"]["check"]["skipped"] == row["skipped"]
    assert len(table(out)["configuration"].unique()) == summary["configurations"] < 16


# -- what is written, and when ---------------------------------------------------------------

def test_same_answers_with_other_n_jobs_after_an_interruption(grids, tmp_path, monkeypatch):
    reference = grids[5]
    real, calls = compensation_module.check_chunk, []

    def interrupted(*args):                      # the second chunk of the check
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(*args)
    monkeypatch.setattr(compensation_module, "check_chunk", interrupted)
    with pytest.raises(KeyboardInterrupt):
        run(tmp_path, study_text(grid(5)))
    ckpt = tmp_path / "out" / ".checkpoint"
    assert (ckpt / "compensation_0003.npz").is_file()
    assert (ckpt / "compensation_check_0000.npz").is_file()
    assert not (ckpt / "compensation_check_0001.npz").exists()
    monkeypatch.setattr(compensation_module, "check_chunk", real)
    run_campaign(tmp_path / "study.toml", output=tmp_path / "out", quiet=True, plots=False,
                 resume=True, n_jobs=2)
    parallel = run(tmp_path / "parallel", study_text(grid(5)), n_jobs=2)   # every chunk a task
    for folder in (tmp_path / "out", parallel):
        for name in ("compensation.csv", "compensation_error.csv"):
            assert (reference / name).read_bytes() == (folder / name).read_bytes()
        a, b = (json.loads((d / "summary.json").read_text())["compensation"]
                for d in (reference, folder))
        a.pop("seconds"), b.pop("seconds")
        assert a == b


def test_a_study_without_the_key_writes_what_it_wrote(grids, tmp_path, same_outputs):
    text = study_text(grid(3)).split("[compensation]")[0]
    out = run(tmp_path, text)
    assert not list(out.glob("compensation*"))
    assert "compensation" not in json.loads((out / "summary.json").read_text())
    with_key = tmp_path / "with"
    with_key.mkdir()
    for p in grids[3].iterdir():                 # the same run with the key, its files aside
        if p.is_file() and not p.name.startswith("compensation"):
            (with_key / p.name).write_bytes(p.read_bytes())
    for folder in (out, with_key):       # the study files differ (hash, relative model path)
        summary = json.loads((folder / "summary.json").read_text())
        for key in ("compensation", "inputs", "model"):
            summary.pop(key, None)
        (folder / "summary.json").write_text(json.dumps(summary))
    same_outputs(out, with_key)


# -- the study key ---------------------------------------------------------------------------

def test_bad_compensation_keys_are_refused_in_one_line(tmp_path):
    path = tmp_path / "s.toml"
    base = {"model": str(MODEL), "links": 2, "methods": ["exhaustive"],
            "configurations": {"grid": {"a1": {"steps": 3, "from": 1.1}, "a2": {"steps": 3}}},
            "compensation": {}}
    sobol = {"sampling": "sobol", "n": 8}
    cases = [
        ({"compensation": {"checks": 4}}, "compensation: unknown option 'checks'"),
        ({"compensation": {"check": 0}}, "compensation.check: expected an integer >= 1"),
        ({"compensation": {"interpolant": "spline"}}, "compensation.interpolant: expected one of"),
        ({"compensation": 3}, "compensation: expected a table"),
        ({"configurations": None}, "no actuator box to interpolate the strokes over: the "
                                   "configurations are the model's own geometry"),
        ({"configurations": {"sequence": [{"a1": 1.2}, {"a1": 1.25}]}},
         "the configurations are a sequence of settings"),
        ({"configurations": {"grid": {"a1": [1.2], "a2": [1.0]}}},
         "a grid that holds every actuator at one length"),
        ({"configurations": {"sampling": "grid", "n": 1}}, "one level per actuator"),
        ({"configurations": {"sampling": "lhs", "n": 2}}, "at least 3 settings over 2"),
        ({"configurations": sobol, "compensation": {"interpolant": "cubic"}},
         "interpolates on a grid, and the configurations are a sobol design"),
        ({"compensation": {"interpolant": "cubic"}},
         "needs at least 4 levels per actuator, and a1 has 3"),
        ({"configurations": {"grid": {"a1": {"steps": 5, "from": 1.1}, "a2": {"steps": 5}},
                             "unreachable": "skip"},
          "compensation": {"interpolant": "linear"}}, "may have holes"),
        ({"compensation": {"check": 2 ** 40}}, "points of the compensation check"),
    ]
    for change, words in cases:
        data = {**base, **change}
        if data["configurations"] is None:
            del data["configurations"]
        with pytest.raises(VGTError) as info:
            study_from_dict(data, path)
        message = str(info.value)
        assert "\n" not in message and message.startswith(f"{path}: compensation"), message
        assert words in message, message
    study = study_from_dict({**base, "configurations": sobol}, path)
    assert study.compensation.interpolant == "auto" and study.compensation.check_points() == 64


def test_the_bundled_study_prints_what_docs_cli_shows(tmp_path, capsys):
    out = tmp_path / "out"
    run_campaign(ROOT / "studies" / "tilting_mast_compensation.toml", output=out, quiet=True,
                 plots=False)
    page = (ROOT / "docs" / "cli.md").read_text(encoding="utf-8")
    excerpt = re.search(r"^<!-- compensate output -->\n```text\n(.*?)^```", page,
                        flags=re.S | re.M).group(1).splitlines()
    assert main(["compensate", str(out), "--u", "2", "--at", "a1=1.25,a2=0.95"]) == 0
    assert capsys.readouterr().out.splitlines() == excerpt
    row = error_row(out)
    assert row["interpolant"] == "cubic" and row["points"] == row["usable"] == 256
    worst, mean = map(float, re.search(r"β at most (\S+) above the exact correction's, (\S+) "
                                       r"on average", " ".join(page.split())).groups())
    assert worst == pytest.approx(row["beta_excess_max"], rel=0.05)
    assert mean == pytest.approx(row["beta_excess_mean"], rel=0.05)
