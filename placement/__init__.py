"""placement: where to put the active links of a variable-geometry truss.

Two layers over :mod:`vgtcore` (which never imports this package):

* :mod:`placement.search` — the placement problem over a scenario set, the batched
  worst-case objective and the search methods (GA, exhaustive, branch-and-bound, greedy,
  greedy + swap, random), all driven by one protocol (``placement.search.search`` runs one);
* :mod:`placement.campaign` — study files, the resumable campaign runner, its tables and
  plots.

The names of the Python API of ``docs/api.md`` (``build_study``, ``run_study``, ``sweep``,
...) are exported here, imported when first used: ``import placement.search`` loads neither
the campaign nor matplotlib.
"""

from importlib import import_module

from placement.errors import OutputError, PlacementError, ReportError, StudyError

#: where each exported name is defined (imported on first use, PEP 562)
_LAZY = {
    **dict.fromkeys(("CampaignResult", "Study", "StudyResult", "build_study", "draw_report",
                     "load_study", "plot_sweep", "run_campaign", "run_study", "study_schema",
                     "sweep", "with_keys", "write_study"), "placement.campaign"),
    **dict.fromkeys(("METHODS", "Problem", "ScenarioSet", "SearchResult", "build_scenarios"),
                    "placement.search"),
}

__all__ = ["OutputError", "PlacementError", "ReportError", "StudyError", *sorted(_LAZY)]


def __getattr__(name):
    if name in _LAZY:
        return getattr(import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'placement' has no attribute {name!r}")
