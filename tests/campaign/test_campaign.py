"""The campaign runner: resume after SIGKILL, determinism over n_jobs, overwrite rules, and the
bundled Fig. 4 study against an independent exhaustive loop over vgtcore.correction.direct.correct."""

import itertools
import json
import math
import signal
import subprocess
import sys
import time

import numpy as np
import pandas as pd
import pytest

from placement.campaign.folder.outputs import Checkpoint, prepare_output
from placement.campaign.runner import run_campaign
from vgtcli import main
from vgtcore import Statics, load_model
from vgtcore.correction.direct import correct

from repo import MODELS, ROOT

SMALL = f"""
name = "small"
model = "{(MODELS / 'fig7.toml').as_posix()}"
links = [1, 3]
objective = "energy"
methods = ["ga", "greedy", "random", "exhaustive"]
seed = 7
[configurations.trajectory]
node = "P"
points = [[2.75, 2.1], [2.6, 2.25], [2.45, 2.3], [2.3, 2.2]]
[ga]
population = 30
generations = GENERATIONS
stall = 0
starts = 2
checkpoint_every = 3
[random]
samples = 200
"""


def small_study(tmp_path, generations=40, name="small.toml"):
    path = tmp_path / name
    path.write_text(SMALL.replace("GENERATIONS", str(generations)), encoding="utf-8")
    return path


def test_n_jobs_one_and_two_give_identical_results(tmp_path, same_outputs):
    study = small_study(tmp_path)
    one = run_campaign(study, output=tmp_path / "one", quiet=True, n_jobs=1)
    two = run_campaign(study, output=tmp_path / "two", quiet=True, n_jobs=2, backend="loky")
    same_outputs(tmp_path / "one", tmp_path / "two")
    # and the runs are real: 4 configurations × 2 load sets, 4 methods × 3 u
    assert one.scenarios.n_scenarios == 8 and len(two.results) == 12
    assert not (tmp_path / "one" / ".checkpoint").exists()


@pytest.mark.slow
def test_resume_after_sigkill_equals_an_uninterrupted_run(tmp_path, same_outputs):
    study = small_study(tmp_path, generations=200)
    ref = tmp_path / "ref"
    run_campaign(study, output=ref, quiet=True)

    out = tmp_path / "killed"
    cmd = [sys.executable, "-m", "vgtcli", "place", str(study), "--output", str(out),
           "--quiet"]
    proc = subprocess.Popen(cmd, cwd=tmp_path, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE)
    ckpt = out / ".checkpoint"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and proc.poll() is None:
        if list(ckpt.glob("ga_u2_s0.npz")):          # the GA of the second u is under way
            break
        time.sleep(0.005)
    assert proc.poll() is None, "the run ended before it could be killed"
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    # killed in the middle of a GA: its saved state is unfinished, no output written yet
    state = Checkpoint(out).load_npz("ga_u2_s0")
    assert 0 < int(state["generation"]) < 200 and str(state["message"]) == ""
    assert Checkpoint(out).has("run_ga_u1") and not Checkpoint(out).has("run_ga_u2")
    assert not (out / "summary.json").exists()

    # without --resume the unfinished folder is refused
    again = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True)
    assert again.returncode == 2 and "unfinished run" in again.stderr
    assert len(again.stderr.strip().splitlines()) == 1

    done = subprocess.run(cmd + ["--resume"], cwd=tmp_path, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert not ckpt.exists()
    same_outputs(ref, out)
    assert json.loads((out / "summary.json").read_text())["resumed"] is True


def test_resume_refuses_a_changed_study(tmp_path, capsys):
    study = small_study(tmp_path)
    out = tmp_path / "out"
    ckpt = prepare_output(out, {"small.toml": "0" * 64})[0]    # a checkpoint of other contents
    ckpt.save_json("configurations", {})
    code = main(["place", str(study), "--output", str(out), "--resume", "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and "changed since the checkpoint" in err
    assert len(err.strip().splitlines()) == 1


def test_existing_output_folder_needs_force(tmp_path, capsys):
    study = small_study(tmp_path, generations=3)
    out = tmp_path / "out"
    assert main(["place", str(study), "--output", str(out), "--quiet"]) == 0
    first = pd.read_csv(out / "placements.csv").drop(columns="seconds")
    (out / "placements.csv").write_text("edited\n")
    capsys.readouterr()
    assert main(["place", str(study), "--output", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "use --force" in err
    assert (out / "placements.csv").read_text() == "edited\n"        # untouched
    assert main(["place", str(study), "--output", str(out), "--quiet", "--force"]) == 0
    pd.testing.assert_frame_equal(pd.read_csv(out / "placements.csv").drop(columns="seconds"),
                                  first)


def test_fig4_best_pair_equals_an_independent_exhaustive_loop(tmp_path):
    out = tmp_path / "fig4"
    result = run_campaign(ROOT / "studies" / "paper_fig4.toml", output=out, quiet=True)
    model = load_model(MODELS / "warren8.toml")
    statics = Statics(model)
    betas = {}
    for pair in itertools.combinations(model.rod_ids, 2):
        betas[pair] = correct(statics, "F1+F2", pair, objective="points").beta
    best = min(betas.values())
    exhaustive = next(r for r in result.results if r.method == "exhaustive")
    assert exhaustive.evaluations == math.comb(33, 2) == len(betas) == 528
    assert exhaustive.objective == pytest.approx(best, rel=1e-9)
    ties = {frozenset(p) for p, b in betas.items() if b <= best * (1 + 1e-9)}
    assert frozenset(exhaustive.links) in ties
    # the figure of merit: corrected precision-point displacement as a percentage of before
    res = correct(statics, "F1+F2", exhaustive.links, objective="points")
    dofs, _ = model.precision_dofs()
    percent = 100 * np.linalg.norm(res.corrected[dofs]) / np.linalg.norm(res.displacements[dofs])
    summary = json.loads((out / "summary.json").read_text())
    assert summary["precision_points"]["percent"] == pytest.approx(percent, rel=1e-9)
    assert summary["precision_points"]["percent"] == pytest.approx(100 * math.sqrt(best),
                                                                   rel=1e-9)
    # the reference pair (the paper's AL1, AL2 as we read them) is evaluated as given
    reference = next(r for r in result.results if r.method == "reference")
    assert reference.objective == pytest.approx(betas[("d3", "d6")], rel=1e-9)
    # links.csv: force and stroke of each active link, stroke = force / (EA/L)
    links = pd.read_csv(out / "links.csv")
    row = links[links["method"] == "exhaustive"].set_index("link")
    k = model.axial_stiffness[model.rod_indices(res.links)]
    np.testing.assert_allclose(row.loc[list(res.links), "force_N"], res.forces, rtol=1e-7)
    np.testing.assert_allclose(row.loc[list(res.links), "stroke_m"], res.forces / k, rtol=1e-7)
