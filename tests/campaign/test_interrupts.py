"""Ctrl-C and SIGTERM at any moment end with ``vgt: interrupted`` (130 / 143) and
no traceback, leave no worker process behind, and leave the run resumable; a ``kill -9`` of
the parent does not leave idle workers behind either.

The signals go to the whole process group, as a terminal's Ctrl-C does (the workers get it
too), at start-up (while the modules load), while the loky workers start, and while they
work."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import psutil
import pytest

import placement.campaign.runner as runner
from placement.campaign.runner import run_campaign

from repo import FIG7, ROOT

STUDY = f"""
name = "parallel"
model = "{FIG7}"
links = [1, 2]
methods = ["ga", "greedy"]
seed = 3
n_jobs = 2
backend = "loky"
[configurations.trajectory]
node = "P"
points = [[2.75, 2.1], [2.6, 2.25], [2.45, 2.3], [2.3, 2.2]]
[ga]
population = 20
generations = GENERATIONS
stall = 0
starts = 2
checkpoint_every = 5
"""


def write_study(folder: Path, generations: int) -> Path:
    path = folder / f"parallel_{generations}.toml"
    path.write_text(STUDY.replace("GENERATIONS", str(generations)), encoding="utf-8")
    return path


def start(study: Path, out: Path, *flags) -> subprocess.Popen:
    """``vgt place`` in a process group of its own (so that the whole group can be hit)."""
    return subprocess.Popen([sys.executable, "-m", "vgtcli", "place", str(study), "--output",
                             str(out), "--quiet", *flags], stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)


def workers(proc) -> list[psutil.Process]:
    try:
        return psutil.Process(proc.pid).children(recursive=True)
    except psutil.NoSuchProcess:
        return []


def all_gone(processes, timeout=10.0) -> bool:
    _, alive = psutil.wait_procs(processes, timeout=timeout)
    for p in alive:                           # do not leave them behind after a failure
        p.kill()
    return not alive


def wait_for(condition, proc, timeout=60.0):
    deadline = time.monotonic() + timeout
    while not condition():
        assert proc.poll() is None, proc.stderr.read()
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.005)


def ended_interrupted(proc, code: int) -> None:
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == code and err == "vgt: interrupted\n", (proc.returncode, err)


def handles_sigterm(pid: int) -> bool:
    """Whether process ``pid`` catches SIGTERM: vgt's start-up handler is in place (Python
    installs none of its own for SIGTERM)."""
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except FileNotFoundError:
        return False
    caught = next(line for line in status.splitlines() if line.startswith("SigCgt:"))
    return bool(int(caught.split()[1], 16) >> (signal.SIGTERM - 1) & 1)


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
@pytest.mark.parametrize("delay", [0.0, 0.3])
def test_a_signal_during_start_up_is_one_line(tmp_path, sig, code, delay):
    """From the moment vgt's first module runs (before it, in Python's own start-up, the
    signal gets Python's default treatment) while numpy, scipy ... load."""
    study = write_study(tmp_path, 5)
    proc = start(study, tmp_path / "out")
    wait_for(lambda: handles_sigterm(proc.pid), proc, timeout=30)
    time.sleep(delay)
    os.killpg(proc.pid, sig)
    ended_interrupted(proc, code)
    assert not (tmp_path / "out").exists()                # nothing was started


@pytest.mark.slow
@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signal_while_the_workers_start_kills_them_and_the_run_resumes(tmp_path, monkeypatch,
                                                                        sig, code):
    study = write_study(tmp_path, 12)
    ref = tmp_path / "ref"
    monkeypatch.setattr(runner, "draw_report", lambda out: [])      # the tables are compared
    run_campaign(study, output=ref, quiet=True, n_jobs=1)           # the same numbers as 2
    out = tmp_path / "out"
    proc = start(study, out)
    wait_for(lambda: len(workers(proc)) >= 2, proc)       # loky's tracker and first worker
    children = workers(proc)
    os.killpg(proc.pid, sig)                              # as a terminal's Ctrl-C: every process
    ended_interrupted(proc, code)
    assert all_gone(children)
    assert (out / ".checkpoint" / "study.json").is_file() and not (out / ".lock").exists()
    done = subprocess.run([sys.executable, "-m", "vgtcli", "place", str(study), "--output",
                           str(out), "--resume", "--quiet", "--n-jobs", "1"],
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    for name in ("placements.csv", "history.csv", "scenarios.csv"):
        a, b = pd.read_csv(ref / name), pd.read_csv(out / name)
        keep = [c for c in a.columns if c != "seconds"]
        pd.testing.assert_frame_equal(a[keep], b[keep], check_exact=True, obj=name)


def computing(folder: Path) -> tuple[subprocess.Popen, list[psutil.Process]]:
    """A long GA run whose workers compute (its first checkpoint is written), and them."""
    proc = start(write_study(folder, 5000), folder / "out")
    wait_for(lambda: list((folder / "out" / ".checkpoint").glob("ga_u1_s1.npz")), proc)
    children = workers(proc)
    assert len(children) >= 2
    return proc, children


def test_sigterm_while_the_workers_compute_stops_them(tmp_path):
    proc, children = computing(tmp_path)
    os.kill(proc.pid, signal.SIGTERM)                     # the parent only, as `kill PID` does
    ended_interrupted(proc, 143)
    assert all_gone(children)


def test_workers_leave_when_their_parent_is_killed(tmp_path):
    proc, children = computing(tmp_path)
    proc.kill()                                           # kill -9: no cleanup in the parent
    proc.wait()
    assert all_gone(children, timeout=10.0)


@pytest.mark.parametrize("signum, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_an_error_raised_while_an_interrupt_unwinds_is_the_interrupt(monkeypatch, capsys,
                                                                    signum, code):
    """A library's cleanup that fails while the interrupt unwinds it (joblib joining a
    thread it had not started when Ctrl-C came) ends as the interrupt, not as its error;
    an error with no interrupt behind it is not swallowed."""
    import importlib

    from vgtcli.interrupts import Interrupted
    cli = importlib.import_module("vgtcli.main")         # the module (the package exports main)

    def interrupted_cleanup(argv):
        try:
            raise Interrupted(signum)
        finally:
            raise RuntimeError("cannot join thread before it is started")
    monkeypatch.setattr(cli, "_run", interrupted_cleanup)
    assert cli.main(["check", "x.toml"]) == code
    assert capsys.readouterr().err == "vgt: interrupted\n"

    def plain_bug(argv):
        raise RuntimeError("a bug")
    monkeypatch.setattr(cli, "_run", plain_bug)
    with pytest.raises(RuntimeError, match="a bug"):
        cli.main(["check", "x.toml"])


LAUNCH_MASKS = """
import json, signal
from joblib.externals.loky.backend import fork_exec as launcher
from placement import parallel
masks, launch = [], launcher.fork_exec
def recording(cmd, keep_fds, env=None):
    masks.append(sorted(int(s) for s in signal.pthread_sigmask(signal.SIG_BLOCK, [])))
    return launch(cmd, keep_fds, env)
launcher.fork_exec = recording
with parallel.backend("loky"):
    assert parallel.parallel_map(abs, [(-1,), (-2,), (-3,)], n_jobs=2) == [1, 2, 3]
print(json.dumps(masks))
"""


def test_every_worker_is_launched_with_the_signals_blocked():
    """Timing-independent form of the test above: in a fresh interpreter (no resource
    tracker running yet), each loky worker is launched from a thread that holds SIGINT and
    SIGTERM back, so that a Ctrl-C reaching a worker still in Python's own start-up stays
    pending instead of printing "Fatal Python error" (the standard library's resource
    tracker, started by loky with the first worker, used to unblock them just before)."""
    done = subprocess.run([sys.executable, "-c", LAUNCH_MASKS], capture_output=True,
                          text=True, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    masks = json.loads(done.stdout)
    assert len(masks) == 2
    assert all(set(m) >= {signal.SIGINT, signal.SIGTERM} for m in masks), masks
