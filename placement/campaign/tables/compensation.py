"""The outputs of the compensation phase (:mod:`placement.campaign.phases.compensation`), and
reading them back (``vgt compensate``).

* ``compensation.csv`` — one row per (u, configuration, load set, link) of the best placement
  of every u: ``u``, ``method``, ``configuration``, ``source`` (``direct``: a setting of the
  design; ``refined``: added by a refinement), ``length_<actuator>_<L>`` (the setting of the
  box's actuators), ``load_set``, ``link``, ``stroke_<L>`` (the free elongation e the link
  applies), ``force_<F>`` (f = k e), ``link_load_<F>`` (the total axial load the link's
  actuator carries, :func:`vgtcore.member_checks`) and ``beta`` (of the exact correction),
  in the model's units; the numbers exact (shortest repr), so that the interpolant built from
  the file is the campaign's;
* ``compensation_error.csv`` — one row per u: the interpolant, the check sample's points
  (usable, skipped), the worst exact and interpolated β, the worst and mean excess
  ``β_interpolated − β_exact``, the worst and mean stroke error ``|e_interpolated −
  e_exact|`` (``_<L>``) and the worst relative to the largest exact stroke;
* ``summary.json``'s ``compensation``: the interpolant (the study's choice, the one used, its
  scipy call), the box, the load sets (and those left out, with why), the check sample and
  the errors per u.

A study without ``[compensation]`` writes none of them.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from placement.campaign.folder.outputs import plain, write_csv, write_json
from placement.campaign.phases.compensation import CHECK_STREAM, Compensation, errors
from placement.campaign.phases.interpolant import KINDS, SCIPY, StrokeInterpolant
from placement.campaign.tables.columns import links_text, unit_column, with_unit
from placement.errors import ReportError

#: the files of a compensation
TABLE_FILE, ERROR_FILE = "compensation.csv", "compensation_error.csv"


def compensation_table(comp: Compensation) -> pd.DataFrame:
    """compensation.csv (module docstring): per u, configuration-major, then load set, then
    link."""
    units = comp.study.model.units
    box = comp.study.configurations.box
    M, L = len(comp.names), len(comp.loads)
    frames = []
    for u in sorted(comp.best):
        t = comp.table[u]
        frames.append(pd.DataFrame({
            "u": u, "method": comp.best[u].method,
            "configuration": np.repeat(comp.names, L * u),
            "source": np.repeat(comp.sources, L * u),
            **{with_unit(f"length_{a}", units.length): np.repeat(comp.lengths[:, i], L * u)
               for i, a in enumerate(box.actuators)},
            "load_set": np.tile(np.repeat(comp.loads, u), M),
            "link": np.tile(list(comp.best[u].links), M * L),
            with_unit("stroke", units.length): t["stroke"].ravel(),
            with_unit("force", units.force): t["force"].ravel(),
            with_unit("link_load", units.force): t["link_load"].ravel(),
            "beta": np.repeat(t["beta"].ravel(), u)}))
    return pd.concat(frames, ignore_index=True)


def error_table(comp: Compensation) -> pd.DataFrame:
    """compensation_error.csv (module docstring): one row per u."""
    unit = comp.study.model.units.length
    rows = []
    for u in sorted(comp.best):
        e = errors(comp, u)
        rows.append({"u": u, "method": comp.best[u].method,
                     "links": links_text(comp.best[u].links), "interpolant": comp.interpolant,
                     **{k: e[k] for k in ("points", "usable", "skipped", "beta_exact_max",
                                          "beta_interpolated_max", "beta_excess_max",
                                          "beta_excess_mean")},
                     with_unit("stroke_error_max", unit): e["stroke_error_max"],
                     with_unit("stroke_error_mean", unit): e["stroke_error_mean"],
                     "stroke_error_relative": e["stroke_error_relative"]})
    return pd.DataFrame(rows)


def compensation_summary(comp: Compensation) -> dict:
    """summary.json's ``compensation`` (module docstring)."""
    study = comp.study
    box, spec = study.configurations.box, study.configurations
    unit = study.model.units.length
    per_u = []
    for u in sorted(comp.best):
        e = errors(comp, u)
        for key in ("stroke_error_max", "stroke_error_mean"):
            e[with_unit(key, unit)] = e.pop(key)
        per_u.append({"u": u, "method": comp.best[u].method,
                      "links": list(comp.best[u].links), **e})
    return plain({
        "interpolant": comp.interpolant, "requested": comp.requested,
        "scipy": SCIPY[comp.interpolant],
        "box": {"actuators": list(box.actuators), "lower": box.lower, "upper": box.upper,
                "fixed": box.fixed, "unit": unit},
        "load_sets": list(comp.loads), "left_out": comp.left_out,
        "configurations": len(comp.names),
        "interpolant_configurations": int(len(comp.interpolant_rows())),
        "check": {"points": comp.points, "usable": int(comp.check["usable"].sum()),
                  "skipped": int((~comp.check["usable"]).sum()),
                  "seed": [spec.seed if spec.seed is not None else study.seed, CHECK_STREAM]},
        "per_u": per_u, "seconds": comp.seconds})


def write_compensation(comp: Compensation, out: Path, summary: dict) -> dict:
    """Write compensation.csv and compensation_error.csv, and ``summary.json`` again with its
    ``compensation``; return the summary."""
    out = Path(out)
    write_csv(out / TABLE_FILE, compensation_table(comp))
    write_csv(out / ERROR_FILE, error_table(comp))
    summary["compensation"] = compensation_summary(comp)
    write_json(out / "summary.json", summary)
    return summary


# -- reading back ---------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class FolderCompensation:
    """u's compensation read back from a results folder: the placement (``method``,
    ``links``), the ``loads``, the box (``actuators``, ``lower``, ``upper``, ``fixed``),
    the length ``unit``, the ``kind`` of interpolant and the ``interpolant`` itself (columns
    load set major, then link), built from compensation.csv as the campaign built it."""

    u: int
    method: str
    links: tuple[str, ...]
    loads: tuple[str, ...]
    actuators: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    fixed: dict
    unit: str
    kind: str
    interpolant: StrokeInterpolant

    def strokes(self, lengths) -> np.ndarray:
        """The interpolated strokes (k, L, u) at settings (k, d) of the box's actuators."""
        q = np.atleast_2d(np.asarray(lengths, dtype=float))
        return self.interpolant(q).reshape(len(q), len(self.loads), self.u)


def read_compensation(folder, u: int) -> FolderCompensation:
    """u's compensation of results folder ``folder`` (compensation.csv and summary.json's
    ``compensation``); a :class:`~placement.errors.ReportError` of one line when the folder
    has none, lacks u or holds a damaged file."""
    folder = Path(folder)
    path = folder / TABLE_FILE
    if not folder.is_dir():
        raise ReportError(f"{folder}: no such results folder")
    if not path.is_file():
        raise ReportError(f"{folder}: no {TABLE_FILE}: the study needs a [compensation] "
                          f"table (docs/study-format.md)")
    record = _summary_record(folder)
    try:             # every cell as text, the numbers parsed by float(): exactly the written
        frame = pd.read_csv(path, dtype=str, keep_default_na=False)
    except (UnicodeDecodeError, pd.errors.ParserError, pd.errors.EmptyDataError) as exc:
        raise ReportError(f"{path}: not a readable CSV file ({' '.join(str(exc).split())})") \
            from None
    box = record["box"]
    actuators, unit = tuple(box["actuators"]), box["unit"]
    columns = [f"length_{a}_{unit}" for a in actuators]
    stroke, stroke_unit = unit_column(frame.columns, "stroke", str(path))
    need = ["u", "method", "configuration", "source", "load_set", "link", *columns]
    missing = [c for c in need if c not in frame.columns]
    if missing:
        raise ReportError(f"{path}: column {missing[0]!r} is missing")
    if stroke_unit != unit:
        raise ReportError(f"{path}: strokes in {stroke_unit}, the box in {unit}")
    us = [int(x) for x in dict.fromkeys(frame["u"]) if x.isdigit()]
    rows = frame[frame["u"] == str(u)]
    if rows.empty:
        raise ReportError(f"{path}: no u = {u} (it has u = "
                          f"{', '.join(str(x) for x in sorted(us)) or 'none'})")
    numbers = {c: _numbers(rows, c, path) for c in (stroke, *columns)}
    kind = record["interpolant"]
    configs = list(dict.fromkeys(rows["configuration"]))
    loads = tuple(dict.fromkeys(rows["load_set"]))
    links = tuple(dict.fromkeys(rows["link"]))
    if len(links) != u or len(rows) != len(configs) * len(loads) * u:
        raise ReportError(f"{path}: u = {u} has {len(rows)} rows, not one per configuration, "
                          f"load set and one of its {u} links")
    rows = rows.reset_index(drop=True)
    per = len(loads) * u
    blocks = {c: rows[c].to_numpy(str).reshape(-1, per) for c in ("configuration", "load_set",
                                                                  "link")}
    if not ((blocks["configuration"] == blocks["configuration"][:, :1]).all()
            and (blocks["load_set"] == np.repeat(loads, u)).all()
            and (blocks["link"] == np.tile(links, len(loads))).all()):
        raise ReportError(f"{path}: the rows of u = {u} are not in the order vgt place writes "
                          f"(configuration, then load set, then link)")
    use = (np.ones(len(rows), dtype=bool) if kind not in ("linear", "cubic")
           else (rows["source"] == "direct").to_numpy())
    e = numbers[stroke][use].reshape(-1, per)
    points = np.column_stack([numbers[c][use] for c in columns])[::per]
    lower, upper = np.array(box["lower"], float), np.array(box["upper"], float)
    try:
        interpolant = StrokeInterpolant(kind, lower, upper, points, e)
    except (ValueError, np.linalg.LinAlgError) as exc:
        raise ReportError(f"{path}: cannot build the {kind} interpolant of u = {u}: {exc}") \
            from None
    return FolderCompensation(u, str(rows["method"].iloc[0]), links, loads, actuators, lower,
                              upper, dict(box["fixed"]), unit, kind, interpolant)


def _numbers(rows: pd.DataFrame, column: str, path: Path) -> np.ndarray:
    """The finite numbers of a text column (the first cell that is not one: a ReportError
    naming the file, the column and the line)."""
    out = np.empty(len(rows))
    for k, (line, text) in enumerate(zip(rows.index, rows[column])):
        try:
            out[k] = float(text)
        except ValueError:
            out[k] = np.nan
        if not np.isfinite(out[k]):
            raise ReportError(f"{path}: column {column!r}, line {line + 2}: {text!r} is not a "
                              f"finite number")
    return out


def _summary_record(folder: Path) -> dict:
    """summary.json's ``compensation`` of a results folder (checked for what the reader
    needs)."""
    path = folder / "summary.json"
    try:
        summary = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ReportError(f"{folder}: no summary.json beside {TABLE_FILE}") from None
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise ReportError(f"{path}: not readable JSON ({exc})") from None
    record = summary.get("compensation") if isinstance(summary, dict) else None
    if not isinstance(record, dict):
        raise ReportError(f"{path}: no compensation record: the study needs a "
                          f"[compensation] table (docs/study-format.md)")
    box = record.get("box")
    ok = (record.get("interpolant") in KINDS and isinstance(box, dict)
          and isinstance(box.get("actuators"), list) and isinstance(box.get("unit"), str)
          and isinstance(box.get("fixed"), dict)
          and all(isinstance(box.get(k), list) and len(box[k]) == len(box["actuators"])
                  and all(isinstance(x, (int, float)) for x in box[k])
                  for k in ("lower", "upper")))
    if not ok:
        raise ReportError(f"{path}: compensation: not the record vgt place writes "
                          f"(interpolant, box)")
    return record
