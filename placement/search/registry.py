"""The one list of search methods, and :func:`search`, the functional front over them.

``METHODS`` maps each method's name to its class (a
:class:`~placement.search.driver.SearchMethod`); its options are the class's ``Options``
dataclass. :func:`search` checks the keyword options against that schema and drives the
method with :func:`placement.search.driver.run`, the loop that campaigns use too:

* ``"ga"`` — genetic algorithm (pygad), :mod:`placement.search.methods.ga`;
* ``"exhaustive"`` — every C(c, u) set, :mod:`placement.search.methods.exhaustive`;
* ``"bnb"`` — certified branch-and-bound, :mod:`placement.search.methods.bnb`;
* ``"greedy"``, ``"greedy+swap"``, ``"random"`` — baselines,
  :mod:`placement.search.methods.baselines`.
"""

from __future__ import annotations

from contextlib import nullcontext

from placement.errors import PlacementError
from placement.parallel import backend as parallel_backend
from placement.search.driver import Callback, SearchMethod, run
from placement.search.methods.baselines import Greedy, GreedySwap, RandomSearch
from placement.search.methods.bnb import BranchAndBound
from placement.search.methods.exhaustive import Exhaustive
from placement.search.methods.ga import GeneticSearch
from placement.search.options import parse_options
from placement.search.problem import Problem
from placement.search.resources import LIBRARY_HINT, Resources
from placement.search.result import SearchResult

#: every search method by name, in the order the documentation lists them
METHODS: dict[str, type[SearchMethod]] = {
    cls.name: cls for cls in (GeneticSearch, Exhaustive, BranchAndBound, Greedy, GreedySwap,
                              RandomSearch)}
#: the methods whose result depends on a seed
RANDOM_METHODS = tuple(name for name, cls in METHODS.items() if cls.uses_seed)


def method_class(name: str) -> type[SearchMethod]:
    """The class of method ``name`` (a :class:`PlacementError` naming the known ones)."""
    if name not in METHODS:
        raise PlacementError(f"unknown search method {name!r} (use {', '.join(METHODS)})")
    return METHODS[name]


def method_options(name: str, values: dict, prefix: str | None = None,
                   error: type[Exception] = PlacementError):
    """The ``Options`` of method ``name`` from keyword ``values`` (checked)."""
    return parse_options(method_class(name).Options, values, prefix or name, error)


def search(problem: Problem, method: str = "ga", seed=None, n_jobs=None, backend: str | None = None,
           scheduler: str | None = None, callbacks: tuple[Callback, ...] = (),
           progress=None, resources: Resources | None = None,
           resource_hint: str = LIBRARY_HINT,
           **options) -> SearchResult:
    """Run ``method`` on ``problem`` and return its :class:`SearchResult`.

    ``seed`` makes random methods reproducible (int or ``numpy.random.SeedSequence``);
    ``n_jobs`` joblib workers where the method splits work (default: every core);
    ``backend``/``scheduler``: see :func:`placement.parallel.backend` (default: the active
    joblib configuration); ``callbacks``: called after every step
    (:class:`~placement.search.driver.Callback`); ``progress``: a factory of progress bars
    (:func:`~placement.search.driver.run`); ``resources``: the limits of what the run may ask for
    (:mod:`placement.search.resources`, checked before any work; ``resource_hint`` says how a
    caller raises them); ``options``: the method's options (the fields of its ``Options``
    dataclass). Results never depend on ``n_jobs`` or the backend.
    """
    cls = method_class(method)
    opts = method_options(method, options)
    context = parallel_backend(backend, scheduler) if backend or scheduler else nullcontext()
    with context:
        return run(cls, problem, opts, seed=seed, n_jobs=n_jobs, callbacks=tuple(callbacks),
                   progress=progress, resources=resources, resource_hint=resource_hint)
