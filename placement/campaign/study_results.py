"""A campaign's results in Python: :func:`run_study` and :class:`StudyResult`.

:func:`run_study` runs a study — a file, or one built in code with an in-memory model
(:func:`~placement.campaign.study.builder.build_study`) — through the same campaign as
``vgt place`` and hands back its tables as pandas DataFrames, read from the CSV files it wrote
(so the DataFrames are the files, value for value). Without an ``output`` folder the campaign
runs in a temporary folder that is removed afterwards, and draws no plots.
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from placement.campaign.runner import CampaignResult, run_campaign
from placement.search import ScenarioSet

#: the CSV tables of a campaign, by name (``placements`` for ``placements.csv``)
TABLES = ("placements", "scenarios", "history", "links", "configurations", "coordinates",
          "nodes", "rods")
#: the tables a campaign writes only when its study asks (``[compensation]``)
OPTIONAL_TABLES = ("compensation", "compensation_error")


@dataclass(frozen=True, eq=False)
class StudyResult:
    """A finished study: ``tables`` {name: DataFrame} (:data:`TABLES`, and those of
    :data:`OPTIONAL_TABLES` the study wrote), ``summary`` (the
    ``summary.json`` dict), ``scenario_set`` (the :class:`~placement.search.ScenarioSet`),
    ``results`` (every :class:`~placement.search.SearchResult`), ``output`` (the folder, or
    None when the run was kept in memory only)."""

    campaign: CampaignResult
    tables: dict
    output: Path | None

    @property
    def study(self):
        return self.campaign.study

    @property
    def summary(self) -> dict:
        return self.campaign.summary

    @property
    def scenario_set(self) -> ScenarioSet:
        return self.campaign.scenarios

    @property
    def results(self) -> tuple:
        return self.campaign.results

    @property
    def placements(self) -> pd.DataFrame:
        """``placements.csv``: one row per method and u (and the reference)."""
        return self.tables["placements"]

    @property
    def best(self) -> pd.DataFrame:
        """The best placement per u (index ``u``): ``method``, ``objective``, ``links``
        (a tuple of rod ids), ``worst_configuration``, ``worst_load_set``."""
        rows = []
        for entry in self.summary["best"]:
            result = next(r for r in self.results
                          if r.u == entry["u"] and r.method == entry["method"])
            rows.append({"u": entry["u"], "method": entry["method"],
                         "objective": entry["objective"], "links": tuple(entry["links"]),
                         "worst_configuration": result.worst[0],
                         "worst_load_set": result.worst[1]})
        return pd.DataFrame(rows).set_index("u")

    def describe(self) -> str:
        return self.campaign.describe()


def run_study(study, output=None, *, quiet: bool = True, force: bool = False,
              resume: bool = False, n_jobs=None, backend=None, plots=None,
              export=None) -> StudyResult:
    """Run ``study`` (a :class:`~placement.campaign.study.types.Study`, in memory or not, or the
    path of a study file) and return its :class:`StudyResult`.

    ``output``: the folder to write (as ``vgt place --output``); None: a temporary folder,
    removed afterwards. ``plots`` defaults to True with an ``output``, False without.
    ``quiet`` (default True) hides the progress bars; ``force``, ``resume``, ``n_jobs``,
    ``backend`` and ``export`` are those of :func:`~placement.campaign.runner.run_campaign`.
    Errors are the campaign's: one-line :class:`~vgtcore.errors.VGTError` subclasses.
    """
    if output is not None:
        plots = True if plots is None else plots
        campaign = run_campaign(study, output=output, resume=resume, force=force,
                                quiet=quiet, n_jobs=n_jobs, backend=backend, plots=plots,
                                export=export)
        return StudyResult(campaign, _tables(campaign.output), Path(output))
    with tempfile.TemporaryDirectory(prefix="vgt-study-") as folder:
        campaign = run_campaign(study, output=Path(folder) / "run", quiet=quiet,
                                n_jobs=n_jobs, backend=backend, plots=bool(plots),
                                export=export)
        return StudyResult(campaign, _tables(campaign.output), None)


def _tables(folder: Path) -> dict:
    """The CSV tables of a campaign folder as DataFrames."""
    dtypes = {"links": str, "seed": str, "configuration": str, "load_set": str,
              "worst_configuration": str, "worst_load_set": str, "node": str, "rod": str,
              "link": str}
    out = {}
    for name in TABLES:
        frame = pd.read_csv(folder / f"{name}.csv", dtype=dtypes, keep_default_na=False,
                            na_values=[""])
        out[name] = frame
    for name in OPTIONAL_TABLES:
        if (folder / f"{name}.csv").is_file():
            out[name] = pd.read_csv(folder / f"{name}.csv", dtype=dtypes,
                                    keep_default_na=False, na_values=[""])
    return out
