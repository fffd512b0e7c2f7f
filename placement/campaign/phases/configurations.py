"""Phase 1 of a campaign: the configurations m in which the placement is judged.

The model's own geometry, node-coordinate files, actuator settings solved by the direct
problem (eqs 40-59), or precision-point targets solved by the inverse problem (eqs 60-79),
in succession, each warm-started from the last; on the reduced model when the study has one,
the full model then placed by rigid transforms (:mod:`vgtcore.reduced`). Checkpointed as
``configurations.npz`` / ``.json``.

Every setting (or target) is probed before any placement work: one that the position problem
cannot reach — from the last solved configuration nor from the model's own geometry — or
whose configuration is a mechanism (K singular: a singular position), is *unreachable*.
``unreachable = "error"`` (the default) then stops the study with one line naming every such
setting and why (:class:`~placement.errors.UnreachableError`); ``"skip"`` drops them, keeps
them in the table with ``status`` ``unreachable`` and their ``reason``, and goes on.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from placement.campaign.folder.outputs import plain
from placement.campaign.study.types import Study
from placement.errors import UnreachableError
from vgtcore.errors import SingularStructureError
from vgtcore.model import DIRECTIONS
from vgtcore.position import solve_direct_sequence, solve_inverse_sequence
from vgtcore.position.results import failure_reason
from vgtcore.reduced import ReducedPair
from vgtcore.statics import Statics

#: ``status`` of a configuration in the table
SOLVED, UNREACHABLE = "ok", "unreachable"


@dataclass(frozen=True, eq=False)
class SolvedConfigurations:
    """The solved configurations: ``names`` (M,), full-model ``coords`` (M, n, dim), the
    solver model's ``solver_coords`` (M, n_s, dim; the reduced model's when there is one) and
    a ``table`` (one row per setting: name, status, actuator lengths, targets, solver
    iterations; the unreachable settings too, with an empty name)."""

    names: tuple[str, ...]
    coords: np.ndarray
    table: pd.DataFrame
    solver_coords: np.ndarray

    @property
    def solved(self) -> pd.DataFrame:
        """The rows of the solved configurations (in the order of ``names``)."""
        return self.table[self.table["status"] == SOLVED].reset_index(drop=True)

    @property
    def unreachable(self) -> pd.DataFrame:
        """The rows of the settings that could not be assembled."""
        return self.table[self.table["status"] == UNREACHABLE].reset_index(drop=True)


def solve_configurations(study: Study, ckpt, bar) -> SolvedConfigurations:
    """The configurations of the study: from the checkpoint when it holds them (both files
    intact and of the study's shape), else solved, probed and saved."""
    saved = _saved(study, ckpt)
    if saved is not None:
        return saved
    spec, model = study.configurations, study.model
    if spec.kind == "model":
        solved, rows = [model.coords], [{"source": "model"}]
    elif spec.kind == "files":
        solved = list(spec.coordinates)
        rows = [{"source": source} for source in spec.sources]
    else:
        solved, rows = _solve(study)
    out = _place(study, solved, rows, bar)
    if not out.unreachable.empty and spec.unreachable == "error":
        raise UnreachableError(_refusal(study, out))
    ckpt.save_npz("configurations", coords=out.coords, solver_coords=out.solver_coords)
    ckpt.save_json("configurations", plain(out.table.to_dict(orient="list")))
    return out


def _solve(study: Study) -> tuple[list, list[dict]]:
    """Solver coordinates of the reached settings (None for the others) and a row per setting
    (source, status, reason, iterations, targets, requested lengths)."""
    spec, solver = study.configurations, study.solver_model
    length = study.model.units.length
    if spec.kind == "trajectory":
        seq = solve_inverse_sequence(solver, list(spec.targets), skip_unreachable=True)
        rows = [{"source": "inverse",
                 **{f"target_{n}_{DIRECTIONS[d]}_{length}": x for n, v in target.items()
                    for d, x in enumerate(v)}} for target in spec.targets]
    else:
        seq = solve_direct_sequence(solver, list(spec.settings), skip_unreachable=True)
        rows = [{"source": "direct", **{f"length_{a}_{length}": x for a, x in lengths.items()}}
                for lengths in _requested(solver, spec.settings)]
    solved = [None] * len(rows)
    for j, step in zip(seq.solved, seq.steps):
        solved[j] = step.x
        rows[j]["iterations"] = step.nit
    for j, reason in seq.skipped.items():
        rows[j].update(status=UNREACHABLE, reason=reason)
    return solved, rows


def _requested(model, settings) -> list[dict]:
    """The actuator lengths each setting asks for (actuators not named keep their last)."""
    lengths = {model.rod_ids[i]: float(model.lengths[i]) for i in model.rods_of_kind("actuator")}
    out = []
    for setting in settings:
        lengths = {**lengths, **setting}
        out.append(lengths)
    return out


def _place(study: Study, solved: list, rows: list[dict], bar) -> SolvedConfigurations:
    """The full model at every reached configuration (placed from the reduced one), checked
    for a singular position (K of the full model singular), and the table."""
    model, spec = study.model, study.configurations
    length = model.units.length
    placer = (ReducedPair(model, study.reduced)
              if study.reduced is not None and spec.kind in ("grid", "sequence", "sampling",
                                                             "trajectory")
              else None)
    actuators = model.rods_of_kind("actuator")
    coords, solver_coords = [], []
    with bar(len(rows), "configurations") as progress:
        for row, x in zip(rows, solved):
            progress.update()
            if x is None:
                continue
            full = x
            if placer is not None:
                placed = placer.place(x)
                full = placed.x
                row[f"rigid_fit_residual_{length}"] = placed.max_residual
            conf = model.with_coords(full)
            if spec.kind not in ("model", "files"):
                try:
                    Statics(conf)
                except SingularStructureError as exc:
                    row.update(status=UNREACHABLE,
                               reason=f"singular position: {failure_reason(exc, conf, '')}")
                    continue
            row["status"] = SOLVED
            for i in actuators:
                row[f"length_{model.rod_ids[i]}_{length}"] = float(conf.lengths[i])
            coords.append(conf.coords)
            solver_coords.append(x)
    names, k = [], 0
    for row in rows:
        if row.get("status", SOLVED) == SOLVED:
            k += 1
        names.append(f"m{k}" if row.get("status", SOLVED) == SOLVED else "")
    table = _table(names, rows)
    shape = (0, *model.coords.shape)
    return SolvedConfigurations(tuple(n for n in names if n), np.stack(coords) if coords else
                                np.empty(shape), table,
                                np.stack(solver_coords) if solver_coords
                                else np.empty((0, *study.solver_model.coords.shape)))


def _table(names: list[str], rows: list[dict]) -> pd.DataFrame:
    """configuration, source, status, reason (when a setting was unreachable), iterations,
    targets, rigid-fit residual, lengths."""
    table = pd.DataFrame([{"configuration": n, **r} for n, r in zip(names, rows)])
    table["status"] = table.get("status", SOLVED)
    if "reason" not in table:
        first = ["configuration", "source", "status"]
    else:
        table["reason"] = table["reason"].fillna("")
        first = ["configuration", "source", "status", "reason"]
    lengths = [c for c in table.columns if c.startswith("length_")]
    middle = [c for c in table.columns if c not in first and c not in lengths]
    return typed(table[first + middle + lengths])


#: integer columns of the table (empty where they do not apply)
INTEGER_COLUMNS = ("iterations", "round", "found_for_u")


def typed(table: pd.DataFrame) -> pd.DataFrame:
    """The table with its integer columns as integers (nullable), however it was read."""
    table = table.copy()
    for col in INTEGER_COLUMNS:
        if col in table:
            table[col] = pd.to_numeric(table[col]).astype("Int64")
    return table


def _refusal(study: Study, configs: SolvedConfigurations) -> str:
    """The one line of ``unreachable = "error"``: every unreachable setting and its reason."""
    bad = configs.unreachable
    index = np.flatnonzero(configs.table["status"].to_numpy() == UNREACHABLE)
    spec = study.configurations
    parts = []
    for k, (_, row) in zip(index, bad.iterrows()):
        if spec.kind == "trajectory":
            what = ", ".join(f"{n} = ({', '.join(f'{x:g}' for x in v)})"
                             for n, v in spec.targets[k].items())
        else:
            what = ", ".join(f"{a} = {x:g}" for a, x in spec.settings[k].items())
        parts.append(f"#{k + 1} ({what}): {row['reason'].split(' (')[0]}")
    kind = "targets" if spec.kind == "trajectory" else "settings"
    return (f"{study.path}: configurations: {len(parts)} of {len(configs.table)} {kind} "
            f"cannot be assembled: {'; '.join(parts)} (unreachable = \"skip\" drops them)")


def _saved(study: Study, ckpt) -> SolvedConfigurations | None:
    """The checkpoint's configurations, or None when it has none (or a damaged file): a
    table of one row per setting with its status, and the coordinates of the solved ones."""
    count, model, solver = study.configurations.count, study.model, study.solver_model

    def check(table):
        if not (isinstance(table, dict) and isinstance(table.get("configuration"), list)
                and len(table["configuration"]) == count
                and isinstance(table.get("status"), list)
                and set(table["status"]) <= {SOLVED, UNREACHABLE}
                and all(isinstance(v, list) and len(v) == count for v in table.values())):
            return f"it is not the table of the study's {count} configurations"
        return None
    if not ckpt.has("configurations", "npz"):
        return None
    table = ckpt.recall_json("configurations", check)
    if table is None:
        return None
    table = typed(pd.DataFrame(table))
    names = tuple(table.loc[table["status"] == SOLVED, "configuration"])
    data = ckpt.recall_npz("configurations", {
        "coords": ("f8", (len(names), model.n_nodes, model.dim)),
        "solver_coords": ("f8", (len(names), solver.n_nodes, solver.dim))})
    if data is None:
        return None
    return SolvedConfigurations(names, data["coords"], table, data["solver_coords"])
