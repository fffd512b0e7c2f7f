"""``vgt check``, ``vgt static`` and ``vgt correct``: a model, its statics and one correction."""

from __future__ import annotations

import numpy as np

from vgtcore.correction import OBJECTIVES, correct
from vgtcore.kinematics import mobility
from vgtcore.model import DIRECTIONS, load_model
from vgtcore.statics import Statics

from vgtcli.console import add_limit_arguments, emit_json
from vgtcli.errors import UsageError


def register(sub) -> None:
    p = sub.add_parser("check", help="validate a model and describe it")
    p.add_argument("model", help="model file (.toml or .json)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run_check)

    p = sub.add_parser("static", help="linear static displacements and axial forces (eq 1)")
    p.add_argument("model")
    p.add_argument("--case", required=True, help="load case name")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=run_static)

    p = sub.add_parser("correct", help="correct one load case with given active links (eqs 19-30)")
    p.add_argument("model")
    p.add_argument("--case", required=True, help="load case name")
    p.add_argument("--links", required=True, help="active link rod ids, comma separated")
    p.add_argument("--objective", choices=OBJECTIVES, default="energy")
    add_limit_arguments(p)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=run_correct)


def run_check(args) -> None:
    model = load_model(args.model)
    mob = mobility(model)
    kinds = {k: int(sum(1 for x in model.kind if x == k)) for k in ("rod", "actuator", "spring")}
    supports = {model.node_ids[i]: [DIRECTIONS[d] for d in np.flatnonzero(model.fixed[i])]
                for i in np.flatnonzero(model.fixed.any(axis=1))}
    info = {
        "model": model.name, "file": model.source, "dim": model.dim,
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
    print(f"{model.name}  ({model.source}, {model.dim}D)")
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
    delta = statics.displacements(args.case)
    N = statics.axial_forces(delta)
    if args.json:
        emit_json({"case": args.case, "displacements": model.node_dict(delta),
                   "axial_forces": dict(zip(model.rod_ids, N.tolist()))})
        return
    d = delta.reshape(model.n_nodes, model.dim)
    print(f"load case {args.case}: max |displacement| {np.abs(d).max():.6g} m, "
          f"energy {statics.energy(delta):.6g} J")
    print("node" + "".join(f"{'u' + DIRECTIONS[k]:>16}" for k in range(model.dim)))
    for i, n in enumerate(model.node_ids):
        print(f"{n:<6}" + "".join(f"{v:16.6e}" for v in d[i]))
    print(f"{'rod':<8}{'axial force (N)':>18}")
    for r, f in zip(model.rod_ids, N):
        print(f"{r:<8}{f:18.6e}")


def run_correct(args) -> None:
    model = load_model(args.model)
    links = [s.strip() for s in args.links.split(",") if s.strip()]
    if not links:
        raise UsageError("--links: give at least one rod id")
    statics = Statics(model)
    res = correct(statics, args.case, links, args.objective, max_force=args.max_force,
                  max_stroke=args.max_stroke)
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
    if args.json:
        emit_json(out)
        return
    print(f"load case {args.case}, objective {res.objective}: beta = {res.beta:.6g} "
          f"(residual {res.energy_after:.6g} of {res.energy_before:.6g})")
    if res.bounds is None:
        print(f"{'link':<8}{'force (N)':>16}{'stroke (m)':>16}")
        for link, f, e in zip(res.links, res.forces, res.strokes):
            print(f"{link:<8}{f:16.6e}{e:16.6e}")
    else:
        print(f"with limits: beta = {res.beta:.6g}, without them {res.beta_unbounded:.6g}")
        print(f"{'link':<8}{'force (N)':>16}{'stroke (m)':>16}{'bound (N)':>16}  at limit")
        for link, f, e, b, a in zip(res.links, res.forces, res.strokes, res.bounds,
                                    res.active_bounds):
            print(f"{link:<8}{f:16.6e}{e:16.6e}{b:16.6e}  {a or '-'}")
    for node in before:
        b, a = np.linalg.norm(before[node]), np.linalg.norm(after[node])
        pct = f"{100 * a / b:.2f} %" if b > 0 else "n/a"
        print(f"precision point {node}: |δ| {b:.6e} m -> {a:.6e} m ({pct})")
    for c, p in res.components.items():
        print(f"component {c}: beta {p.beta:.6g} with links {', '.join(p.links) or 'none'}")
