"""Phase 1 of a campaign: the configurations m in which the placement is judged.

The model's own geometry, node-coordinate files, actuator settings solved by the direct
problem (eqs 40-59), or precision-point targets solved by the inverse problem (eqs 60-79),
in succession, each warm-started from the last; on the reduced model when the study has one,
the full model then placed by rigid transforms (:mod:`vgtcore.reduced`). Checkpointed as
``configurations.npz`` / ``.json``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from vgtcore.model import DIRECTIONS
from vgtcore.position import solve_direct_sequence, solve_inverse_sequence
from vgtcore.reduced import ReducedPair

from placement.campaign.study import Study
from placement.campaign.outputs import plain


@dataclass(frozen=True, eq=False)
class SolvedConfigurations:
    """The solved configurations: ``names`` (M,), full-model ``coords`` (M, n, dim) and a
    ``table`` (one row per configuration: actuator lengths, targets, solver iterations)."""

    names: tuple[str, ...]
    coords: np.ndarray
    table: pd.DataFrame


def solve_configurations(study: Study, ckpt, bar) -> SolvedConfigurations:
    """The configurations of the study: from the checkpoint when it holds them (both files
    intact and of the study's shape), else solved and saved."""
    saved = _saved(study, ckpt)
    if saved is not None:
        return saved
    spec, model = study.configurations, study.model
    length = model.units.length
    solver = study.solver_model
    rows = []
    if spec.kind == "model":
        solved, rows = [model.coords], [{"source": "model"}]
    elif spec.kind == "files":
        solved = list(spec.coordinates)
        rows = [{"source": source} for source in spec.sources]
    elif spec.kind in ("grid", "sequence"):
        seq = solve_direct_sequence(solver, list(spec.settings))
        solved = [s.x for s in seq.steps]
        rows = [{"source": "direct", "iterations": s.nit} for s in seq.steps]
    else:
        seq = solve_inverse_sequence(solver, list(spec.targets))
        solved = [s.x for s in seq.steps]
        rows = [{"source": "inverse", "iterations": s.nit,
                 **{f"target_{n}_{DIRECTIONS[d]}_{length}": x for n, v in target.items()
                    for d, x in enumerate(v)}}
                for s, target in zip(seq.steps, spec.targets)]
    placer = (ReducedPair(model, study.reduced)
              if study.reduced is not None and spec.kind in ("grid", "sequence", "trajectory")
              else None)
    coords = []
    actuators = model.rods_of_kind("actuator")
    with bar(len(solved), "configurations") as progress:
        for k, x in enumerate(solved):
            if placer is not None:
                placed = placer.place(x)
                x = placed.x
                rows[k][f"rigid_fit_residual_{length}"] = placed.max_residual
            conf = model.with_coords(x)
            for i in actuators:
                rows[k][f"length_{model.rod_ids[i]}_{length}"] = float(conf.lengths[i])
            coords.append(conf.coords)
            progress.update()
    names = tuple(f"m{k + 1}" for k in range(len(coords)))
    table = pd.DataFrame([{"configuration": n, **r} for n, r in zip(names, rows)])
    coords = np.stack(coords)
    ckpt.save_npz("configurations", coords=coords)
    ckpt.save_json("configurations", plain(table.to_dict(orient="list")))
    return SolvedConfigurations(names, coords, table)


def _saved(study: Study, ckpt) -> SolvedConfigurations | None:
    """The checkpoint's configurations, or None when it has none (or a damaged file)."""
    M, model = study.configurations.count, study.model
    names = [f"m{k + 1}" for k in range(M)]

    def check(table):
        if not (isinstance(table, dict) and table.get("configuration") == names
                and all(isinstance(v, list) and len(v) == M for v in table.values())):
            return f"it is not the table of the study's {M} configurations"
        return None
    data = ckpt.recall_npz("configurations", {"coords": ("f8", (M, model.n_nodes, model.dim))})
    table = ckpt.recall_json("configurations", check) if data is not None else None
    if table is None:
        return None
    return SolvedConfigurations(tuple(names), data["coords"], pd.DataFrame(table))
