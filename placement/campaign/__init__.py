"""Placement campaigns: a study file in, tables, a summary and plots out.

:func:`load_study` reads a study file, :func:`build_study` makes one in code (its model may
be a :class:`vgtcore.model.Model` object), :func:`write_study` writes either back,
:func:`run_campaign` runs it (resumable), :func:`run_study` runs it and returns its tables as
DataFrames (:class:`StudyResult`), :func:`sweep` runs one study per point of a parameter
grid, and :func:`draw_report` redraws the plots of a results folder.
"""

from placement.campaign.report.plots import draw_report
from placement.campaign.runner import CampaignResult, run_campaign
from placement.campaign.study.builder import build_study, with_keys, write_study
from placement.campaign.study.reader import load_study, study_from_dict
from placement.campaign.study.schema import study_schema
from placement.campaign.study.types import Study
from placement.campaign.study_results import StudyResult, run_study
from placement.campaign.sweep import plot_sweep, sweep

__all__ = ["CampaignResult", "Study", "StudyResult", "build_study", "draw_report",
           "load_study", "plot_sweep", "run_campaign", "run_study", "study_from_dict",
           "study_schema", "sweep", "with_keys", "write_study"]
