"""``vgt search``: a quick active-link placement on a model's own geometry.

The model's coordinates are the single configuration and every load case is a scenario;
the chosen method minimizes the worst (or mean) β of eq 27 over them — or the absolute
residual (``--measure residual``), with the link forces bounded by the model's limits or
``--max-force`` / ``--max-stroke``. ``--require VALUE`` asks how many links are needed: u =
1, 2, … up to ``-u`` until the best placement keeps the residual within VALUE in every
scenario. For many configurations and reports, use a study (``vgt place``).
"""

from __future__ import annotations

import tomllib

from vgtcore.correction import OBJECTIVES
from vgtcore.limits import Limits
from vgtcore.model import load_model

from placement.parallel import BACKENDS
from placement.search import AGGREGATES, METHODS, Problem, build_scenarios, method_options, search
from placement.search.measures import MEASURES, unit
from placement.search.requirement import meets, smallest_u

from vgtcli.console import add_limit_arguments, emit_json, positive_number
from vgtcli.errors import UsageError


def register(sub) -> None:
    p = sub.add_parser("search", help="place u active links on the model's geometry "
                       "(every load case a scenario)")
    p.add_argument("model", help="model file (.toml or .json)")
    p.add_argument("-u", type=int, required=True, help="number of active links (with "
                   "--require: the most links tried, from 1 up)")
    p.add_argument("--objective", choices=OBJECTIVES, default="energy")
    p.add_argument("--aggregate", choices=AGGREGATES, default="max",
                   help="worst case (max) or mean over the load cases")
    p.add_argument("--measure", choices=MEASURES, default="ratio",
                   help="what is aggregated: beta (ratio) or the residual after correction "
                        "(J; m for the points objective)")
    p.add_argument("--require", type=positive_number, metavar="VALUE",
                   help="the residual every load case must stay within (with --measure "
                        "residual): the fewest links that do it, trying u = 1.. -u")
    add_limit_arguments(p)
    p.add_argument("--method", choices=METHODS, default="ga")
    p.add_argument("--candidates", help="candidate rod ids, comma separated "
                   "(default: every rod of kind 'rod')")
    p.add_argument("--seed", type=int, help="seed of the random methods (ga, random)")
    p.add_argument("--n-jobs", type=int, help="parallel workers (default: every core)")
    p.add_argument("--backend", choices=BACKENDS, help="joblib backend (default: loky)")
    p.add_argument("--scheduler", help="dask.distributed scheduler address (with --backend dask)")
    p.add_argument("--option", action="append", metavar="NAME=VALUE", default=[],
                   help="an option of the method (repeatable), e.g. --option population=80; "
                        "the options of each method are its study-file table (studies/README.md)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run_search)


def _options(items) -> dict:
    """``NAME=VALUE`` arguments as option values: VALUE read as a TOML value (1, 0.5, true,
    "uniform"; a bare word is a string), checked later against the method's options."""
    out = {}
    for item in items:
        name, sep, text = item.partition("=")
        if not sep or not name:
            raise UsageError(f"--option {item!r}: expected NAME=VALUE")
        if name in out:
            raise UsageError(f"--option {name!r} given twice")
        try:
            out[name] = tomllib.loads(f"v = {text}")["v"]
        except tomllib.TOMLDecodeError:
            out[name] = text
    return out


def _candidates(text):
    if text is None:
        return None
    ids = [r.strip() for r in text.split(",")]
    if not all(ids):
        raise UsageError(f"--candidates {text!r}: give rod ids separated by commas")
    return ids


def run_search(args) -> None:
    options = _options(args.option)
    method_options(args.method, options, prefix=f"--option {args.method}")   # checked first
    if args.require is not None and args.measure != "residual":
        raise UsageError("--require: a requirement bounds the residual: give --measure "
                         "residual")
    model = load_model(args.model)
    limits = Limits.of(model, args.max_force, args.max_stroke)
    scenarios = build_scenarios(model, objective=args.objective,
                                candidates=_candidates(args.candidates), n_jobs=1,
                                limits=limits)
    results = []
    for u in (range(1, args.u + 1) if args.require is not None else (args.u,)):
        problem = Problem(scenarios, u, args.aggregate, measure=args.measure)
        results.append(search(problem, args.method, seed=args.seed, n_jobs=args.n_jobs,
                              backend=args.backend, scheduler=args.scheduler, **options))
        if args.require is not None and meets(results[-1], args.require):
            break
    r = results[-1]
    units = unit(args.objective, args.measure)
    required = (None if args.require is None
                else smallest_u(results, args.require, units))
    per_case = {load: value for (_, load), value in r.per_scenario_dict().items()}
    if args.json:
        out = {"method": r.method, "u": r.u, "links": list(r.links),
               "objective": r.objective, "per_scenario": per_case,
               "evaluations": r.evaluations, "seconds": r.seconds}
        if args.measure != "ratio":
            out.update(measure=args.measure, unit=units)
        if scenarios.bounds is not None:
            out["bounds"] = dict(zip(r.links, scenarios.bounds[0, r.positions].tolist()))
        if required is not None:
            out.update(required=required.record(), requirement={
                "value": args.require, "unit": units, "message": required.message})
        emit_json(out)
        return
    what = "beta" if args.measure == "ratio" else f"residual ({units})"
    print(f"{model.name}: {args.method} placement of u = {r.u} active links "
          f"({args.objective} objective, {args.aggregate} {what} over {len(per_case)} load "
          f"cases{', link forces bounded' if scenarios.bounds is not None else ''})")
    print(f"  links      {', '.join(r.links)}")
    print(f"  objective  {r.objective:.6g} (worst: {r.worst[1]})")
    for case, value in per_case.items():
        print(f"  {what.split()[0]} {case:<12} {value:.6g}")
    print(f"  {r.evaluations} evaluations in {r.seconds:.3g} s")
    if required is not None:
        print(f"  requirement {args.require:g} {units}: {required.message}")
