"""The placement problem and the methods that search it.

:class:`Problem` (u links among the candidates of a :class:`ScenarioSet`, built by
:func:`build_scenarios`), :func:`search` (one method → one :class:`SearchResult`), the methods
by name in :data:`METHODS`, and the driver protocol they share (:mod:`placement.search.driver`).
"""

from placement.search.driver import Callback, SearchMethod, WorstScenario, run
from placement.search.objective.batched import AGGREGATES, Objective
from placement.search.problem import Problem
from placement.search.registry import METHODS, RANDOM_METHODS, method_options, search
from placement.search.result import SearchResult
from placement.search.scenarios import ScenarioSet, build_scenarios

__all__ = ["AGGREGATES", "Callback", "METHODS", "Objective", "Problem", "RANDOM_METHODS",
           "ScenarioSet", "SearchMethod", "SearchResult", "WorstScenario", "build_scenarios",
           "method_options", "run", "search"]
