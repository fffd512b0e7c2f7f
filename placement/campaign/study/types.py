"""Study files: what a placement campaign runs (``vgt place STUDY.toml``).

A study is a TOML file (every key, with a complete example, in ``docs/study-format.md``)::

    name = "paper_vgt"                      # default: the file's stem
    model = "models/vgt4.toml"              # relative to the study file
    reduced = "models/vgt4_reduced.toml"    # positions solved on it (optional)
    links = [1, 12]                         # u, or [first, last]
    objective = "energy"                    # energy | component | points
    aggregate = "max"                       # max | mean over the scenarios
    methods = ["ga", "greedy+swap", "random"]
    seed = 2000
    n_jobs = 2
    backend = "loky"                        # loky | threading | dask
    storage = "auto"                        # auto | dense | lazy: how Φ is held
    candidates = { kinds = ["rod"] }        # or a list of rod ids / groups, or "all"
    robust = "none"                         # or "one-failure": worst over one lost link
    refine = { rounds = 3, starts = 4, tol = 1e-4 }   # worst configurations between samples
    compensation = { check = 64 }           # strokes per configuration, their interpolant
    measure = "ratio"                       # ratio | residual (then: require = 1e-4)
    [configurations]                        # one of: files, grid, sequence, trajectory, sampling
    grid = { a1 = { steps = 3 }, a2 = [3.0, 3.4] }
    unreachable = "skip"                    # error | skip: settings that cannot be assembled
    [[loads]]                               # each a load set: a case, scaled or combined
    name = "tip"
    cases = { tip_down = 1.0, tip_side = 0.5 }
    [ga]                                    # settings of each method, by its name
    population = 40
    [limits]                                # actuators: max_force, max_stroke, rods = {..}
    max_force = 5000.0
    [resources]                             # raise a limit checked before any work
    configurations = 200_000                # (placement.search.resources)

This module holds the resolved study (:class:`Study`, :class:`LoadSet`,
:class:`Configurations`, :class:`RefineOptions`, :class:`CompensationOptions`,
:class:`StudyLimits`);
:mod:`placement.campaign.study.reader` reads and validates the file.
"""


from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from placement.campaign.study.designs import ActuatorBox
from placement.errors import StudyError
from placement.search.options import check_options, option
from placement.search.resources import Resources
from vgtcore.correction.limits import LIMIT_KEYS, Limits

#: how a study file raises a resource limit (:mod:`placement.search.resources`)
STUDY_HINT = "resources.{key} in the study file"


@dataclass(frozen=True)
class LoadSet:
    """A load set: a combination ``Σ factor · load case`` of the model's load cases (random
    cases included: :mod:`vgtcore.correction.load_columns`)."""

    name: str
    cases: dict[str, float]

    def vector(self, model) -> np.ndarray:
        """The full force vector (length N) at ``model``'s configuration (self-weight too)."""
        return model.load_combination(self.cases)


@dataclass(frozen=True, eq=False)
class StudyLimits:
    """The force and stroke limits of a study, its ``[limits]`` read once
    (:mod:`placement.campaign.study.limits`): ``max_force`` / ``max_stroke`` for every rod
    (None: the model's own), ``rods`` rod by rod (``{rod id: {key: value}}``), and
    ``resolved``, the :class:`~vgtcore.correction.limits.Limits` of the model's rods that
    they give (the model's own, overridden by these)."""

    max_force: float | None
    max_stroke: float | None
    rods: dict[str, dict[str, float]]
    resolved: Limits

    def record(self) -> dict:
        """The ``[limits]`` table as ``summary.json`` records it: the limits it gives, then
        ``rods``; ``{}`` for a study without one."""
        given = {key: x for key, x in zip(LIMIT_KEYS, (self.max_force, self.max_stroke))
                 if x is not None}
        return {**given, "rods": self.rods} if given or self.rods else {}


@dataclass(frozen=True)
class Configurations:
    """How the configurations m are obtained.

    ``kind``: ``"model"`` (the model's own geometry), ``"files"`` (``files``: node-coordinate
    files, :mod:`placement.campaign.study.coordinates`; ``coordinates``: the (n_nodes, dim) arrays
    they hold, a CSV file possibly several, and ``sources`` where each came from),
    ``"grid"`` / ``"sequence"`` / ``"sampling"`` (``settings``: actuator lengths per
    configuration, solved by the direct problem in this order, each from the last),
    ``"trajectory"`` (``targets``: ``{node: coords}`` per configuration, solved by the
    inverse problem). ``design``: ``"grid"``, ``"sobol"`` or ``"lhs"`` for a sampled box or
    trajectory (:mod:`placement.campaign.study.designs`), with its ``seed``; ``box``: the
    :class:`~placement.campaign.study.designs.ActuatorBox` a grid or a sampling design spans (the
    box that refinement searches); ``unreachable``: ``"error"`` or ``"skip"`` for settings
    or targets that cannot be assembled.
    """

    kind: str
    files: tuple[Path, ...] = ()
    settings: tuple[dict, ...] = ()
    targets: tuple[dict, ...] = ()
    coordinates: tuple[np.ndarray, ...] = ()
    sources: tuple[str, ...] = ()
    design: str | None = None
    seed: int | None = None
    box: ActuatorBox | None = None
    unreachable: str = "error"

    @property
    def count(self) -> int:
        return max(1, len(self.coordinates), len(self.settings), len(self.targets))


@dataclass(frozen=True)
class RefineOptions:
    """``refine = { rounds, starts, tol, check, probe, iterations }``: the search for
    configurations between the samples that make the best placement worse
    (:mod:`placement.campaign.phases.refine`)."""

    rounds: int = option(3, "int", lower=1, doc="most rounds of maximization and re-placement")
    starts: int = option(4, "int", lower=1,
                         doc="local maximizations per u and round, from the worst scenarios")
    tol: float = option(1e-4, "float", lower=0.0,
                        doc="a configuration is added when β there exceeds the objective by more")
    check: int | None = option(None, "int", lower=1, optional=True,
                               doc="points of the final check (rounded up to a power of 2; "
                                   "default: 4 × the sampled settings, at least 64)")
    probe: int | None = option(None, "int", lower=0, optional=True,
                               doc="points of each round's probe sample, whose worst points "
                                   "start maximizations too (as check; 0: none)")
    iterations: int = option(30, "int", lower=1, doc="most L-BFGS-B iterations of a start")

    def __post_init__(self):
        check_options(self, "refine", StudyError)

    def check_points(self, sampled: int) -> int:
        """Points of the final check (a Sobol' sample): the power of 2 at or above ``check``,
        else at or above 4 × ``sampled`` and at least 64."""
        want = self.check if self.check is not None else max(64, 4 * sampled)
        return 1 << (want - 1).bit_length()

    def probe_points(self, sampled: int) -> int:
        """Points of a round's probe sample: as :meth:`check_points` with ``probe``; 0 for
        none."""
        if self.probe == 0:
            return 0
        want = self.probe if self.probe is not None else max(64, 4 * sampled)
        return 1 << (want - 1).bit_length()


#: the interpolants of the strokes over the actuator box (``compensation.interpolant``):
#: ``auto`` picks one (:mod:`placement.campaign.phases.interpolant`)
INTERPOLANTS = ("auto", "linear", "cubic", "thin-plate")


@dataclass(frozen=True)
class CompensationOptions:
    """``[compensation]``: the strokes of the best placement of every u per configuration and
    load set, their interpolant over the actuator box and its error, measured on a fresh
    Sobol' sample (:mod:`placement.campaign.phases.compensation`)."""

    check: int = option(64, "int", lower=1,
                        doc="points of the Sobol' sample where the interpolant's error is "
                            "measured (rounded up to a power of 2)")
    interpolant: str = option("auto", "choice", choices=INTERPOLANTS,
                              doc="linear or cubic on a grid, thin-plate anywhere; auto: cubic "
                                  "on a complete grid of 4 or more levels per actuator, linear "
                                  "on a coarser one, thin-plate otherwise")

    def __post_init__(self):
        check_options(self, "compensation", StudyError)

    def check_points(self) -> int:
        """Points of the check sample: the power of 2 at or above ``check``."""
        return 1 << (self.check - 1).bit_length()


@dataclass(frozen=True, eq=False)
class Study:
    """A validated study with its models loaded (see the module docstring for the keys).

    ``document`` is the study's file form (the parsed keys, ``docs/study-format.md``), from
    which it was resolved; ``inputs`` the files it read (the study file itself, unless the
    study was built in code: ``in_memory``, its models then possibly objects with no file,
    :mod:`placement.campaign.study.builder`). ``storage`` is the form of Φ, ``"dense"`` or
    ``"lazy"``, decided when the study is read from its ``storage`` key and the free memory
    (:func:`~placement.search.scenarios.choose_storage`); ``storage_note`` says why an
    ``"auto"`` set turned lazy (the precompute gives it as a warning), None otherwise.
    """

    name: str
    path: Path
    description: str
    model: object
    reduced: object | None
    links: tuple[int, ...]
    objective: str
    aggregate: str
    methods: tuple[str, ...]
    options: dict[str, dict]
    seed: int
    n_jobs: int
    backend: str
    output: Path | None
    candidates: np.ndarray
    configurations: Configurations
    loads: tuple[LoadSet, ...]
    reference: tuple[str, ...] | None = None
    storage: str = "dense"
    storage_note: str | None = None
    max_per_component: int | dict | None = None
    robust: str = "none"
    monte_carlo: dict = field(default_factory=lambda: {"samples": 2000, "quantile": 0.95})
    resources: Resources = field(default_factory=Resources)
    inputs: tuple[Path, ...] = field(default=())
    export: tuple[str, ...] = ()
    document: dict = field(default_factory=dict, repr=False)
    in_memory: bool = False
    refine: RefineOptions | None = None
    limits: StudyLimits | None = None
    measure: str = "ratio"
    require: float | None = None
    compensation: CompensationOptions | None = None

    @property
    def solver_model(self):
        """The model the position problems are solved on (the reduced one when given)."""
        return self.reduced if self.reduced is not None else self.model

    def output_folder(self, override=None) -> Path:
        """``override``, else the study's ``output``, else ``results/<name>`` (cwd-relative)."""
        if override is not None:
            return Path(override)
        return self.output if self.output is not None else Path("results") / self.name
