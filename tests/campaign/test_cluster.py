"""``vgt place STUDY --backend dask --scheduler ADDR`` end to end, on a real cluster.

A dask scheduler and two one-thread workers run as separate processes on 127.0.0.1
(``python -m distributed.cli.dask_scheduler`` / ``dask_worker``, no dashboard, the address
read from the scheduler file), in a working folder of their own. A small study runs through
them from :func:`vgtcli.main` with a relative output folder; every CSV file and
summary.json must equal those of the local serial run, value for value (timings aside), the
workers must not have written into their own folder, and the scheduler must have run the
campaign's tasks — precompute chunks, GA starts, exhaustive blocks — on both workers. The
processes are killed at teardown whatever happens, and every wait is bounded. Also: n_jobs =
-1 with the dask backend means every worker thread of the cluster.
"""

import json
import os
import re
import signal
import subprocess
import sys
import time
from contextlib import contextmanager
from pathlib import Path

import pytest
from distributed import Client, LocalCluster

from placement import parallel
from vgtcli import main

from repo import MODELS

STARTUP = 30          # seconds for the scheduler and the workers to come up
RUN = 90              # seconds for one campaign run

#: fig7 over its 12-point trajectory (2 precompute chunks of campaign.CHUNK = 8), u = 1..3:
#: the GA with 2 starts per u, exhaustive in blocks of 50 sets (6 blocks at u = 3)
STUDY = f"""
name = "tiny"
model = "{(MODELS / 'fig7.toml').as_posix()}"
links = [1, 3]
objective = "energy"
methods = ["ga", "exhaustive"]
seed = 5
n_jobs = -1
[configurations.trajectory]
node = "P"
file = "{(MODELS / 'fig7_trajectory.csv').as_posix()}"
[ga]
population = 16
generations = 8
stall = 0
starts = 2
checkpoint_every = 2
[exhaustive]
block = 50
"""


@contextmanager
def deadline(seconds: float, what: str):
    """Raise TimeoutError in the main thread if the block takes longer than ``seconds``."""
    def expire(signum, frame):
        raise TimeoutError(f"{what} took more than {seconds} s")
    previous = signal.signal(signal.SIGALRM, expire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def wait_for(predicate, seconds: float, what: str, logs: Path):
    """Poll ``predicate`` until it is true; fail with the process logs after ``seconds``."""
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        if predicate():
            return
        time.sleep(0.05)
    tails = "\n".join(f"--- {p.name}\n{p.read_text(errors='replace')[-1500:]}"
                      for p in sorted(logs.glob("*.log")))
    raise TimeoutError(f"{what}: not within {seconds} s\n{tails}")


@pytest.fixture
def cluster(tmp_path):
    """(scheduler address, the workers' working folder): a scheduler and two workers, each a
    process of its own session, all killed (their process groups) at teardown."""
    logs, workdir = tmp_path / "logs", tmp_path / "workers"
    logs.mkdir()
    workdir.mkdir()
    file = tmp_path / "scheduler.json"
    procs = []

    def start(name, *args):
        with open(logs / f"{name}.log", "wb") as log:
            procs.append(subprocess.Popen([sys.executable, "-m", *args], cwd=workdir,
                                          stdout=log, stderr=subprocess.STDOUT,
                                          stdin=subprocess.DEVNULL, start_new_session=True))

    try:
        start("scheduler", "distributed.cli.dask_scheduler", "--host", "127.0.0.1",
              "--port", "0", "--no-dashboard", "--scheduler-file", str(file),
              "--idle-timeout", "300")
        wait_for(lambda: file.is_file() and "address" in file.read_text(), STARTUP,
                 "scheduler file", logs)
        address = json.loads(file.read_text())["address"]
        for k in range(2):
            start(f"worker{k}", "distributed.cli.dask_worker", "--scheduler-file", str(file),
                  "--host", "127.0.0.1", "--nthreads", "1", "--no-dashboard",
                  "--name", f"w{k}", "--local-directory", str(workdir / f"w{k}"),
                  "--death-timeout", "30")
        with Client(address, timeout=STARTUP) as client:
            client.wait_for_workers(2, timeout=STARTUP)
        yield address, workdir
    finally:
        for p in reversed(procs):                   # workers first, then the scheduler
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGTERM)
        for p in procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait(timeout=10)


def calls(prefixes: dict[str, int], func: str) -> int:
    """Calls of ``func`` that the scheduler saw finish: joblib's dask backend names its tasks
    ``batch_of_<func>_<n>_calls``."""
    pattern = re.compile(rf"batch_of_{re.escape(func)}_(\d+)_calls")
    return sum(int(m.group(1)) * done for name, done in prefixes.items()
               if (m := pattern.fullmatch(name)))


@pytest.mark.slow
def test_place_on_a_dask_cluster_equals_the_local_run(cluster, tmp_path, monkeypatch, same_outputs):
    address, workdir = cluster
    study = tmp_path / "tiny.toml"
    study.write_text(STUDY, encoding="utf-8")
    monkeypatch.chdir(tmp_path)          # relative output folders, unlike the workers' cwd
    with deadline(RUN, "the local run"):
        assert main(["place", str(study), "--n-jobs", "1", "--output", "local", "--quiet"]) == 0
    with deadline(RUN, "the cluster run"):
        assert main(["place", str(study), "--backend", "dask", "--scheduler", address,
                     "--output", "dask", "--quiet"]) == 0
    same_outputs(tmp_path / "local", tmp_path / "dask")
    assert not (tmp_path / "dask" / ".checkpoint").exists()
    assert not list(workdir.glob("dask")), "a worker wrote into its own working folder"

    # (lambdas: pickled by value, the scheduler and the workers cannot import this module)
    with Client(address, timeout=STARTUP) as client:
        done = client.run_on_scheduler(lambda dask_scheduler: {   # tasks finished, by prefix
            name: tp.state_counts.get("memory", 0)
            for name, tp in dask_scheduler.task_prefixes.items()})
        per_worker = client.run(lambda dask_worker: dask_worker.state.executed_count)
    tasks = {"_chunk_forms": 2,          # 12 configurations in chunks of 8
             "_run_start": 2 * 3,        # 2 GA starts at each of u = 1, 2, 3
             "_exhaustive_block": 6}     # C(13, 3) = 286 sets in blocks of 50 (u = 1, 2:
    #                                      one block each, run in this process)
    assert {func: calls(done, func) for func in tasks} == tasks, done
    assert len(per_worker) == 2 and all(n > 0 for n in per_worker.values()), per_worker
    # every joblib batch (one or more calls, joblib's choice) ran on one of the two workers
    assert sum(per_worker.values()) == sum(n for name, n in done.items()
                                           if name.startswith("batch_of_"))


def test_every_core_means_every_worker_thread_of_the_cluster():
    with LocalCluster(n_workers=3, threads_per_worker=1, processes=False,
                      dashboard_address=None) as local:
        with parallel.backend("dask", local.scheduler_address):
            assert parallel.effective_jobs(-1, 100) == 3
            assert parallel.effective_jobs(2, 100) == 2
    assert parallel.effective_jobs(-1, 100) == parallel.joblib.cpu_count()
