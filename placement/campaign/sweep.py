"""Parameter sweeps: one study per point of a grid of parameters, the best placement per u of
each in one DataFrame (:func:`sweep`), and its plot (:func:`plot_sweep`).

``make`` is any function of the parameters that returns a study — typically one that builds
a model in code (:class:`vgtcore.model.ModelBuilder`) with, say, a rod area taken from its
arguments, and a study on it (:func:`~placement.campaign.study.builder.build_study`) with a
range of u (``links = [1, 4]``). Every point is run by
:func:`~placement.campaign.study_results.run_study`.
"""

from __future__ import annotations

import itertools
from pathlib import Path

import pandas as pd
from matplotlib.figure import Figure

from placement.campaign.study.types import Study
from placement.campaign.study_results import run_study
from placement.errors import StudyError

#: the columns of a sweep's DataFrame after the parameters
SWEEP_COLUMNS = ("u", "method", "objective", "links", "worst_configuration", "worst_load_set")


def sweep(make, grid: dict, output=None, **run) -> pd.DataFrame:
    """Run ``make(**point)`` for every point of the cartesian product of ``grid``
    (``{parameter: [values]}``, in the order given, the last parameter varying fastest).

    Returns one row per point and u: the parameters, then :data:`SWEEP_COLUMNS` (the best
    placement over the study's methods at that u, ``links`` a space-separated string).
    ``output``: a folder holding one campaign folder per point (``point_<k>``); None: nothing
    is kept on disk. ``run``: keyword options of :func:`run_study` (``n_jobs``, ...).
    """
    if not isinstance(grid, dict) or not grid:
        raise StudyError("sweep: grid must be a non-empty {parameter: [values]} mapping")
    names = list(grid)
    for name in names:
        if isinstance(grid[name], (str, bytes)) or not hasattr(grid[name], "__iter__"):
            raise StudyError(f"sweep: grid[{name!r}] must be a list of values")
    rows = []
    for k, values in enumerate(itertools.product(*(list(grid[n]) for n in names))):
        point = dict(zip(names, values))
        study = make(**point)
        if not isinstance(study, Study):
            raise StudyError(f"sweep: make({point}) returned {type(study).__name__}, "
                             f"not a Study")
        folder = None if output is None else Path(output) / f"point_{k}"
        best = run_study(study, output=folder, **run).best
        for u, row in best.iterrows():
            rows.append({**point, "u": int(u), "method": row["method"],
                         "objective": row["objective"], "links": " ".join(row["links"]),
                         "worst_configuration": row["worst_configuration"],
                         "worst_load_set": row["worst_load_set"]})
    return pd.DataFrame(rows, columns=[*names, *SWEEP_COLUMNS])


def plot_sweep(frame: pd.DataFrame, by: str, x: str = "u", y: str = "objective",
               ax=None, logy: bool = False):
    """One line of ``y`` against ``x`` per value of parameter ``by``: the matplotlib Figure
    (drawn into ``ax`` when given; ``fig.savefig("sweep.png")`` writes it)."""
    for column in (by, x, y):
        if column not in frame.columns:
            raise StudyError(f"plot_sweep: no column {column!r} (columns: "
                             f"{', '.join(map(str, frame.columns))})")
    if ax is None:
        fig = Figure(figsize=(6, 4))
        ax = fig.subplots()
    else:
        fig = ax.figure
    for value, part in frame.groupby(by, sort=False):
        part = part.sort_values(x)
        ax.plot(part[x], part[y], marker="o", label=f"{by} = {value:g}"
                if isinstance(value, (int, float)) else f"{by} = {value}")
    ax.set_xlabel(x)
    ax.set_ylabel("worst-case β" if y == "objective" else y)
    if logy:
        ax.set_yscale("log")
    if x == "u":
        ax.xaxis.get_major_locator().set_params(integer=True)
    ax.legend()
    ax.grid(True, alpha=0.3)
    return fig
