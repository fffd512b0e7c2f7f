"""``vgt place STUDY.toml`` (run a placement campaign) and ``vgt report FOLDER [--view V]``
(redraw the plots and report.html).

``--candidates``, ``--exclude`` and ``--case`` change the study as it is run (its file is not
touched): the changed study is hashed for ``--resume`` and written into ``<out>/inputs/``.
The results are printed whatever ``--quiet`` says (it hides the progress bars only);
``--json`` prints ``summary.json``.
"""

from __future__ import annotations

from placement.campaign.report.truss_views import VIEWS
from placement.parallel import BACKENDS, check_jobs
from vgtcli.console import add_output_flags, emit_json, rod_list
from vgtcli.errors import UsageError
from vgtcore.export import EXPORT_FORMATS


def register(sub) -> None:
    p = sub.add_parser("place", help="run a placement study: configurations, scenarios, "
                       "search, CSV and plots")
    p.add_argument("study", help="study file (.toml), see docs/study-format.md")
    p.add_argument("--resume", action="store_true",
                   help="continue an interrupted run from its checkpoint")
    p.add_argument("--force", action="store_true",
                   help="overwrite an existing output folder")
    p.add_argument("--n-jobs", type=int, metavar="N", help="parallel workers (overrides the study)")
    p.add_argument("--backend", choices=BACKENDS, help="joblib backend (overrides the study)")
    p.add_argument("--scheduler", metavar="ADDR",
                   help="dask.distributed scheduler address (with --backend dask)")
    p.add_argument("--output", metavar="DIR", help="output folder (default: the study's, "
                   "else results/<study name>)")
    p.add_argument("--candidates", help="candidate rod ids, comma separated (overrides the "
                   "study's candidates)")
    p.add_argument("--exclude", help="rod ids removed from the study's candidates, comma "
                   "separated")
    p.add_argument("--case", action="append", metavar="CASE",
                   help="a load set (repeat; overrides the study's loads): a load case name or "
                        "a combination such as \"1.2*dead+1.5*wind\"")
    p.add_argument("--export", metavar="FORMS",
                   help=f"write the best placement of every u as {' and/or '.join(EXPORT_FORMATS)} "
                        f"(comma separated; overrides the study's export key)")
    p.add_argument("--refine", action="store_true",
                   help="refine: look for worse configurations between the samples and "
                        "place again (the study's refine table, or its defaults)")
    add_output_flags(p)
    p.set_defaults(func=run_place)

    p = sub.add_parser("report", help="redraw the plots and report.html of a results folder "
                       "from its CSV files")
    p.add_argument("folder", help="output folder of `vgt place`")
    p.add_argument("--view", choices=("all", *VIEWS), default="all",
                   help="the truss views of truss.png and deformed.png for a 3D truss: "
                        "front (xz), side (yz), top (xy), isometric (iso) or all four")
    add_output_flags(p)
    p.set_defaults(func=run_report)


def _export(text):
    if text is None:
        return None
    forms = [f.strip() for f in text.split(",") if f.strip()]
    bad = [f for f in forms if f not in EXPORT_FORMATS]
    if bad or not forms:
        raise UsageError(f"--export {text!r}: give {' and/or '.join(EXPORT_FORMATS)}, "
                         f"comma separated")
    return tuple(dict.fromkeys(forms))


def _candidates(document: dict, candidates, exclude):
    """The study's ``candidates`` key after ``--candidates`` and ``--exclude``."""
    spec = candidates if candidates is not None else document.get("candidates",
                                                                  {"kinds": ["rod"]})
    if not exclude:
        return spec
    if isinstance(spec, list):
        return [r for r in spec if r not in exclude]
    if spec == "all":
        spec = {"kinds": ["rod", "actuator", "spring"]}
    spec = dict(spec) if isinstance(spec, dict) else spec
    if isinstance(spec, dict):
        spec["exclude"] = list(dict.fromkeys([*spec.get("exclude", []), *exclude]))
    return spec


def study_with_overrides(args):
    """The study of ``args.study``, changed by ``--candidates``, ``--exclude`` and ``--case``."""
    from placement.campaign import load_study, with_keys
    study = load_study(args.study)
    candidates = rod_list(args.candidates, "--candidates")
    exclude = rod_list(args.exclude, "--exclude")
    changes = {}
    if candidates is not None or exclude is not None:
        changes["candidates"] = _candidates(study.document, candidates, exclude)
    if args.case:
        changes["loads"] = list(args.case)
    return with_keys(study, **changes) if changes else study


def run_place(args) -> None:
    from placement.campaign import run_campaign  # imported when used: the other commands start fast
    check_jobs(args.n_jobs, "--n-jobs")
    if args.force and args.resume:
        raise UsageError("--force and --resume exclude each other")
    export = _export(args.export)
    result = run_campaign(study_with_overrides(args), output=args.output, resume=args.resume,
                          force=args.force, quiet=args.quiet, n_jobs=args.n_jobs,
                          backend=args.backend, scheduler=args.scheduler, export=export,
                          refine=args.refine)
    if args.json:
        emit_json({"output": str(result.output), **result.summary})
        return
    print(result.describe())


def run_report(args) -> None:
    from placement.campaign import draw_report
    paths = [str(p) for p in draw_report(args.folder, view=args.view)]
    if args.json:
        emit_json({"folder": str(args.folder), "plots": paths})
        return
    for path in paths:
        print(path)
