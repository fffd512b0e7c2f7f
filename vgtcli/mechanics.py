"""``vgt check``, ``vgt static`` and ``vgt correct``: a model, its statics and one correction.

``--case`` takes a load case name or a combination such as ``"1.2*dead+1.5*wind"``; a case
whose name is exactly the text wins (:mod:`vgtcore.model.combinations`). A fixed case of
``static`` and ``correct`` ends with its sign-off (:mod:`vgtcli.signoff`).
"""

from __future__ import annotations

import math

import numpy as np

from vgtcli.console import add_limit_arguments, add_output_flags, emit_json, link_list
from vgtcli.errors import UsageError
from vgtcli.signoff import print_sign_off, sign_off_json
from vgtcore.correction.direct import correct
from vgtcore.correction.kinds import OBJECTIVE_KINDS
from vgtcore.correction.limits import Limits
from vgtcore.correction.random_errors import expected_correction, monte_carlo, random_statics
from vgtcore.kinematics import mobility
from vgtcore.member_checks import member_checks
from vgtcore.model import DIRECTIONS, load_model, parse_combination
from vgtcore.statics import Statics


def register(sub) -> None:
    p = sub.add_parser("check", help="validate a model and describe it")
    p.add_argument("model", help="model file (.toml or .json)")
    add_output_flags(p)
    p.set_defaults(func=run_check)

    p = sub.add_parser("static", help="linear static displacements and axial forces (eq 1)")
    p.add_argument("model")
    p.add_argument("--case", required=True, help=CASE_HELP)
    add_output_flags(p)
    p.set_defaults(func=run_static)

    p = sub.add_parser("correct", help="correct one load case with given active links (eqs 19-30)")
    p.add_argument("model")
    p.add_argument("--case", required=True, help=CASE_HELP)
    p.add_argument("--links", required=True, help=LINKS_HELP)
    p.add_argument("--objective", choices=OBJECTIVE_KINDS, default="energy")
    p.add_argument("--samples", type=int, default=2000,
                   help="random cases: Monte Carlo realizations beside the closed form")
    p.add_argument("--seed", type=int, default=0, help="random cases: seed of the Monte Carlo")
    p.add_argument("--quantile", type=float, default=0.95,
                   help="random cases: the quantile of the residual reported")
    add_limit_arguments(p)
    add_output_flags(p)
    p.set_defaults(func=run_correct)


CASE_HELP = ("load case name, or a combination such as \"1.2*dead+1.5*wind\" (a case whose "
             "name is exactly the text wins)")
LINKS_HELP = ("active link rod ids, comma separated, or a JSON file with links (the output of "
              "vgt search --json, or a summary.json)")


def run_check(args) -> None:
    model = load_model(args.model)
    mob = mobility(model)
    kinds = {k: int(sum(1 for x in model.kind if x == k)) for k in ("rod", "actuator", "spring")}
    supports = {model.node_ids[i]: [DIRECTIONS[d] for d in np.flatnonzero(model.fixed[i])]
                for i in np.flatnonzero(model.fixed.any(axis=1))}
    info = {
        "model": model.name, "file": model.source, "dim": model.dim,
        "units": model.units.as_dict(),
        "nodes": model.n_nodes, "rods": kinds, "dofs": model.n_dofs,
        "free_dofs": int(model.free_dofs.size), "supports": supports,
        "components": {c: int(r.size) for c, r in model.components.items()},
        "load_cases": list(model.load_names),
        "precision_points": [model.node_ids[p.node] for p in model.precision_points],
        "modes_actuators_locked": mob.actuators_locked,
        "modes_actuators_free": mob.actuators_free,
        "message": mob.message,
    }
    if args.json:
        emit_json(info)
        return
    print(f"{model.name}  ({model.source}, {model.dim}D, lengths in {model.units.length}, "
          f"forces in {model.units.force})")
    print(f"  nodes {model.n_nodes}, DOFs {model.n_dofs} ({info['free_dofs']} free)")
    print("  rods  " + ", ".join(f"{n} {k}" for k, n in kinds.items() if n))
    if info["components"]:
        print("  components " + ", ".join(f"{c} ({n} rods)" for c, n in info["components"].items()))
    print("  supports " + "; ".join(f"{n}: {''.join(d)}" for n, d in supports.items()))
    print("  load cases " + (", ".join(model.load_names) or "none"))
    print("  precision points " + (", ".join(info["precision_points"]) or "none"))
    print(f"  modes: {mob.actuators_locked} with actuators locked, "
          f"{mob.actuators_free} with actuators free — {mob.message}")


def run_static(args) -> None:
    model = load_model(args.model)
    statics = Statics(model)
    cases = parse_combination(model, args.case)
    if any(model.load_case(c).random for c in cases):
        return _random_static(args, model, statics, cases)
    delta = statics.displacements(args.case)
    N = statics.case_axial_forces(args.case, delta)
    checks = member_checks(statics, args.case)
    if args.json:
        emit_json({"case": args.case, "displacements": model.node_dict(delta),
                   "axial_forces": dict(zip(model.rod_ids, N.tolist())),
                   **sign_off_json(model, checks)})
        return
    d = delta.reshape(model.n_nodes, model.dim)
    units = model.units
    print(f"load case {args.case}: max |displacement| {np.abs(d).max():.6g} {units.length}, "
          f"energy {statics.energy(delta):.6g} {units.energy}")
    print("node" + "".join(f"{'u' + DIRECTIONS[k] + f' ({units.length})':>16}"
                           for k in range(model.dim)))
    for i, n in enumerate(model.node_ids):
        print(f"{n:<6}" + "".join(f"{v:16.6e}" for v in d[i]))
    print(f"{'rod':<8}{f'axial force ({units.force})':>18}")
    for r, f in zip(model.rod_ids, N):
        print(f"{r:<8}{f:18.6e}")
    print_sign_off(model, checks)


def _random_static(args, model, statics, cases: dict) -> None:
    """A (partly) random case: the standard deviations of the displacements and axial forces
    over the random errors and, when the combination has a fixed part, their mean — the
    fixed part's displacements and axial forces, under the keys of a fixed case."""
    mean, d_std, N_mean, N_std = random_statics(statics, cases)
    fixed = {c: f for c, f in cases.items() if not model.load_case(c).random}
    units = model.units
    if args.json:
        out = {"case": args.case, "random": True}
        if fixed:
            out.update(displacements=model.node_dict(mean),
                       axial_forces=dict(zip(model.rod_ids, N_mean.tolist())))
        emit_json({**out, "displacement_std": model.node_dict(d_std),
                   "axial_force_std": dict(zip(model.rod_ids, N_std.tolist()))})
        return
    d, s = mean.reshape(model.n_nodes, model.dim), d_std.reshape(model.n_nodes, model.dim)
    random = ", ".join(c for c in cases if c not in fixed)
    if fixed:
        print(f"load case {args.case}: mean (the fixed part) max |displacement| "
              f"{np.abs(d).max():.6g} {units.length}, energy {statics.energy(mean):.6g} "
              f"{units.energy}; random errors of {random}: standard deviations, largest "
              f"displacement {np.abs(s).max():.6g} {units.length}")
    else:
        print(f"random load case {args.case}: zero mean; standard deviations, largest "
              f"displacement {np.abs(s).max():.6g} {units.length}")
    columns = ([f"u{DIRECTIONS[k]} ({units.length})" for k in range(model.dim)] if fixed
               else []) + [f"std u{DIRECTIONS[k]} ({units.length})" for k in range(model.dim)]
    print("node" + "".join(f"{c:>18}" for c in columns))
    for i, n in enumerate(model.node_ids):
        print(f"{n:<6}" + "".join(f"{v:18.6e}" for v in ([*d[i]] if fixed else []) + [*s[i]]))
    forces = ([f"axial force ({units.force})"] if fixed else []) + [
        f"std axial force ({units.force})"]
    print(f"{'rod':<8}" + "".join(f"{c:>24}" for c in forces))
    for r, f, f_std in zip(model.rod_ids, N_mean, N_std):
        print(f"{r:<8}" + "".join(f"{v:24.6e}" for v in ([f] if fixed else []) + [f_std]))


def _links(model, names: list[str]) -> list[str]:
    """``--links``: rod ids and groups (a group stands for its rods), in the order given."""
    out = []
    for name in names:
        out += ([model.rod_ids[i] for i in model.groups[name]] if name in model.groups
                else [name])
    return out


def _random_correct(args, model, statics, links, spec: dict) -> None:
    """A random case: the expected correction in closed form and its Monte Carlo estimate."""
    res = expected_correction(statics, spec, links, args.objective)
    if args.samples < 2:
        raise UsageError(f"--samples: expected an integer >= 2, got {args.samples}")
    mc = monte_carlo(statics, spec, links, args.objective, samples=args.samples,
                     seed=args.seed, quantile=args.quantile)
    out = {"case": args.case, "random": True, "objective": res.objective,
           "links": list(res.links), "beta": res.beta, "energy_before": res.energy_before,
           "energy_after": res.energy_after, "errors": res.errors,
           "force_std": dict(zip(res.links, res.force_std.tolist())),
           "stroke_std": dict(zip(res.links, res.stroke_std.tolist())),
           "monte_carlo": {"samples": mc.samples, "seed": args.seed, "beta": mc.beta,
                           "standard_error": mc.standard_error, "quantile": mc.quantile,
                           "residual_quantile": mc.residual_quantile,
                           "beta_quantile": mc.beta_quantile}}
    if args.json:
        emit_json(out)
        return
    print(f"random load case {args.case} ({res.errors} independent errors), objective "
          f"{res.objective}: beta = E[v]/E[V] = {res.beta:.6g} (E[v] {res.energy_after:.6g} "
          f"of E[V] {res.energy_before:.6g}), each realization corrected optimally")
    print(f"  Monte Carlo, {mc.samples} realizations (seed {args.seed}): beta {mc.beta:.6g} "
          f"± {mc.standard_error:.2g}; {100 * mc.quantile:g} % quantile of the residual "
          f"{mc.residual_quantile:.6g}, of v/V {mc.beta_quantile:.6g}")
    print(f"{'link':<8}{'force std (N)':>16}{'stroke std (m)':>16}")
    for link, f, e in zip(res.links, res.force_std, res.stroke_std):
        print(f"{link:<8}{f:16.6e}{e:16.6e}")


def _bounded_random_correct(args, model, statics, links, spec: dict, limits) -> None:
    """A random case with force or stroke limits: each realization's correction is a box QP
    and E[v]/E[V] has no closed form; the seeded Monte Carlo estimate, with its standard
    error, beside the unbounded closed form."""
    res = expected_correction(statics, spec, links, args.objective)
    if args.samples < 2:
        raise UsageError(f"--samples: expected an integer >= 2, got {args.samples}")
    mc = monte_carlo(statics, spec, links, args.objective, samples=args.samples,
                     seed=args.seed, quantile=args.quantile, limits=limits)
    k = statics.k[model.rod_indices(links)]
    force_std = np.asarray(mc.force_std)
    out = {"case": args.case, "random": True, "objective": res.objective,
           "links": list(res.links), "estimate": "monte carlo", "beta": mc.beta,
           "standard_error": mc.standard_error, "beta_unbounded": res.beta,
           "energy_before": res.energy_before, "errors": res.errors,
           "bounds": {link: b if math.isfinite(b) else None       # null: no limit
                      for link, b in zip(res.links, mc.bounds)},
           "force_mean": dict(zip(res.links, mc.force_mean)),
           "force_std": dict(zip(res.links, force_std.tolist())),
           "stroke_std": dict(zip(res.links, (force_std / k).tolist())),
           "monte_carlo": {"samples": mc.samples, "seed": args.seed, "beta": mc.beta,
                           "standard_error": mc.standard_error, "quantile": mc.quantile,
                           "residual_quantile": mc.residual_quantile,
                           "beta_quantile": mc.beta_quantile, "bounded": True}}
    if args.json:
        emit_json(out)
        return
    units = model.units
    print(f"random load case {args.case} ({res.errors} independent errors), objective "
          f"{res.objective}, with limits: E[v]/E[V] has no closed form (each realization's "
          f"correction is a box QP)")
    print(f"  Monte Carlo estimate, {mc.samples} realizations (seed {args.seed}), each "
          f"corrected within the limits: beta {mc.beta:.6g} ± {mc.standard_error:.2g} "
          f"(standard error); {100 * mc.quantile:g} % quantile of the residual "
          f"{mc.residual_quantile:.6g}, of v/V {mc.beta_quantile:.6g}")
    print(f"  without limits (closed form): beta {res.beta:.6g}")
    force, bound = f"mean force ({units.force})", f"bound ({units.force})"
    print(f"{'link':<8}{force:>18}{'force std':>16}{bound:>16}")
    for link, f, sd, b in zip(res.links, mc.force_mean, force_std, mc.bounds):
        print(f"{link:<8}{f:18.6e}{sd:16.6e}{b:16.6e}")


def run_correct(args) -> None:
    model = load_model(args.model)
    links = _links(model, link_list(args.links))
    statics = Statics(model)
    cases = parse_combination(model, args.case)
    if any(model.load_case(c).random for c in cases):
        limits = Limits.of(model, args.max_force, args.max_stroke)
        if limits.limited(model.rod_indices(links)):
            return _bounded_random_correct(args, model, statics, links, cases, limits)
        return _random_correct(args, model, statics, links, cases)
    res = correct(statics, args.case, links, args.objective, max_force=args.max_force,
                  max_stroke=args.max_stroke)
    checks = member_checks(statics, args.case, res)
    dofs_pts = [p.node for p in model.precision_points]
    before = {model.node_ids[i]: res.displacements.reshape(-1, model.dim)[i].tolist()
              for i in dofs_pts}
    after = {model.node_ids[i]: res.corrected.reshape(-1, model.dim)[i].tolist()
             for i in dofs_pts}
    out = {"case": args.case, "objective": res.objective, "links": list(res.links),
           "forces": dict(zip(res.links, res.forces.tolist())),
           "strokes": dict(zip(res.links, res.strokes.tolist())),
           "energy_before": res.energy_before, "energy_after": res.energy_after,
           "beta": res.beta, "points_before": before, "points_after": after}
    if res.bounds is not None:
        out.update(beta_unbounded=res.beta_unbounded,
                   bounds=dict(zip(res.links, res.bounds.tolist())),
                   active_bounds=dict(zip(res.links, res.active_bounds)))
    if res.components:
        out["components"] = {c: {"beta": p.beta, "energy_before": p.energy_before,
                                 "energy_after": p.energy_after}
                             for c, p in res.components.items()}
    out.update(sign_off_json(model, checks))
    if args.json:
        emit_json(out)
        return
    print(f"load case {args.case}, objective {res.objective}: beta = {res.beta:.6g} "
          f"(residual {res.energy_after:.6g} of {res.energy_before:.6g}"
          f" {OBJECTIVE_KINDS[res.objective].form_unit(model.units)})")
    units = model.units
    force, stroke = f"force ({units.force})", f"stroke ({units.length})"
    if res.bounds is None:
        print(f"{'link':<8}{force:>16}{stroke:>16}")
        for link, f, e in zip(res.links, res.forces, res.strokes):
            print(f"{link:<8}{f:16.6e}{e:16.6e}")
    else:
        print(f"with limits: beta = {res.beta:.6g}, without them {res.beta_unbounded:.6g}")
        print(f"{'link':<8}{force:>16}{stroke:>16}{f'bound ({units.force})':>16}  at limit")
        for link, f, e, b, a in zip(res.links, res.forces, res.strokes, res.bounds,
                                    res.active_bounds):
            print(f"{link:<8}{f:16.6e}{e:16.6e}{b:16.6e}  {a or '-'}")
    for node in before:
        b, a = math.hypot(*before[node]), math.hypot(*after[node])       # never overflows
        pct = f"{100 * a / b:.2f} %" if b > 0 else "n/a"
        print(f"precision point {node}: |δ| {b:.6e} {units.length} -> {a:.6e} {units.length} "
              f"({pct})")
    for c, p in res.components.items():
        beta = "nothing to correct (it does not deform)" if p.beta is None else f"beta {p.beta:.6g}"
        print(f"component {c}: {beta} with links {', '.join(p.links) or 'none'}")
    print_sign_off(model, checks)
