"""The plain state of a search run: what a method keeps between two steps.

Every method but the GA (whose state also holds a population and two generator states,
:class:`~placement.search.methods.ga.GAState`) keeps a :class:`RunState`: the step count, the
best placement so far and its value, the evaluation counters, the history rows, the stop
message and a few method-specific arrays (``data``: the next block of an enumeration, the
node stack of branch-and-bound, a generator state). All of it is plain numpy, so
``to_arrays`` / ``from_arrays`` are an exact round trip and a checkpoint is an ``.npz``
file.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
import pandas as pd


@dataclass(frozen=True, eq=False)
class RunState:
    """``step`` steps done; ``best`` (k,) candidate positions (empty before the first
    one), ``value`` its objective (inf before); ``history`` (n, len(columns)) rows;
    ``message``: why the run stopped ("" while it goes on); ``data``: method arrays."""

    step: int = 0
    best: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.intp))
    value: float = np.inf
    evaluations: int = 0
    scenario_evaluations: int = 0
    history: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))
    message: str = ""
    data: dict = field(default_factory=dict)

    @property
    def done(self) -> bool:
        return bool(self.message)

    def advanced(self, objective, rows=(), **changes) -> RunState:
        """The next state: one more step, the counters of ``objective``, ``rows`` appended
        to the history, and ``changes`` (best, value, message, data ...)."""
        history = self.history
        if len(rows):
            history = np.vstack([history, np.asarray(rows, dtype=float)])
        return replace(self, step=self.step + 1, evaluations=objective.evaluations,
                       scenario_evaluations=objective.scenario_evaluations, history=history,
                       **changes)

    def history_frame(self, columns,
                      integer=("iteration", "evaluations", "bounds", "leaves")) -> pd.DataFrame:
        """The history rows as a DataFrame; the ``integer`` columns (where present) as
        integers."""
        frame = pd.DataFrame(self.history, columns=list(columns))
        return frame.astype({c: np.int64 for c in integer if c in frame.columns})

    def to_arrays(self) -> dict[str, np.ndarray]:
        out = {"step": np.array(self.step), "best": np.asarray(self.best, dtype=np.intp),
               "value": np.array(self.value), "evaluations": np.array(self.evaluations),
               "scenario_evaluations": np.array(self.scenario_evaluations),
               "history": self.history, "message": np.array(self.message)}
        out.update({f"data_{k}": np.asarray(v) for k, v in self.data.items()})
        return out

    @classmethod
    def from_arrays(cls, d) -> RunState:
        return cls(step=int(d["step"]), best=np.array(d["best"], dtype=np.intp),
                   value=float(d["value"]), evaluations=int(d["evaluations"]),
                   scenario_evaluations=int(d["scenario_evaluations"]),
                   history=np.array(d["history"], dtype=float), message=str(d["message"]),
                   data={k[5:]: np.array(v) for k, v in d.items() if k.startswith("data_")})
