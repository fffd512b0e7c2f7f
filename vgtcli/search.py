"""``vgt search``: a quick active-link placement on a model, without a study file.

The configurations are the model's own geometry, or node-coordinate files
(``--configurations``: the files a study's ``configurations.files`` takes — TOML/JSON with a
``[nodes]`` table, the ``--json`` output of ``vgt direct`` / ``vgt inverse``, a campaign's
``coordinates.csv``); the load sets are every load case, or the ``--case`` values (names or
combinations such as ``"1.2*dead+1.5*wind"``). Every configuration × load set is a scenario,
and the chosen method minimizes the worst (or mean) β of eq 27 over them — or the absolute
residual (``--measure residual``), with the link forces bounded by the model's limits or
``--max-force`` / ``--max-stroke``. ``--require VALUE`` asks how many links are needed: u =
1, 2, … up to ``-u`` until the best placement keeps the residual within VALUE in every
scenario. With limits a random load case has no closed-form β: every value is a seeded
Monte Carlo estimate (``--samples`` realizations of each random set, ``--mc-seed``), reported
with its standard error. For plots, tables and resumable runs, use a study (``vgt place``).
"""

from __future__ import annotations

import sys
import tomllib

from tqdm import tqdm

from placement.parallel import BACKENDS, check_jobs
from placement.search import AGGREGATES, METHODS, Problem, build_scenarios, method_options, search
from placement.search.objective.failures import ROBUSTNESS
from placement.search.objective.measures import MEASURES, unit
from placement.search.realizations import SAMPLES, MonteCarlo
from placement.search.requirement import meets, smallest_u
from placement.search.resources import RESOURCE_KEYS, Resources
from vgtcli.console import (
    add_limit_arguments,
    add_output_flags,
    emit_json,
    positive_number,
    rod_list,
)
from vgtcli.errors import UsageError
from vgtcore.correction.kinds import OBJECTIVE_KINDS
from vgtcore.correction.limits import Limits
from vgtcore.model import load_model, parse_combination


def register(sub) -> None:
    p = sub.add_parser("search", help="place u active links (every configuration × load set "
                       "a scenario)")
    p.add_argument("model", help="model file (.toml or .json)")
    p.add_argument("-u", type=int, required=True, help="number of active links (with "
                   "--require: the most links tried, from 1 up)")
    p.add_argument("--objective", choices=OBJECTIVE_KINDS, default="energy")
    p.add_argument("--aggregate", choices=AGGREGATES, default="max",
                   help="worst case (max) or mean over the scenarios")
    p.add_argument("--measure", choices=MEASURES, default="ratio",
                   help="what is aggregated: beta (ratio) or the residual after correction "
                        "(J; m for the points objective)")
    p.add_argument("--require", type=positive_number, metavar="VALUE",
                   help="the residual every scenario must stay within (with --measure "
                        "residual): the fewest links that do it, trying u = 1.. -u")
    add_limit_arguments(p)
    p.add_argument("--samples", type=int, default=SAMPLES,
                   help="with limits and a random load case: the Monte Carlo realizations "
                        "of each random set's estimate")
    p.add_argument("--mc-seed", type=int, default=0,
                   help="with limits and a random load case: the seed of those realizations")
    p.add_argument("--method", choices=METHODS, default="ga")
    p.add_argument("--robust", choices=ROBUSTNESS, default="none",
                   help="one-failure: a placement is worth the worst over the loss of any one "
                        "of its links")
    p.add_argument("--candidates", help="candidate rod ids or groups, comma separated "
                   "(default: every rod of kind 'rod')")
    p.add_argument("--exclude", help="rod ids removed from the candidates, comma separated")
    p.add_argument("--case", action="append", metavar="CASE",
                   help="a load set (repeat): a load case name or a combination such as "
                        "\"1.2*dead+1.5*wind\" (default: every load case)")
    p.add_argument("--configurations", nargs="+", metavar="FILE",
                   help="node-coordinate files (TOML/JSON [nodes], vgt direct --json output, "
                        "coordinates.csv); default: the model's own geometry")
    p.add_argument("--seed", type=int, help="seed of the random methods (ga, random)")
    p.add_argument("--n-jobs", type=int, help="parallel workers (default: every core)")
    p.add_argument("--backend", choices=BACKENDS, help="joblib backend (default: loky)")
    p.add_argument("--scheduler", help="dask.distributed scheduler address (with --backend dask)")
    p.add_argument("--option", action="append", metavar="NAME=VALUE", default=[],
                   help="an option of the method (repeatable), e.g. --option population=80; "
                        "the options of each method are its study-file table "
                        "(docs/study-format.md)")
    p.add_argument("--limit", action="append", metavar="KEY=VALUE", default=[],
                   help="raise (or lower) a limit checked before the search starts: "
                        f"{', '.join(RESOURCE_KEYS)} (repeatable), e.g. --limit population=200000")
    add_output_flags(p)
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


def _configurations(model, files):
    """``{name: coords}`` of the coordinate files, or None (the model's geometry)."""
    if not files:
        return None
    from placement.campaign.study.coordinates import read_configurations  # (loads the campaign)
    out = {}
    for path in files:
        for name, coords in read_configurations(path, model, "--configurations"):
            if name in out:
                raise UsageError(f"--configurations: configuration {name!r} is given twice "
                                 f"(in {path}); give each file a distinct name")
            out[name] = coords
    return out


def _loads(model, cases):
    """``{text: {case: factor}}`` of the ``--case`` values, or None (every load case)."""
    if not cases:
        return None
    out = {}
    for text in cases:
        if text in out:
            raise UsageError(f"--case {text!r} given twice")
        out[text] = parse_combination(model, text)
    return out


def _bar(quiet: bool):
    """A progress-bar factory for the search runner (None when quiet)."""
    if quiet:
        return None
    return lambda total, desc: tqdm(total=total, desc=desc, leave=False, file=sys.stderr,
                                    dynamic_ncols=True)


def _rods(model, text, flag: str):
    """Rod ids of ``--candidates`` / ``--exclude``: rods and groups (a group stands for its
    rods); None when the flag was not given."""
    names = rod_list(text, flag)
    if names is None:
        return None
    return [model.rod_ids[i] for i in model.rod_selection(names, flag)]


def _failures(problem: Problem, r) -> dict:
    """The result's value intact and with each of its links lost."""
    intact, _, lost, _ = problem.objective().failure_values(r.positions)
    links = [problem.scenarios.candidates[p] for p in r.positions]
    return {"intact": intact, "lost": dict(zip(links, lost.tolist()))}


def _resource_limits(items) -> Resources:
    """``KEY=N`` arguments as :class:`~placement.search.resources.Resources` (positive
    integers)."""
    values = {}
    for item in items:
        key, sep, text = item.partition("=")
        if key not in RESOURCE_KEYS:
            raise UsageError(f"--limit {item!r}: expected KEY=N with KEY one of "
                             f"{', '.join(RESOURCE_KEYS)}")
        try:
            number = int(float(text)) if text.strip().lower() not in ("nan", "inf") else 0
        except ValueError:
            number = 0
        if number < 1 or not sep:
            raise UsageError(f"--limit {item!r}: expected a positive number")
        values[key] = number
    return Resources(**values)


def run_search(args) -> None:
    if args.seed is not None and args.seed < 0:
        raise UsageError(f"--seed: expected a non-negative integer, got {args.seed}")
    check_jobs(args.n_jobs, "--n-jobs")
    options = _options(args.option)
    method_options(args.method, options, prefix=f"--option {args.method}")   # checked first
    resources = _resource_limits(args.limit)
    if args.require is not None and args.measure != "residual":
        raise UsageError("--require: a requirement bounds the residual: give --measure "
                         "residual")
    model = load_model(args.model)
    configurations = _configurations(model, args.configurations)
    limits = Limits.of(model, args.max_force, args.max_stroke)
    if args.samples < 2 or args.mc_seed < 0:
        raise UsageError(f"--samples: expected an integer >= 2 and --mc-seed a non-negative "
                         f"integer, got {args.samples} and {args.mc_seed}")
    scenarios = build_scenarios(model, configurations=configurations,
                                loads=_loads(model, args.case), objective=args.objective,
                                candidates=_rods(model, args.candidates, "--candidates"),
                                exclude=_rods(model, args.exclude, "--exclude"), n_jobs=1,
                                limits=limits, monte_carlo=MonteCarlo(args.samples, args.mc_seed))
    results = []
    for u in (range(1, args.u + 1) if args.require is not None else (args.u,)):
        problem = Problem(scenarios, u, args.aggregate, robust=args.robust,
                          measure=args.measure)
        results.append(search(problem, args.method, seed=args.seed, n_jobs=args.n_jobs,
                              backend=args.backend, scheduler=args.scheduler,
                              progress=_bar(args.quiet), resources=resources,
                              resource_hint="--limit {key}=N", **options))
        if args.require is not None and meets(results[-1], args.require):
            break
    r = results[-1]
    units = unit(args.objective, args.measure, model.units)
    required = (None if args.require is None
                else smallest_u(results, args.require, units))
    values = r.per_scenario_dict()
    if configurations is None:
        per = {load: value for (_, load), value in values.items()}
    else:
        per = {}
        for (conf, load), value in values.items():
            per.setdefault(conf, {})[load] = value
    out = {"method": r.method, "u": r.u, "links": list(r.links), "objective": r.objective,
           "lower_bound": r.lower_bound, "gap": r.gap, "per_scenario": per,
           "worst": {"configuration": r.worst[0], "load_set": r.worst[1]},
           "evaluations": r.evaluations, "seconds": r.seconds}
    if args.robust != "none":
        out.update(robust=args.robust, failures=_failures(problem, r))
    if args.measure != "ratio":
        out.update(measure=args.measure, unit=units)
    if scenarios.bounds is not None:
        out["bounds"] = dict(zip(r.links, scenarios.bounds[0, r.positions].tolist()))
    if r.standard_error is not None:
        out.update(standard_error=r.standard_error, estimate={
            "method": "monte carlo", **scenarios.realizations.monte_carlo.record()})
    if required is not None:
        out.update(required=required.record(), requirement={
            "value": args.require, "unit": units, "message": required.message})
    if args.json:
        emit_json(out)
    else:
        _print_result(args, model.name, scenarios, configurations is not None, r, out, units,
                      required)


def _print_result(args, name: str, scenarios, configured: bool, r, out: dict, units: str,
                  required) -> None:
    """The text form of ``vgt search``: the placement, its objective and bound, the value
    of every scenario (and of every lost link), the requirement."""
    where = (f"{len(scenarios.loads)} load cases" if not configured else
             f"{scenarios.n_scenarios} scenarios: {scenarios.n_configurations} configurations "
             f"× {scenarios.n_loads} load sets")
    what = "beta" if args.measure == "ratio" else f"residual ({units})"
    print(f"{name}: {args.method} placement of u = {r.u} active links "
          f"({args.objective} objective, {args.aggregate} {what} over {where}"
          f"{', ' + args.robust if args.robust != 'none' else ''}"
          f"{', link forces bounded' if scenarios.bounds is not None else ''})")
    print(f"  links      {', '.join(r.links)}")
    estimate = ("" if r.standard_error is None else
                f" ± {r.standard_error:.2g} (standard error of a Monte Carlo estimate: "
                f"{args.samples} realizations, seed {args.mc_seed})")
    print(f"  objective  {r.objective:.6g}{estimate} "
          f"(worst: {' / '.join(r.worst) if configured else r.worst[1]})")
    if r.lower_bound is not None:
        print(f"  bound      {r.lower_bound:.6g} (gap {r.gap:.3g}"
              f"{': proven optimum' if r.gap == 0 else ''})")
    if args.robust != "none":
        f = out["failures"]
        print(f"  intact     {f['intact']:.6g}")
        for link, value in f["lost"].items():
            print(f"  {link} lost{'':<{max(1, 7 - len(link))}}{value:.6g}")
    for (conf, load), value in r.per_scenario_dict().items():
        label = f"{conf} / {load}" if configured else load
        print(f"  {what.split()[0]} {label:<12} {value:.6g}")
    print(f"  {r.evaluations} evaluations in {r.seconds:.3g} s")
    if required is not None:
        print(f"  requirement {args.require:g} {units}: {required.message}")
