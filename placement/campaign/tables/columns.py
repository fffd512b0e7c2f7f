"""Column names with units, and the names of the measures the plots and pages show.

A quantity with a unit carries it at the end of its column name: ``force_N``, ``stroke_m``,
``x_m``, ``ux_before_m`` — or the model's declared units (``force_kN``, ``stroke_mm``,
:class:`vgtcore.model.Units`). The readers (``vgt report``, the HTML page) find a column by
its base name and read the unit back from it, so the CSV files alone say what their numbers
are.
"""

from __future__ import annotations

import json

from placement.errors import ReportError
from vgtcore.correction.kinds import OBJECTIVE_KINDS


def with_unit(name: str, unit: str) -> str:
    """``name_unit``: the column of quantity ``name`` in ``unit``."""
    return f"{name}_{unit}"


def unit_column(columns, name: str, where: str) -> tuple[str, str]:
    """(column, unit) of quantity ``name`` among ``columns`` (``name_<unit>``, one of them);
    :class:`ReportError` naming ``where`` when there is none."""
    found = [c for c in columns if c.startswith(name + "_") and "_" not in c[len(name) + 1:]]
    if len(found) != 1:
        raise ReportError(f"{where}: expected one column {name}_<unit>, found "
                          f"{len(found) or 'none'}")
    return found[0], found[0][len(name) + 1:]


def beta_label(objective: str) -> str:
    """The axis label of β for an objective kind's name: what its β measures (eqs 27, 30 and
    the component-wise form of eqs 2-17, :attr:`ObjectiveKind.ratio
    <vgtcore.correction.kinds.ObjectiveKind.ratio>`), ``β (energy ratio)``, ``β (ratio of
    squared displacements)``; an unknown name as it is."""
    kind = OBJECTIVE_KINDS.get(objective)
    return f"β ({kind.ratio if kind else objective})"


def links_text(links) -> str:
    """The ``links`` cell of a table: the rod ids as a JSON list, the form summary.json has."""
    return json.dumps(list(links))


def read_links(text: str, where: str) -> list[str]:
    """The rod ids of a ``links`` cell (a JSON list of strings)."""
    try:
        links = json.loads(text)
    except (TypeError, json.JSONDecodeError):
        links = None
    if not isinstance(links, list) or not all(isinstance(x, str) for x in links):
        raise ReportError(f"{where}: links {text!r} is not a JSON list of rod ids")
    return links


def keyed(labels, values) -> dict:
    """Per-scenario values as ``{configuration: {load set: value}}``, in scenario order."""
    out: dict = {}
    for (m, l), value in zip(labels, values):
        out.setdefault(m, {})[l] = float(value)
    return out
