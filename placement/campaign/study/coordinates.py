"""Node-coordinate files: configurations given as files, and the ``coordinates.csv`` a
campaign writes, which is one of them.

Two forms are read (:func:`read_configurations`), each checked against the model (every node
given once, ``dim`` finite numbers, no unknown node), faults as one line
``<file>: <where>: <what is wrong>`` (:class:`~placement.errors.StudyError`):

* **TOML or JSON** with a ``[nodes]`` table ``id = [x, y(, z)]``: one configuration, named by
  its ``name`` key or else the file name. Besides ``name``, ``description`` and ``$schema``,
  the keys that ``vgt direct --json`` and ``vgt inverse --json`` print beside their nodes
  (:data:`vgtcore.position.RESULT_KEYS`) are allowed, so those outputs are configurations as
  they are.
* **CSV** with columns ``node``, ``x``, ``y`` (, ``z``) and optionally ``configuration``: one
  configuration per distinct ``configuration`` value, in order of first appearance (one
  configuration without that column). ``coordinates.csv`` of a campaign
  (:func:`coordinates_frame`) is of this form: every configuration the campaign solved.
"""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd

from placement.errors import StudyError
from vgtcore.model import DIRECTIONS
from vgtcore.position import RESULT_KEYS
from vgtcore.validation import Checker, show

#: the keys a TOML / JSON coordinate file may hold
COORDINATE_KEYS = {"$schema", "name", "description", "nodes", *RESULT_KEYS}


def read_configurations(path, model, where: str = "configurations.files",
                        v: Checker | None = None) -> list[tuple[str, np.ndarray]]:
    """``[(name, coords (n_nodes, dim)), ...]`` of a coordinate file (see the module)."""
    path = Path(path)
    v = v or Checker(path, StudyError)
    if path.suffix.lower() == ".csv":
        return _read_csv(v, path, model, where)
    data = read_table(v, path, where)
    inner = Checker(path, StudyError)
    inner.keys(data, COORDINATE_KEYS, "")
    name = inner.string(data.get("name", path.stem), "name")
    return [(name, _node_table(inner, inner.table(data.get("nodes"), "nodes"), model))]


def _node_table(v: Checker, nodes: dict, model) -> np.ndarray:
    """Coordinates of every node of ``model`` from a ``{node: [x, y(, z)]}`` table."""
    missing = [n for n in model.node_ids if n not in nodes]
    if missing:
        v.fail("nodes", f"node {show(missing[0])} of {model.source} is missing")
    extra = [n for n in nodes if n not in model.node_ids]
    if extra:
        v.fail("nodes", f"unknown node {show(extra[0])} (not in {model.source})")
    out = np.empty((model.n_nodes, model.dim))
    for k, n in enumerate(model.node_ids):
        vec = v.list(nodes[n], f"nodes.{n}")
        if len(vec) != model.dim:
            v.fail(f"nodes.{n}", f"expected {model.dim} coordinates, got {len(vec)}")
        out[k] = [v.number(x, f"nodes.{n}[{d}]") for d, x in enumerate(vec)]
    return out


def _read_csv(v: Checker, path: Path, model, where: str) -> list[tuple[str, np.ndarray]]:
    """The configurations of a CSV coordinate file (columns ``[configuration,] node, x, y(, z)``)."""
    axes = list(DIRECTIONS[:model.dim])
    try:
        frame = pd.read_csv(path, dtype={"node": str, "configuration": str})
    except (OSError, UnicodeDecodeError, pd.errors.ParserError,
            pd.errors.EmptyDataError) as exc:
        v.fail(where, f"cannot read {path} as CSV ({exc})")
    inner = Checker(path, StudyError)
    missing = [c for c in ["node", *axes] if c not in frame.columns]
    if missing:
        inner.fail("", f"column {show(missing[0])} is missing (need node, "
                       f"{', '.join(axes)} and optionally configuration)")
    if frame.empty:
        inner.fail("", "holds no rows")
    groups = frame.groupby("configuration", sort=False) if "configuration" in frame.columns \
        else [(path.stem, frame)]
    out = []
    for name, rows in groups:
        label = f"configuration {name}"
        if rows["node"].duplicated().any():
            node = rows["node"][rows["node"].duplicated()].iloc[0]
            inner.fail(label, f"node {show(node)} is given twice")
        values = rows[axes].apply(pd.to_numeric, errors="coerce").to_numpy(float)
        if not np.isfinite(values).all():
            row = int(np.flatnonzero(~np.isfinite(values).all(axis=1))[0])
            inner.fail(label, f"node {show(rows['node'].iloc[row])}: coordinates must be "
                              f"finite numbers")
        table = {n: list(x) for n, x in zip(rows["node"], values.tolist())}
        out.append((str(name), _node_table(Checker(f"{path}: {label}", StudyError), table,
                                           model)))
    return out


def coordinates_frame(model, names, coords: np.ndarray) -> pd.DataFrame:
    """``coordinates.csv``: one row per configuration and node, columns ``configuration,
    node, x, y(, z)`` (m); :func:`read_configurations` reads it back."""
    M = len(names)
    coords = np.asarray(coords, dtype=float).reshape(M * model.n_nodes, model.dim)
    return pd.DataFrame({"configuration": np.repeat(list(names), model.n_nodes),
                         "node": np.tile(model.node_ids, M),
                         **{a: coords[:, d] for d, a in enumerate(DIRECTIONS[:model.dim])}})


def read_table(v: Checker, path: Path, where: str) -> dict:
    """The table of keys of a TOML or JSON file (by suffix), faults reported at ``where``."""
    try:
        text = path.read_text(encoding="utf-8")
        data = json.loads(text) if path.suffix.lower() == ".json" else tomllib.loads(text)
    except (OSError, UnicodeDecodeError) as exc:
        v.fail(where, f"cannot read {path} ({getattr(exc, 'strerror', None) or exc})")
    except (tomllib.TOMLDecodeError, json.JSONDecodeError) as exc:
        v.fail(where, f"{path} is not valid {path.suffix.lstrip('.').upper()}: {exc}")
    except RecursionError:
        v.fail(where, f"{path} holds values nested too deeply to read")
    if not isinstance(data, dict):
        v.fail(where, f"{path} must hold a table of keys")
    return data
