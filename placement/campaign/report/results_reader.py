"""Reading the CSV tables of a results folder back (``vgt report``), every cell checked.

The plots are drawn from the CSV files alone, and a file may have been edited or damaged
since ``vgt place`` wrote it. Each table is read with its ids as text; every column the
plots use is checked for its kind — a number (``nan`` or an empty cell allowed where the
table leaves one empty), a number that must be given and finite (coordinates and
displacements), a ``True``/``False`` flag — and the first cell that is not is a
:class:`~placement.errors.ReportError` naming the file, the column and the line:
``runs/fig4/nodes.csv: column 'x', line 4: "abc" is not a number``.
"""

from __future__ import annotations

import fnmatch
from pathlib import Path

import numpy as np
import pandas as pd

from placement.errors import ReportError

#: per table: the columns the plots need, the numeric ones (may be empty), the ones that
#: must be finite numbers, and the True/False flags (a ``*`` entry: every displacement)
SCHEMA = {
    "placements.csv": {
        "need": ("method", "u", "links", "objective", "objective_kind", "aggregate",
                 "evaluations", "worst_configuration", "worst_load_set", "worst_beta",
                 "featured"),
        "numbers": ("objective", "evaluations", "worst_beta"), "finite": ("u",),
        "flags": ("featured",)},
    "scenarios.csv": {
        "need": ("method", "u", "scenario", "configuration", "load_set", "beta"),
        "numbers": ("beta",), "finite": ("u", "scenario"), "flags": ()},
    "history.csv": {
        "need": ("method", "u", "generation", "evaluations", "best", "mean"),
        "numbers": ("generation", "evaluations", "best", "mean", "start"), "finite": ("u",),
        "flags": ()},
    "nodes.csv": {       # coordinates and displacements carry their unit (x_m, ux_before_m)
        "need": ("node", "supported"), "numbers": (),
        "finite": ("x", "y", "z", "x_*", "y_*", "z_*", "u?_before*", "u?_after*"),
        "flags": ("precision",)},
    "rods.csv": {
        "need": ("rod", "node_a", "node_b", "kind", "candidate", "chosen"), "numbers": (),
        "finite": (), "flags": ("candidate", "chosen")},
    "links.csv": {       # forces and strokes carry their unit; bounds only with limits
        "need": ("method", "u", "scenario", "configuration", "load_set", "link"),
        "numbers": ("force_*", "stroke_*", "bound_*", "utilization"), "finite": ("u",),
        "flags": ("saturated",)},
    "sizing.csv": {      # loads and strokes carry their unit; empty without fixed load sets
        "need": ("method", "u", "link", "load_worst_configuration", "load_worst_load_set",
                 "stroke_worst_configuration", "stroke_worst_load_set", "scenarios", "note"),
        "numbers": ("worst_load_*", "worst_tension_*", "worst_compression_*",
                    "worst_stroke_*", "worst_extension_*", "worst_retraction_*"),
        "finite": ("u", "scenarios"), "flags": ()},
}


def _matching(frame: pd.DataFrame, patterns) -> list[str]:
    out = []
    for p in patterns:
        out += [c for c in frame.columns if fnmatch.fnmatchcase(str(c), p) and c not in out]
    return out


def check_table(frame: pd.DataFrame, path: Path, name: str) -> None:
    """Check (and convert in place) the columns of table ``name`` (module docstring)."""
    spec = SCHEMA.get(name)
    if spec is not None:
        _check(frame, path, spec)
    if name == "sizing.csv":
        _check_sizing(frame, path, spec)


def _check_sizing(frame: pd.DataFrame, path: Path, spec: dict) -> None:
    """sizing.csv leaves its numbers empty only on a row over no scenario (every load set
    random); on any other row an empty or non-finite number is an error."""
    over = frame["scenarios"].to_numpy(float) > 0
    for col in _matching(frame, spec["numbers"]):
        bad = over & ~np.isfinite(frame[col].to_numpy(float))
        if bad.any():
            k = int(np.flatnonzero(bad)[0])
            value = frame[col].iloc[k]
            got = "an empty cell" if pd.isna(value) else repr(str(value))
            _fail(path, col, k, f"expected a finite number (the row is over "
                                f"{int(frame['scenarios'].iloc[k])} scenarios), got {got}")


def _check(frame: pd.DataFrame, path: Path, spec: dict) -> None:
    missing = [c for c in spec["need"] if c not in frame.columns]
    if missing:
        raise ReportError(f"{path}: column {missing[0]!r} is missing")
    for col in _matching(frame, spec["numbers"]):
        frame[col] = _numbers(frame[col], path, col, finite=False)
    for col in _matching(frame, spec["finite"]):
        frame[col] = _numbers(frame[col], path, col, finite=True)
    for col in _matching(frame, spec["flags"]):
        frame[col] = _flags(frame[col], path, col)


def _fail(path: Path, col: str, row: int, what: str):
    raise ReportError(f"{path}: column {col!r}, line {row + 2}: {what}")


def _numbers(values: pd.Series, path: Path, col: str, finite: bool) -> pd.Series:
    """The column as floats; a cell that is not a number (or, when ``finite``, is empty or
    not finite) is an error; a column pandas read as integers stays as it is."""
    if values.dtype.kind in "iu":
        return values
    numbers = pd.to_numeric(values, errors="coerce")
    bad = values.notna() & numbers.isna()
    if bad.any():
        k = int(np.flatnonzero(bad.to_numpy())[0])
        _fail(path, col, k, f"{str(values.iloc[k])[:40]!r} is not a number")
    if finite:
        bad = ~np.isfinite(numbers.to_numpy(float))
        if bad.any():
            k = int(np.flatnonzero(bad)[0])
            got = "an empty cell" if pd.isna(values.iloc[k]) else repr(str(values.iloc[k]))
            _fail(path, col, k, f"expected a finite number, got {got}")
    return numbers.astype(float)


def _flags(values: pd.Series, path: Path, col: str) -> pd.Series:
    """The column as booleans; every cell ``True`` or ``False``."""
    if values.dtype == bool:
        return values
    text = values.astype(str)
    bad = ~text.isin(("True", "False"))
    if bad.any():
        k = int(np.flatnonzero(bad.to_numpy())[0])
        _fail(path, col, k, f"expected True or False, got {text.iloc[k][:40]!r}")
    return text == "True"
