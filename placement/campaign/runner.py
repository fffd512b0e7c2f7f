"""The placement campaign: a study file in, CSV tables, a summary and plots out.

:func:`run_campaign` runs the phases of a study (:mod:`placement.campaign.study.types`) in order,
each checkpointed in ``<out>/.checkpoint/`` (:mod:`placement.campaign.folder.outputs`) so that
``--resume`` after any interruption ends with the same results, value for value, as an
uninterrupted run:

1. **configurations** (:mod:`placement.campaign.phases.configurations`);
2. **precompute** — the scenario set (:mod:`placement.campaign.phases.precompute`);
3. **search** — every method for every u (:mod:`placement.campaign.phases.searches`);
4. **refinement**, when the study asks for it — configurations between the samples that make
   the best placements worse, added, and the search run again (:mod:`placement.campaign.phases.refine`);
5. **compensation**, when the study asks for it — the best placements' strokes per
   configuration and load set, their interpolant and its error
   (:mod:`placement.campaign.phases.compensation`);
6. **outputs** — tables and ``summary.json`` (:mod:`placement.campaign.tables.write`,
   :mod:`placement.campaign.tables.compensation`) and the plots
   (:mod:`placement.campaign.report.plots`); then the checkpoint is removed.

A study built in code (in memory, :mod:`placement.campaign.study.builder`) is hashed from its
serialized form, and that form is written into ``<out>/inputs/`` so that ``vgt place
<out>/inputs/<name>.toml`` runs it again.

A run that fails before its first checkpoint (the configurations) leaves the output folder as
it found it (:func:`placement.campaign.folder.outputs.output_folder`), and two runs never share
a folder (its lock, :mod:`placement.campaign.folder.lock`).
"""

from __future__ import annotations

import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path

from tqdm import tqdm

from placement import parallel
from placement.campaign.folder.outputs import INPUTS_DIR, copy_inputs, output_folder
from placement.campaign.phases.compensation import compensate
from placement.campaign.phases.configurations import solve_configurations
from placement.campaign.phases.precompute import precompute
from placement.campaign.phases.refine import refine as run_refinement
from placement.campaign.phases.searches import run_searches
from placement.campaign.report.exports import export_best
from placement.campaign.report.plots import draw_report
from placement.campaign.study.builder import input_digests, write_study
from placement.campaign.study.reader import load_study, with_refinement
from placement.campaign.study.types import Study
from placement.campaign.tables.compensation import write_compensation
from placement.campaign.tables.write import write_outputs
from placement.search import ScenarioSet, SearchResult


@dataclass(frozen=True, eq=False)
class CampaignResult:
    """What a campaign produced: the study, its folder, the scenario set and every result."""

    study: Study
    output: Path
    scenarios: ScenarioSet
    results: tuple[SearchResult, ...]
    summary: dict
    seconds: float
    refinement: object = None

    def describe(self) -> str:
        lines = [f"study {self.study.name}: {self.scenarios.describe()}; "
                 f"{self.seconds:.1f} s -> {self.output}"]
        for r in self.results:
            lines.append(f"  {r.method:<12} u = {r.u:<3} objective {r.objective:.6g}  "
                         f"({r.evaluations} evaluations, {r.seconds:.2f} s)  "
                         f"{' '.join(r.links)}")
        for d in self.summary.get("refinement", {}).get("per_u", []):
            check = d["check"]
            verdict = ("no point could be assembled" if check["worst"] is None else
                       f"worst {check['worst']:.6g} of {check['points']} points"
                       + ("" if check["passed"] else " -- WORSE than the refined objective"))
            lines.append(f"  refined u = {d['u']:<3} {d['before']['objective']:.6g} on the samples "
                         f"({' '.join(d['before']['links'])}, worst found "
                         f"{d['sampled_choice_worst']:.6g}) -> {d['after']['objective']:.6g} "
                         f"({' '.join(d['after']['links'])}); {len(d['added'])} configuration(s) "
                         f"added; check: {verdict}")
        comp = self.summary.get("compensation", {})
        for d in comp.get("per_u", []):
            lines.append(f"  compensation u = {d['u']:<3} {comp['interpolant']} interpolant: "
                         + (f"beta excess worst {d['beta_excess_max']:.3g}, mean "
                            f"{d['beta_excess_mean']:.3g} on {d['usable']} of {d['points']} "
                            f"check points" if d["usable"] else
                            "no check point could be assembled"))
        unreachable = self.summary.get("unreachable", [])
        if unreachable:
            lines.append(f"  {len(unreachable)} setting(s) skipped: they cannot be assembled "
                         f"(configurations.csv)")
        if "requirement" in self.summary:
            lines.append(f"  requirement: {self.summary['requirement']['message']}")
        pp = self.summary.get("precision_points")
        if pp:
            lines.append(f"  precision points after correction: {pp['percent']:.2f} % of "
                         f"before ({pp['method']}, u = {pp['u']}, worst scenario)")
        return "\n".join(lines)


def run_campaign(study, output=None, resume: bool = False, force: bool = False,
                 quiet: bool = False, n_jobs=None, backend=None, scheduler=None,
                 plots: bool = True, export=None, refine: bool = False) -> CampaignResult:
    """Run a study (a path or a :class:`~placement.campaign.study.types.Study`) end to end.

    ``output`` overrides the output folder; ``resume`` continues from the checkpoint;
    ``force`` overwrites an existing folder; ``quiet`` hides the progress bars (stderr);
    ``n_jobs`` / ``backend`` / ``scheduler`` override the study's parallel settings;
    ``plots=False`` skips the PNG plots; ``export`` (forms, e.g. ``("vtk",)``) overrides the
    study's ``export`` key (:mod:`placement.campaign.report.exports`); ``refine`` turns refinement on
    (the study's ``refine`` table, or its defaults).
    """
    started = time.perf_counter()
    study = study if isinstance(study, Study) else load_study(study)
    if refine:
        study = with_refinement(study)
    out = study.output_folder(output)
    n_jobs = study.n_jobs if n_jobs is None else parallel.check_jobs(n_jobs)
    backend = backend or study.backend
    hashes = input_digests(study)
    settings = {"refine": asdict(study.refine) if study.refine is not None else None}
    # absolute: workers in another working folder (dask) save GA states into it too
    with output_folder(out.absolute(), hashes, force=force, resume=resume,
                       settings=settings) as (ckpt, resuming):
        bar = Progress(quiet)
        refinement = None
        with parallel.backend(backend, scheduler):
            configs = solve_configurations(study, ckpt, bar)
            scenarios = precompute(study, configs, ckpt, n_jobs, bar)
            results = run_searches(study, scenarios, ckpt, n_jobs, bar)
            if study.refine is not None:
                configs, scenarios, results, refinement = run_refinement(
                    study, configs, scenarios, results, ckpt, n_jobs, bar)
            compensation = (compensate(study, configs, results, ckpt, n_jobs, bar)
                            if study.compensation is not None else None)
        if study.in_memory:      # built in code: its serialized form is what is hashed and kept
            write_study(study, out / INPUTS_DIR / f"{study.name}.toml")
        inputs = ({name: {"sha256": digest} for name, digest in hashes.items()}
                  if study.in_memory else copy_inputs(out, study.path, study.inputs))
        summary = write_outputs(study, out, configs, scenarios, results,
                                seconds=time.perf_counter() - started, resumed=resuming,
                                inputs=inputs, refinement=refinement)
        if compensation is not None:
            summary = write_compensation(compensation, out, summary)
        export_best(study, out, configs, scenarios, results,
                    study.export if export is None else tuple(export))
        if plots:
            draw_report(out)
        ckpt.clear()
    return CampaignResult(study, out, scenarios, tuple(results), summary,
                          time.perf_counter() - started, refinement)


class Progress:
    """tqdm bars on stderr, none when quiet."""

    def __init__(self, quiet: bool):
        self.quiet = quiet

    def __call__(self, total: int, desc: str, leave: bool = True, initial: int = 0):
        return tqdm(total=total, desc=desc, leave=leave, initial=initial, disable=self.quiet,
                    file=sys.stderr, dynamic_ncols=True)
