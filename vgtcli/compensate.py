"""``vgt compensate RESULTS_FOLDER --u N --at A1=L1,A2=L2 [--load-set NAME] [--json]``: the
strokes a controller applies at one actuator setting.

Reads the folder's ``compensation.csv`` (written by a study with ``[compensation]``,
:mod:`placement.campaign.tables.compensation`) and ``summary.json``'s ``compensation`` (the
box and the interpolant), builds the interpolant the campaign built
(:mod:`placement.campaign.phases.interpolant`) and prints the interpolated stroke of every
link of u's best placement under every load set (or the one ``--load-set`` names). No model
file is read. A setting outside the actuator box, an actuator the box does not vary (at
another length than it holds) or a missing one is refused in one line; so is a folder
without ``compensation.csv``.
"""

from __future__ import annotations

import numpy as np

from vgtcli.console import add_output_flags, emit_json
from vgtcli.errors import UsageError

#: how far (relative to the box's range) a setting may lie outside it and count as on it
ON_THE_FACE = 1e-12


def register(sub) -> None:
    p = sub.add_parser("compensate", help="the strokes of the best links at one actuator "
                       "setting, interpolated from a campaign's compensation.csv")
    p.add_argument("folder", help="results folder of `vgt place` (a study with [compensation])")
    p.add_argument("--u", type=int, required=True, metavar="N",
                   help="the number of links: the best placement of that u")
    p.add_argument("--at", required=True, metavar="A1=L1,A2=L2",
                   help="the actuator setting: a length (m, the model's unit) for every "
                        "actuator the box varies, comma separated")
    p.add_argument("--load-set", metavar="NAME", help="only this load set (default: every "
                   "load set of the table)")
    add_output_flags(p)
    p.set_defaults(func=run_compensate)


def parse_setting(text: str) -> dict[str, float]:
    """``A1=L1,A2=L2`` as ``{A1: L1, A2: L2}`` (finite numbers, each actuator once)."""
    out = {}
    for item in text.split(","):
        name, sep, value = item.strip().partition("=")
        name = name.strip()
        if not sep or not name:
            raise UsageError(f"--at {text!r}: expected ACTUATOR=LENGTH, comma separated")
        try:
            x = float(value)
        except ValueError:
            raise UsageError(f"--at {text!r}: {value.strip()!r} is not a number") from None
        if not np.isfinite(x):
            raise UsageError(f"--at {text!r}: {name} = {value.strip()} is not a finite number")
        if name in out:
            raise UsageError(f"--at {text!r}: {name} is given twice")
        out[name] = x
    return out


def box_point(comp, setting: dict[str, float], text: str) -> np.ndarray:
    """The lengths (d,) of the box's actuators in ``setting``, refused when one is missing,
    unknown, at another length than the box holds it or outside the box."""
    unit = comp.unit
    known = (*comp.actuators, *comp.fixed)
    for name, x in setting.items():
        if name not in known:
            raise UsageError(f"--at {text!r}: {name} is not an actuator of the box (it varies "
                             f"{', '.join(comp.actuators)})")
        if name in comp.fixed and abs(x - comp.fixed[name]) > ON_THE_FACE * max(
                abs(comp.fixed[name]), 1.0):
            raise UsageError(f"--at {text!r}: {name} = {x:g} {unit} is outside the box: the "
                             f"campaign held it at {comp.fixed[name]:g} {unit}")
    missing = [a for a in comp.actuators if a not in setting]
    if missing:
        raise UsageError(f"--at {text!r}: give {', '.join(missing)} too (the box varies "
                         f"{', '.join(comp.actuators)})")
    q = np.array([setting[a] for a in comp.actuators])
    slack = ON_THE_FACE * (comp.upper - comp.lower)
    out = (q < comp.lower - slack) | (q > comp.upper + slack)
    if out.any():
        i = int(np.argmax(out))
        raise UsageError(f"--at {text!r}: {comp.actuators[i]} = {q[i]:g} {unit} is outside the "
                         f"box [{comp.lower[i]:g}, {comp.upper[i]:g}] {unit} of the "
                         f"compensation table (no extrapolation)")
    return np.clip(q, comp.lower, comp.upper)


def run_compensate(args) -> None:
    from placement.campaign.tables.compensation import read_compensation  # imported when used
    if args.u < 1:
        raise UsageError(f"--u: expected a number of links >= 1, got {args.u}")
    setting = parse_setting(args.at)
    comp = read_compensation(args.folder, args.u)
    q = box_point(comp, setting, args.at)
    loads = list(comp.loads)
    if args.load_set is not None:
        if args.load_set not in loads:
            raise UsageError(f"--load-set {args.load_set!r}: the table has "
                             f"{', '.join(loads)}")
        loads = [args.load_set]
    e = comp.strokes(q)[0]                                                  # (L, u)
    strokes = {ls: {link: float(e[comp.loads.index(ls), j]) for j, link in enumerate(comp.links)}
               for ls in loads}
    at = {a: float(x) for a, x in zip(comp.actuators, q)}
    if args.json:
        emit_json({"folder": str(args.folder), "u": comp.u, "method": comp.method,
                   "links": list(comp.links), "interpolant": comp.kind,
                   "setting": {**comp.fixed, **at}, "unit": comp.unit, "strokes": strokes})
        return
    box = ", ".join(f"{a} {lo:g}-{hi:g} {comp.unit}"
                    for a, lo, hi in zip(comp.actuators, comp.lower, comp.upper))
    print(f"u = {comp.u} ({comp.method}): links {', '.join(comp.links)}; {comp.kind} "
          f"interpolant of compensation.csv over {box}")
    print("at " + ", ".join(f"{a} = {x:.10g} {comp.unit}" for a, x in {**comp.fixed, **at}.items()))
    print(f"{'load set':<20}{'link':<14}{'stroke (' + comp.unit + ')':>18}")
    for ls, per in strokes.items():
        for link, x in per.items():
            print(f"{ls:<20}{link:<14}{x:18.9e}")
