"""``vgt direct``, ``vgt inverse`` and ``vgt kinematics``: position problems and motion.

    vgt direct MODEL --set ACTUATOR=LENGTH [--set ...] [--json]
    vgt inverse MODEL --target NODE=X,Y[,Z] [--target ...] [--json]
    vgt kinematics MODEL --rate ACTUATOR=VALUE [...] [--accel ACTUATOR=VALUE ...] [--json]

A setting or target that cannot be reached ends with exit code 2 and one line saying what
did not converge and how far it got (the ConvergenceError of :mod:`vgtcore.position`). The
``--json`` output of ``direct`` and ``inverse`` is a node-coordinate file as it is: a study's
``configurations.files`` and ``vgt search --configurations`` read it.
"""

from __future__ import annotations

import math

import numpy as np

from vgtcli.console import add_output_flags, emit_json, parse_assignments
from vgtcli.errors import UsageError
from vgtcore.kinematics import solve_kinematics
from vgtcore.model import DIRECTIONS, load_model
from vgtcore.position import solve_direct, solve_inverse


def register(sub) -> None:
    p = sub.add_parser("direct", help="direct position problem: set actuator lengths (eqs 40-59)")
    p.add_argument("model", help="model file (.toml or .json)")
    p.add_argument("--set", action="append", required=True, metavar="ACTUATOR=LENGTH",
                   help="actuator length in m (repeat); other actuators keep their length")
    p.add_argument("--tol", type=float, default=1e-10, help="relative length tolerance")
    add_output_flags(p)
    p.set_defaults(func=run_direct)

    p = sub.add_parser("inverse", help="inverse position problem: prescribe nodes (eqs 60-79)")
    p.add_argument("model")
    p.add_argument("--target", action="append", required=True, metavar="NODE=X,Y[,Z]",
                   help="target coordinates of a node in m (repeat)")
    p.add_argument("--tol", type=float, default=1e-10, help="tolerance of the eq-79 criteria")
    add_output_flags(p)
    p.set_defaults(func=run_inverse)

    p = sub.add_parser("kinematics", help="velocities and accelerations (eqs 35-37)")
    p.add_argument("model")
    p.add_argument("--rate", action="append", required=True, metavar="ACTUATOR=VALUE",
                   help="actuator rate in m/s (repeat); actuators not given are locked")
    p.add_argument("--accel", action="append", metavar="ACTUATOR=VALUE",
                   help="actuator acceleration in m/s² (repeat; default 0)")
    add_output_flags(p)
    p.set_defaults(func=run_kinematics)


def _scalars(items, what) -> dict[str, float]:
    return {k: v[0] for k, v in parse_assignments(items, what).items()}


def _print_nodes(model, values, label: str) -> None:
    print("node" + "".join(f"{label + DIRECTIONS[k]:>16}" for k in range(model.dim)))
    for i, n in enumerate(model.node_ids):
        print(f"{n:<6}" + "".join(f"{v:16.9g}" for v in values[i]))


def _print_rods(title: str, values: dict, unit: str) -> None:
    if values:
        print(f"{title:<10}{unit:>18}")
        for r, v in values.items():
            print(f"{r:<10}{v:18.9g}")


def _tolerance(tol: float) -> float:
    if not (math.isfinite(tol) and tol > 0):
        raise UsageError(f"--tol: expected a positive number, got {tol:g}")
    return tol


def run_direct(args) -> None:
    _tolerance(args.tol)
    model = load_model(args.model)
    res = solve_direct(model, _scalars(args.set, "--set"), tol=args.tol)
    if args.json:
        emit_json(res.to_dict(model))
        return
    print(f"direct position problem: converged in {res.nit} iterations, phi = {res.phi:.3g}, "
          f"max length error = {res.max_length_error:.3g} {model.units.length}")
    _print_nodes(model, res.x, "")


def run_inverse(args) -> None:
    _tolerance(args.tol)
    model = load_model(args.model)
    targets = parse_assignments(args.target, "--target", n_values=None)
    for node, xyz in targets.items():
        if len(xyz) != model.dim:
            raise UsageError(f"--target {node!r}: expected {model.dim} coordinates")
    res = solve_inverse(model, targets, tol=args.tol)
    if args.json:
        emit_json(res.to_dict(model))
        return
    print(f"inverse position problem: converged in {res.nit} iterations, phi = {res.phi:.3g}")
    _print_nodes(model, res.x, "")
    _print_rods("actuator", res.actuator_lengths, f"length ({model.units.length})")
    _print_rods("rod", res.multipliers, "multiplier λ")
    for rod, side in res.active_bounds.items():
        print(f"actuator {rod} held at its {side}_length")
    if res.redundant_rods:
        print("redundant rods (multiplier 0): " + ", ".join(res.redundant_rods))


def run_kinematics(args) -> None:
    model = load_model(args.model)
    res = solve_kinematics(model, _scalars(args.rate, "--rate"), _scalars(args.accel, "--accel"))
    if args.json:
        emit_json({"velocities": model.node_dict(res.velocities),
                   "accelerations": model.node_dict(res.accelerations)})
        return
    print(f"velocities ({model.units.length}/s), max |v| = {np.abs(res.velocities).max():.6g}")
    _print_nodes(model, res.velocities, "v")
    print(f"accelerations ({model.units.length}/s²), max |a| = "
          f"{np.abs(res.accelerations).max():.6g}")
    _print_nodes(model, res.accelerations, "a")
