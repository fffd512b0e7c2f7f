"""One driver protocol for every search method, and the one loop that drives any of them.

In the spirit of pymoo's algorithms, a method (a subclass of :class:`SearchMethod`) is built
for one problem and its options and owns no loop of its own::

    state = method.start(seed)         # a fresh run: generation 0, the first block, the root
    state = method.advance(state)      # one step; ``state`` itself is not modified
    state.done                         # nothing is left to do
    state.to_arrays()                  # the state as plain numpy arrays (a checkpoint)
    method.state_from_arrays(arrays)   # ... and back, exactly
    method.finish(runs, seq, started)  # the SearchResult from the final state(s)

:func:`run` is that loop, written once: it starts (or resumes from a checkpoint) every
independent start of the method — several only for the GA's ``starts`` — in parallel when
there are workers for them, advances each to its end, saves its state every ``every`` steps
into a checkpoint when one is given, calls the callbacks after the start and after every
step, and hands the final states to :meth:`SearchMethod.finish`. ``placement.search.search``
and the campaigns both call it; a campaign passes its checkpoint folder, a progress bar and a
callback that records the worst scenario per GA generation.

Seeds: the run's seed becomes ``SeedSequence(seed)`` (copied when it is one already); a method
draws its starts' seeds from it (:meth:`SearchMethod.start_seeds`), so the result depends on
the seed only — never on ``n_jobs``, the backend, the checkpoint interval or where a run was
interrupted.
"""

from __future__ import annotations

import copy
import time
from dataclasses import dataclass
from functools import cached_property
from typing import ClassVar

import numpy as np

from placement import parallel
from placement.errors import PlacementError
from placement.search.problem import Problem
from placement.search.resources import LIBRARY_HINT, Demand, Resources, check_demand
from placement.search.result import HISTORY_COLUMNS, SearchResult, make_result
from placement.search.state import RunState

#: prefix of a callback's arrays in a checkpoint file
_CALLBACK_PREFIX = "callback"


class Callback:
    """Called with ``(method, state)`` after a run starts and after every step.

    A callback that collects data keeps it in plain arrays: :meth:`to_arrays` and
    :meth:`restore` let the runner checkpoint it with the state, and :meth:`columns`, when
    not empty, are extra history columns, one value per step (the GA's history has one row
    per generation, generation 0 included). Each start of a run gets its own copy.
    """

    def __call__(self, method: SearchMethod, state) -> None:
        raise NotImplementedError

    def to_arrays(self) -> dict[str, np.ndarray]:
        return {}

    def restore(self, arrays: dict) -> None:
        """Take back what :meth:`to_arrays` saved."""

    def columns(self) -> dict[str, np.ndarray]:
        return {}


class WorstScenario(Callback):
    """Per step, the worst scenario of the best placement so far and its β (columns
    ``worst_scenario``, a flat scenario index, and ``worst_beta``); not counted as search
    evaluations (:attr:`SearchMethod.report_objective`)."""

    def __init__(self):
        self.rows: list[tuple[int, float]] = []

    def __call__(self, method, state) -> None:
        best = np.asarray(state.best, dtype=np.intp)[None, :]
        ev = method.report_objective.evaluate(best, per_scenario=True)
        k = int(ev.worst[0])
        self.rows.append((k, float(ev.beta[0].ravel()[k])))

    def to_arrays(self):
        return {"worst": np.array(self.rows, dtype=float).reshape(-1, 2)}

    def restore(self, arrays):
        self.rows = [(int(k), float(b)) for k, b in np.asarray(arrays["worst"])]

    def columns(self):
        rows = np.array(self.rows, dtype=float).reshape(-1, 2)
        return {"worst_scenario": rows[:, 0].astype(int), "worst_beta": rows[:, 1]}


@dataclass(frozen=True)
class StartRun:
    """One start driven to its end: the final state and its callbacks."""

    state: object
    callbacks: tuple[Callback, ...]

    def history_columns(self) -> dict[str, np.ndarray]:
        out = {}
        for cb in self.callbacks:
            out.update(cb.columns())
        return out


class SearchMethod:
    """Base of every search method (see the module docstring for the protocol).

    A subclass sets ``name``, ``Options`` (a frozen dataclass of its options with their
    defaults, :mod:`placement.search.options`), ``uses_seed`` and ``step_history`` (True
    when its history has one row per step, so callbacks may add columns), and implements
    :meth:`start`, :meth:`advance`, :meth:`state_from_arrays` and :meth:`finish`.
    ``max_steps``: the most steps a start can take (for progress bars), None if unknown.
    """

    name: ClassVar[str] = ""
    Options: ClassVar[type]
    uses_seed: ClassVar[bool] = False
    step_history: ClassVar[bool] = False
    #: the columns of the history rows of a :class:`RunState`
    history_columns: ClassVar[tuple[str, ...]] = HISTORY_COLUMNS

    def __init__(self, problem: Problem, options=None, n_jobs=None):
        self.problem = problem
        self.options = self.Options() if options is None else options
        self.n_jobs = n_jobs
        self.max_steps: int | None = None
        self.objective = problem.objective()

    @cached_property
    def report_objective(self):
        """An :class:`~placement.search.objective.batched.Objective` of the problem with its
        own counters, for what callbacks evaluate (not the search's evaluations); built once,
        on first use, since building one copies Φ."""
        return self.problem.objective()

    def counted(self, state):
        """``self.objective`` with the evaluation counters of ``state`` (a resumed run
        counts on from where it stopped)."""
        self.objective.evaluations = state.evaluations
        self.objective.scenario_evaluations = state.scenario_evaluations
        return self.objective

    @classmethod
    def demand(cls, options, u: int, n_candidates: int, n_configurations: int,
               n_loads: int) -> Demand:
        """What a run with ``options`` asks for (:mod:`placement.search.resources`), from the
        sizes alone: checked against the limits before the method is built."""
        return Demand()

    def start_seeds(self, seq: np.random.SeedSequence) -> list[np.random.SeedSequence]:
        """The seeds of the independent starts: one start with the run's own seed."""
        return [seq]

    def start(self, seed: np.random.SeedSequence):
        raise NotImplementedError

    def advance(self, state):
        raise NotImplementedError

    def state_from_arrays(self, arrays: dict):
        """The state saved by ``state.to_arrays()`` (a
        :class:`~placement.search.state.RunState` by default)."""
        return RunState.from_arrays(arrays)

    def finish(self, runs: list[StartRun], seq: np.random.SeedSequence,
               started: float) -> SearchResult:
        """The result of a one-start method whose state is a :class:`RunState`: its best
        placement, history and message, with :meth:`result_info` and :meth:`lower_bound`."""
        state = runs[0].state
        return make_result(self.problem, self.name, state.best, self.counted(state), started,
                           state.history_frame(self.history_columns), message=state.message,
                           info=self.result_info(state, seq),
                           lower_bound=self.lower_bound(state))

    def lower_bound(self, state) -> float | None:
        """The method's own lower bound on the optimum once ``state`` is final (its value
        when it proved it); None: the result gets the problem's root bound."""
        return None

    def result_info(self, state, seq: np.random.SeedSequence) -> dict:
        """Method-specific facts for the result's ``info``."""
        return {}


def seed_sequence(seed) -> np.random.SeedSequence:
    """A fresh SeedSequence for ``seed`` (a non-negative int, None, or a SeedSequence,
    copied so that spawning the starts never changes the caller's object); anything else
    is a :class:`PlacementError`."""
    if isinstance(seed, np.random.SeedSequence):
        return np.random.SeedSequence(seed.entropy, spawn_key=seed.spawn_key)
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, (int, np.integer))
                             or seed < 0):
        raise PlacementError(f"seed: expected a non-negative integer, got {seed!r}")
    return np.random.SeedSequence(seed)


def check_resources(method_class: type[SearchMethod], problem: Problem, options,
                    resources: Resources | None = None, hint: str = LIBRARY_HINT) -> None:
    """Refuse a run of ``method_class`` with ``options`` on ``problem`` that asks for more
    than ``resources`` allow (:mod:`placement.search.resources`; default
    :class:`Resources`)."""
    sc = problem.scenarios
    try:
        demand = method_class.demand(options, problem.u, sc.n_candidates, sc.n_configurations,
                                     sc.n_loads)
    except PlacementError as exc:                     # a method's own limit (exhaustive's)
        raise type(exc)(f"{sc.source}: {exc}") from None
    check_demand(method_class.name, demand, sc.n_scenarios, resources or Resources(), hint,
                 sc.source)


def run(method_class: type[SearchMethod], problem: Problem, options=None, seed=None,
        n_jobs=None, checkpoint=None, name: str = "run", every: int = 1,
        callbacks: tuple[Callback, ...] = (), progress=None,
        resources: Resources | None = None,
        resource_hint: str = LIBRARY_HINT) -> SearchResult:
    """Drive ``method_class`` on ``problem`` to its result (see the module docstring).

    ``options``: an instance of ``method_class.Options`` (default: the defaults);
    ``checkpoint``: an object with ``recall_npz(name)`` (the saved arrays, or None when there
    are none or they are damaged) and ``save_npz(name, **arrays)``
    (:class:`placement.campaign.folder.outputs.Checkpoint`), the state of start k kept as
    ``<name>_s<k>``; ``every``: steps between two saves (the last state
    is always saved); ``progress``: a factory ``progress(total, desc)`` of a tqdm-like bar
    (a context manager with ``update(n)``), advanced once per step (with one worker) or
    once per start (with several); ``resources``, ``resource_hint``: see :func:`check_resources`,
    checked first, with the seed and ``n_jobs`` (:func:`placement.parallel.check_jobs`).
    """
    started = time.perf_counter()
    seq = seed_sequence(seed)
    parallel.check_jobs(n_jobs)
    check_resources(method_class, problem, method_class.Options() if options is None else options,
                    resources, resource_hint)
    method = method_class(problem, options, n_jobs)
    if callbacks and not method.step_history:
        raise PlacementError(f"method {method.name!r} keeps no history row per step, so "
                             f"callbacks cannot add history columns to it")
    seeds = method.start_seeds(seq)
    files = [f"{name}_s{k}" for k in range(len(seeds))]
    saved = [None if checkpoint is None else checkpoint.recall_npz(f) for f in files]   # here,
    tasks = [(method_class, problem, method.options, s, checkpoint, f, every,   # not in workers
              tuple(copy.deepcopy(cb) for cb in callbacks), arrays)
             for s, f, arrays in zip(seeds, files, saved)]
    if len(tasks) > 1 and parallel.effective_jobs(n_jobs, len(tasks)) > 1:
        with _bar(progress, len(tasks), f"{method.name} u={problem.u} (starts)") as bar:
            runs = parallel.parallel_map(_run_start, [t + (1,) for t in tasks], n_jobs=n_jobs)
            bar.update(len(tasks))
    else:
        total = None if method.max_steps is None else len(tasks) * method.max_steps
        with _bar(progress, total, f"{method.name} u={problem.u}") as bar:
            runs = [StartRun(drive(method, s, checkpoint, file, every, cbs, bar,
                                   saved=arrays), cbs)
                    for _, _, _, s, _, file, _, cbs, arrays in tasks]
    return method.finish(runs, seq, started)


def _run_start(method_class, problem, options, seed, checkpoint, file: str, every: int,
               callbacks: tuple, saved, n_jobs=1) -> StartRun:
    """One start built in a worker (a joblib task) and driven to its end, from the
    ``saved`` arrays its checkpoint held (recalled and validated in the parent). ``start``
    sets the counters back to what building the method evaluated, so a start counts the
    same whichever instance runs it."""
    method = method_class(problem, options, n_jobs)
    return StartRun(drive(method, seed, checkpoint, file, every, callbacks, saved=saved),
                    callbacks)


def drive(method: SearchMethod, seed=None, checkpoint=None, file: str = "run", every: int = 1,
          callbacks: tuple = (), progress=None, state=None, saved=None):
    """The loop: ``method`` from ``state``, else from the ``saved`` arrays of a state or its
    checkpoint ``file``, else from ``seed``, to its final state.

    A state's ``step`` counts its steps from the start (the GA's generation), so the saves
    fall on the same steps whether or not the run was resumed.
    """
    if state is None and saved is None and checkpoint is not None:
        saved = checkpoint.recall_npz(file)
    if state is not None:
        pass
    elif saved is not None:
        state = method.state_from_arrays(saved)
        for k, cb in enumerate(callbacks):
            prefix = f"{_CALLBACK_PREFIX}{k}_"
            cb.restore({key[len(prefix):]: v for key, v in saved.items()
                        if key.startswith(prefix)})
    else:
        state = method.start(seed_sequence(seed))
        for cb in callbacks:
            cb(method, state)
    _advance_bar(progress, _step_of(state))
    while not state.done:
        state = method.advance(state)
        for cb in callbacks:
            cb(method, state)
        _advance_bar(progress, 1)
        if checkpoint is not None and (_step_of(state) % every == 0 or state.done):
            _save(checkpoint, file, state, callbacks)
    if method.max_steps is not None:
        _advance_bar(progress, method.max_steps - _step_of(state))   # a start that stopped early
    return state


class _NoBar:
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def update(self, n=1):
        pass


def _bar(progress, total, desc: str):
    return _NoBar() if progress is None else progress(total, desc)


def _step_of(state) -> int:
    return int(getattr(state, "step", 0))


def _advance_bar(progress, n: int) -> None:
    if progress is not None and n > 0:
        progress.update(n)


def _save(checkpoint, file: str, state, callbacks) -> None:
    arrays = dict(state.to_arrays())
    for k, cb in enumerate(callbacks):
        arrays.update({f"{_CALLBACK_PREFIX}{k}_{key}": v for key, v in cb.to_arrays().items()})
    checkpoint.save_npz(file, **arrays)
