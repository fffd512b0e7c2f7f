"""``vgt search``: a quick active-link placement on a model's own geometry.

The model's coordinates are the single configuration and every load case is a scenario;
the chosen method minimizes the worst (or mean) β of eq 27 over them. For many
configurations and reports, use a study (``vgt place``).
"""

from __future__ import annotations

import tomllib

from vgtcore.correction import OBJECTIVES
from vgtcore.model import load_model

from placement.parallel import BACKENDS
from placement.search import AGGREGATES, METHODS, Problem, build_scenarios, method_options, search
from placement.search.limits import LIMIT_KEYS, Limits

from vgtcli.console import emit_json
from vgtcli.errors import UsageError


def register(sub) -> None:
    p = sub.add_parser("search", help="place u active links on the model's geometry "
                       "(every load case a scenario)")
    p.add_argument("model", help="model file (.toml or .json)")
    p.add_argument("-u", type=int, required=True, help="number of active links")
    p.add_argument("--objective", choices=OBJECTIVES, default="energy")
    p.add_argument("--aggregate", choices=AGGREGATES, default="max",
                   help="worst case (max) or mean over the load cases")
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
    p.add_argument("--limit", action="append", metavar="KEY=VALUE", default=[],
                   help="raise (or lower) a limit checked before the search starts: "
                        f"{', '.join(LIMIT_KEYS)} (repeatable), e.g. --limit population=200000")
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


def _limits(items) -> Limits:
    """``KEY=N`` arguments as :class:`~placement.search.limits.Limits` (positive integers)."""
    values = {}
    for item in items:
        key, sep, text = item.partition("=")
        if key not in LIMIT_KEYS:
            raise UsageError(f"--limit {item!r}: expected KEY=N with KEY one of "
                             f"{', '.join(LIMIT_KEYS)}")
        try:
            number = int(float(text)) if text.strip().lower() not in ("nan", "inf") else 0
        except ValueError:
            number = 0
        if number < 1 or not sep:
            raise UsageError(f"--limit {item!r}: expected a positive number")
        values[key] = number
    return Limits(**values)


def run_search(args) -> None:
    if args.seed is not None and args.seed < 0:
        raise UsageError(f"--seed: expected a non-negative integer, got {args.seed}")
    if args.n_jobs is not None and (args.n_jobs == 0 or args.n_jobs < -1):
        raise UsageError(f"--n-jobs: expected a positive integer or -1, got {args.n_jobs}")
    options = _options(args.option)
    method_options(args.method, options, prefix=f"--option {args.method}")   # checked first
    limits = _limits(args.limit)
    model = load_model(args.model)
    scenarios = build_scenarios(model, objective=args.objective,
                                candidates=_candidates(args.candidates), n_jobs=1)
    problem = Problem(scenarios, args.u, args.aggregate)
    r = search(problem, args.method, seed=args.seed, n_jobs=args.n_jobs,
               backend=args.backend, scheduler=args.scheduler, limits=limits,
               limit_hint="--limit {key}=N", **options)
    per_case = {load: value for (_, load), value in r.per_scenario_dict().items()}
    if args.json:
        emit_json({"method": r.method, "u": r.u, "links": list(r.links),
                   "objective": r.objective, "per_scenario": per_case,
                   "evaluations": r.evaluations, "seconds": r.seconds})
        return
    print(f"{model.name}: {args.method} placement of u = {r.u} active links "
          f"({args.objective} objective, {args.aggregate} over {len(per_case)} load cases)")
    print(f"  links      {', '.join(r.links)}")
    print(f"  objective  {r.objective:.6g} (worst: {r.worst[1]})")
    for case, value in per_case.items():
        print(f"  beta {case:<12} {value:.6g}")
    print(f"  {r.evaluations} evaluations in {r.seconds:.3g} s")
