"""Damaged checkpoints, the output-folder lock and the resume rules.

A damaged piece of a checkpoint that can be computed again is (and the resumed run ends with
the numbers of an uninterrupted one); a damaged ``study.json`` is refused by name. A second
run on a folder in use is refused with the first one's pid and start time; a stale lock is
taken over."""

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import placement.campaign.runner as runner
from placement.campaign.folder.lock import LOCK_NAME, FolderLock
from placement.campaign.folder.outputs import CHECKPOINT_VERSION, Checkpoint
from vgtcli import main

from repo import FIG7

STUDY = f"""
name = "small"
model = "{FIG7}"
links = [1, 2]
methods = ["ga", "greedy", "random", "exhaustive"]
seed = 7
[configurations.trajectory]
node = "P"
points = [[2.75, 2.1], [2.6, 2.25], [2.45, 2.3], [2.3, 2.2]]
[ga]
population = 20
generations = GENERATIONS
stall = 0
starts = 2
checkpoint_every = 2
[random]
samples = 200
"""
TABLES = ("placements.csv", "scenarios.csv", "history.csv", "links.csv", "configurations.csv",
          "nodes.csv", "rods.csv", "sizing.csv")


def write_study(folder: Path, generations=8, name="small.toml") -> Path:
    path = folder / name
    path.write_text(STUDY.replace("GENERATIONS", str(generations)), encoding="utf-8")
    return path


def same_outputs(a: Path, b: Path) -> None:
    """Every table equal value for value, except the timings."""
    for name in TABLES:
        fa, fb = pd.read_csv(a / name), pd.read_csv(b / name)
        keep = [c for c in fa.columns if c != "seconds"]
        pd.testing.assert_frame_equal(fa[keep], fb[keep], check_exact=True, obj=name)


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    """(study, reference outputs, a complete checkpoint: every phase saved, no output)."""
    folder = tmp_path_factory.mktemp("campaign")
    study = write_study(folder)
    original = runner.write_outputs, runner.draw_report
    runner.draw_report = lambda out: []
    try:
        runner.run_campaign(study, output=folder / "ref", quiet=True)

        def interrupted(*args, **kwargs):
            raise KeyboardInterrupt
        runner.write_outputs = interrupted
        with pytest.raises(KeyboardInterrupt):
            runner.run_campaign(study, output=folder / "ckpt", quiet=True)
    finally:
        runner.write_outputs, runner.draw_report = original
    assert (folder / "ckpt" / ".checkpoint" / "study.json").is_file()
    assert not (folder / "ckpt" / "placements.csv").exists()
    return study, folder / "ref", folder / "ckpt"


def copy_of(checkpointed: Path, tmp_path: Path) -> Path:
    out = tmp_path / "out"
    shutil.copytree(checkpointed, out)
    return out


@pytest.fixture(autouse=True)
def no_plots(monkeypatch):
    """The tables are what these tests compare: the plots (drawn from them) are skipped."""
    monkeypatch.setattr(runner, "draw_report", lambda out: [])


def resume(capsys, study, out):
    code = main(["place", str(study), "--output", str(out), "--resume", "--quiet"])
    return code, capsys.readouterr().err


def truncate(path: Path, n: int):
    path.write_bytes(path.read_bytes()[:n])


def flip_a_byte(path: Path):
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0xFF
    path.write_bytes(bytes(data))


def resave(out: Path, name: str, change):
    """``name``.npz written again, correctly, after ``change(arrays)`` (a valid checksum)."""
    ckpt = Checkpoint(out)
    arrays = ckpt.load_npz(name)
    ckpt.save_npz(name, **change(arrays))


def other_version(out: Path, name: str):
    path = out / ".checkpoint" / f"{name}.json"
    record = json.loads(path.read_text())
    record["checkpoint"] = CHECKPOINT_VERSION + 1
    path.write_text(json.dumps(record))


# (file, how it is damaged, what the note says); ``drop``: a finished-run record removed so
# that the damaged state is read
DAMAGE = [
    ("ga_u2_s0.npz", lambda p, o: truncate(p, 100), "not an .npz (zip) file", "run_ga_u2.json"),
    ("ga_u1_s1.npz", lambda p, o: flip_a_byte(p), "", "run_ga_u1.json"),
    ("run_ga_u1.json", lambda p, o: p.write_text("nonsense"), "not readable JSON", None),
    ("run_greedy_u2.json", lambda p, o: p.write_text("[1,2,3]"), "not a vgt checkpoint", None),
    ("run_random_u1.json", lambda p, o: other_version(o, "run_random_u1"), "format version",
     None),
    ("precompute_0000.npz", lambda p, o: p.write_bytes(b""), "not an .npz (zip) file", None),
    ("configurations.npz", lambda p, o: p.write_bytes(np.random.default_rng(0).bytes(3000)),
     "not an .npz (zip) file", None),
    ("configurations.npz", lambda p, o: resave(o, "configurations",
                                               lambda a: {"coords": a["coords"][:, :-1]}),
     "array 'coords' has shape (4, 9, 2), expected (4, 10, 2)", None),
    ("precompute_0000.npz", lambda p, o: resave(o, "precompute_0000",
                                                lambda a: {**a, "g": a["g"].astype(np.float32)}),
     "array 'g' holds float32, expected float64", None),
    ("configurations.json", lambda p, o: truncate(p, 40), "not readable JSON", None),
]


@pytest.mark.parametrize("name, damage, words, drop", DAMAGE)
def test_a_damaged_piece_is_computed_again_and_the_numbers_do_not_change(
        tmp_path, capsys, campaign, name, damage, words, drop):
    study, ref, checkpointed = campaign
    out = copy_of(checkpointed, tmp_path)
    path = out / ".checkpoint" / name
    if drop:
        (out / ".checkpoint" / drop).unlink()
    damage(path, out)
    code, err = resume(capsys, study, out)
    assert code == 0, err
    note = f"vgt: note: {path}: damaged checkpoint file ("
    assert note in err and "computed again" in err and words in err, err
    assert "Traceback" not in err and err.count("\n") == 1
    same_outputs(ref, out)
    assert not (out / ".checkpoint").exists() and not (out / LOCK_NAME).exists()


@pytest.mark.parametrize("content, words", [
    ("{garbage", "not readable JSON"),
    ('{"hashes": {}}', "not a vgt checkpoint file"),
    ("", "not readable JSON"),
])
def test_a_damaged_study_record_is_refused_by_name(tmp_path, capsys, campaign, content, words):
    study, _, checkpointed = campaign
    out = copy_of(checkpointed, tmp_path)
    path = out / ".checkpoint" / "study.json"
    path.write_text(content)
    code, err = resume(capsys, study, out)
    assert code == 2 and err.count("\n") == 1
    assert f"{path}: damaged checkpoint file ({words}" in err
    assert "use --force to start again" in err
    assert main(["place", str(study), "--output", str(out), "--force", "--quiet"]) == 0


def test_resume_refuses_a_missing_folder_and_another_study_file(tmp_path, capsys, campaign):
    study, _, checkpointed = campaign
    missing = tmp_path / "nowhere"
    code, err = resume(capsys, study, missing)
    assert code == 2 and f"{missing}: nothing to resume: no such folder" in err
    assert not missing.exists()
    out = copy_of(checkpointed, tmp_path)
    other = write_study(tmp_path, name="other.toml")              # same content, other file
    code, err = resume(capsys, other, out)
    assert code == 2 and err.count("\n") == 1
    assert "written for study small.toml, not other.toml" in err and "--force" in err


def test_a_folder_in_use_is_refused_with_the_holders_pid_and_start_time(tmp_path, capsys,
                                                                       campaign):
    study, _, checkpointed = campaign
    out = copy_of(checkpointed, tmp_path)
    with FolderLock(out):
        holder = json.loads((out / LOCK_NAME).read_text())
        for flags in (["--resume"], ["--force"], []):
            code = main(["place", str(study), "--output", str(out), "--quiet", *flags])
            err = capsys.readouterr().err
            assert code == 2 and err.count("\n") == 1, err
            assert (f"{out}: in use by another run (pid {os.getpid()} on {holder['host']}, "
                    f"started {holder['started']})") in err
        assert (out / ".checkpoint" / "study.json").is_file()       # nothing was touched
    code, err = resume(capsys, study, out)                          # released: it runs
    assert code == 0 and not (out / LOCK_NAME).exists()


def test_a_stale_lock_is_taken_over_and_said_so(tmp_path, capsys, campaign):
    study, ref, checkpointed = campaign
    out = copy_of(checkpointed, tmp_path)
    dead = {"pid": 2 ** 22 + 17, "host": "elsewhere", "started": "2000-01-01 00:00:00"}
    (out / LOCK_NAME).write_text(json.dumps(dead))               # left by a run killed -9
    code, err = resume(capsys, study, out)
    assert code == 0
    assert (f"vgt: note: {out}: took over the lock of a run that is no longer running "
            f"(pid {dead['pid']} on elsewhere, started 2000-01-01 00:00:00)") in err
    same_outputs(ref, out)
    assert not (out / LOCK_NAME).exists()


def test_two_simultaneous_resumes_of_one_folder_do_not_both_run(tmp_path, capsys):
    study = write_study(tmp_path, generations=3000)
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "vgtcli", "place", str(study), "--output", str(out), "--quiet"]
    first = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60
        while not list((out / ".checkpoint").glob("ga_u1_s*.npz")):
            assert first.poll() is None and time.monotonic() < deadline
            time.sleep(0.01)
        for flags in (["--resume"], ["--force"]):
            code = main(["place", str(study), "--output", str(out), "--quiet", *flags])
            err = capsys.readouterr().err
            assert code == 2 and f"in use by another run (pid {first.pid} on " in err, err
    finally:
        first.kill()
        first.wait()
    # killed -9: the kernel let its lock go, so the next run is not told "in use" but what
    # the folder holds
    code = main(["place", str(study), "--output", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and "holds an unfinished run" in err and "in use" not in err


def test_a_random_load_sets_chunks_are_read_back_not_taken_for_damaged(tmp_path):
    """A random load set adds error columns to g beside its mean: a resumed precompute reads
    such chunks back as they were saved (it once expected one column per load set, called
    every chunk damaged and computed it again)."""
    import warnings

    from placement.campaign.phases.configurations import solve_configurations
    from placement.campaign.phases.precompute import precompute
    from placement.campaign.runner import Progress
    from placement.campaign.study.reader import study_from_dict
    from vgtcore.model import model_to_dict
    from vgtexamples.models import warren

    data = model_to_dict(warren(bays=4))
    (tmp_path / "w.json").write_text(json.dumps(data))
    study = study_from_dict({"model": "w.json", "loads": [
        "F1", {"name": "fab", "kind": "random", "length_sigma": {"default": 1e-4}}]},
        tmp_path / "s.toml")
    ckpt, bar = Checkpoint(tmp_path / "out"), Progress(quiet=True)
    configs = solve_configurations(study, ckpt, bar)
    first = precompute(study, configs, ckpt, 1, bar)
    assert first.g.shape[1] > len(study.loads)            # the error columns are there
    with warnings.catch_warnings():
        warnings.simplefilter("error")                    # a "damaged ... computed again" note
        again = precompute(study, configs, ckpt, 1, bar)
    np.testing.assert_array_equal(again.g, first.g)
    np.testing.assert_array_equal(again.Phi, first.Phi)
