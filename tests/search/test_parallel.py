"""Results never depend on n_jobs or on the joblib backend (loky, threading, dask)."""


import numpy as np
import pytest

from placement import parallel
from placement.campaign.runner import run_campaign
from placement.campaign.study.reader import load_study
from placement.errors import PlacementError, StudyError
from placement.search import Problem, search
from placement.search.scenarios import build_scenarios
from vgtcli import main
from vgtexamples.models import warren

from repo import MODELS


def configurations(model, n=4, seed=0):
    rng = np.random.default_rng(seed)
    return [model.coords + 0.005 * rng.uniform(-1, 1, model.coords.shape) for _ in range(n)]


@pytest.fixture(scope="module")
def model():
    return warren(bays=4)


def run_all(model, n_jobs, backend=None, scheduler=None):
    """Precompute and three parallel methods under one setting; a tuple to compare."""
    with parallel.backend(backend, scheduler) if backend else parallel.backend("loky"):
        sc = build_scenarios(model, configurations(model), n_jobs=n_jobs)
    problem = Problem(sc, 3)
    kw = dict(n_jobs=n_jobs, backend=backend, scheduler=scheduler)
    ex = search(problem, "exhaustive", block=100, **kw)
    ga = search(problem, "ga", seed=11, starts=3, population=16, generations=10, **kw)
    return sc, ex, ga


def same(a, b):
    sa, ea, ga = a
    sb, eb, gb = b
    assert np.array_equal(sa.Phi, sb.Phi) and np.array_equal(sa.g, sb.g)
    assert np.array_equal(sa.twoV, sb.twoV)
    for x, y in ((ea, eb), (ga, gb)):
        assert x.links == y.links and x.objective == y.objective
        assert x.evaluations == y.evaluations
        assert x.history.equals(y.history)
    assert ga.info["best_per_start"] == gb.info["best_per_start"]


def test_n_jobs_and_threading_do_not_change_results(model):
    serial = run_all(model, 1)
    assert serial[1].info["blocks"] > 2 and serial[2].info["starts"] == 3
    same(serial, run_all(model, 2))
    same(serial, run_all(model, 2, backend="threading"))


def test_dask_cluster_gives_the_serial_result(model):
    distributed = pytest.importorskip("dask.distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        before = cluster.scheduler.transition_counter
        result = run_all(model, 2, backend="dask", scheduler=cluster.scheduler_address)
        assert cluster.scheduler.transition_counter > before + 20     # tasks ran on the cluster
    same(run_all(model, 1), result)


def test_effective_jobs_and_backend_errors():
    assert parallel.effective_jobs(None, 1) == 1
    assert parallel.effective_jobs(-1, 100) == parallel.joblib.cpu_count()
    assert parallel.effective_jobs(8, 3) == 3
    with pytest.raises(PlacementError, match="n_jobs"):
        parallel.effective_jobs(0, 5)
    with pytest.raises(PlacementError, match="unknown parallel backend"):
        with parallel.backend("mpi"):
            pass
    with pytest.raises(PlacementError, match="needs the dask backend"):
        with parallel.backend("loky", "tcp://127.0.0.1:8786"):
            pass
    assert parallel.parallel_map(divmod, [(7, 2), (9, 4)], n_jobs=1) == [(3, 1), (2, 1)]


def test_one_n_jobs_rule_at_every_entry_point(model, tmp_path, capsys):
    """joblib's rule everywhere: k workers, -1 every core, -k every core but k-1; 0 (or no
    integer) is refused in one line, before any work: a study file, --n-jobs, the library."""
    assert parallel.effective_jobs(-2, 100) == max(parallel.joblib.cpu_count() - 1, 1)
    study = tmp_path / "s.toml"
    for n_jobs in (-2, 0):
        study.write_text(f'model = "{(MODELS / "warren8.toml").as_posix()}"\n'
                         f'methods = ["greedy"]\nn_jobs = {n_jobs}\n', encoding="utf-8")
        if n_jobs:
            assert load_study(study).n_jobs == -2
            continue
        with pytest.raises(StudyError, match=r"s\.toml: n_jobs: expected a nonzero integer "
                                             r".*got 0$"):
            load_study(study)
    argv = ["search", str(MODELS / "warren8.toml"), "-u", "1", "--method", "greedy", "--quiet"]
    assert main([*argv, "--n-jobs", "-2"]) == 0
    capsys.readouterr()
    assert main([*argv, "--n-jobs", "0"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--n-jobs: expected a nonzero integer" in err
    problem = Problem(build_scenarios(model, n_jobs=1), 1)
    assert search(problem, "greedy", n_jobs=-2).links == search(problem, "greedy", n_jobs=1).links
    for bad in (0, 1.5, True):
        with pytest.raises(PlacementError, match="n_jobs: expected a nonzero integer"):
            search(problem, "greedy", n_jobs=bad)
    study.write_text(f'model = "{(MODELS / "warren8.toml").as_posix()}"\n'
                     f'methods = ["greedy"]\n', encoding="utf-8")
    with pytest.raises(PlacementError, match="n_jobs: expected a nonzero integer"):
        run_campaign(load_study(study), tmp_path / "out", quiet=True, n_jobs=0)
    assert not (tmp_path / "out").exists()                                  # before any work


def test_vgt_precompute_is_bit_identical_for_one_and_two_jobs():
    """93×92×93 products: with multi-threaded BLAS in one run and single-threaded workers in the
    other, 4 % of Φ differed in the last bits before BLAS was pinned to one thread."""
    from vgtexamples.models import vgt4_configurations

    full, configs = vgt4_configurations()
    one = build_scenarios(full, configs, n_jobs=1)
    two = build_scenarios(full, configs, n_jobs=2)
    for key in ("Phi", "g", "twoV"):
        np.testing.assert_array_equal(getattr(one, key), getattr(two, key))


def test_stop_workers_closes_an_unfinished_result_iterator_without_joblib_s_warning():
    """An interrupt leaves the consumer of :func:`parallel.parallel_imap` behind; stopping
    the workers closes the iterator at once (not at some later garbage collection) and
    without joblib's advice about tasks cancelled, which would follow ``vgt: interrupted``."""
    import time
    import warnings
    with parallel.backend("loky"), warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        results = parallel.parallel_imap(time.sleep, [(0.0,)] + [(0.5,)] * 4, n_jobs=2)
        assert next(results) is None
        parallel.stop_workers()
        assert list(results) == []
    assert [str(w.message) for w in caught] == []


def test_an_interrupt_before_the_iterator_is_handed_out_is_closed_quietly(monkeypatch):
    """A Ctrl-C held back while the workers start is delivered as :func:`parallel_imap`
    leaves its blocked section, before the caller has the iterator: stopping the workers
    still closes joblib's generator, with no warning then or when the interrupt is freed."""
    import time
    import warnings

    def interrupted(outputs):
        raise KeyboardInterrupt
    monkeypatch.setattr(parallel, "_consumed", interrupted)
    with parallel.backend("loky"), warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            parallel.parallel_imap(time.sleep, [(0.5,)] * 4, n_jobs=2)
        except KeyboardInterrupt:
            parallel.stop_workers()
    assert [str(w.message) for w in caught] == [] and not parallel._unfinished


def test_while_the_workers_stop_only_the_pool_s_own_threads_fail_quietly(monkeypatch):
    """loky's manager thread can fail while the pool is killed under it; that is not printed
    (it followed ``vgt: interrupted``), an exception of any other thread still is."""
    import threading
    printed = []

    def hook(args):
        printed.append(args.thread.name)
    monkeypatch.setattr(threading, "excepthook", hook)

    def fail():
        raise KeyError(1)
    with parallel._pool_threads_quiet():
        for name in ("ExecutorManagerThread", "QueueFeederThread", "mine"):
            thread = threading.Thread(target=fail, name=name)
            thread.start()
            thread.join()
    assert printed == ["mine"] and threading.excepthook is hook     # and put back after


def test_one_blas_thread_limits_blas_inside_the_block_and_restores_it_after():
    """The cached controller limits every loaded BLAS to one thread, and puts back what it
    found (the precompute, the lazy blocks and the workspace run their products in it)."""
    from threadpoolctl import threadpool_info, threadpool_limits

    def blas_threads():
        return [i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"]

    with threadpool_limits(limits=2, user_api="blas"):
        before = blas_threads()
        with parallel.one_blas_thread():
            assert blas_threads() and set(blas_threads()) == {1}
        assert blas_threads() == before
