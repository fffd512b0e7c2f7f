"""The sign-off part of ``vgt static`` and ``vgt correct`` (:mod:`vgtcore.member_checks`):
the support reactions and their balance with the load, every rod's stress and utilization,
and for a correction the axial forces after it and the total axial load of each link.

``--json`` keys (:func:`sign_off_json`), in the model's units: ``reactions`` ``{node:
{direction: R}}`` of the supported directions (before the correction), ``reaction_check``
``{"applied", "reactions", "imbalance": {direction: Σ}}`` (of the checked state),
``stresses`` ``{rod: σ}``, ``utilization`` ``{rod: u}`` of the rods that have data for it,
the most utilized first, and ``utilization_omitted`` (a note naming the missing keys) when
some rod lacks ``fy`` or ``I``/``radius``. With a correction the checked state is the
corrected one, and ``axial_forces`` (before), ``axial_forces_after``, ``reactions_after``
and ``link_loads`` ``{link: N*}`` come too. The table (:func:`print_sign_off`) shows the
links' loads, the reactions, the check line and the :data:`TOP_RODS` most utilized rods.
"""

from __future__ import annotations

import numpy as np

from vgtcore.model import DIRECTIONS

#: rods the table lists, the most utilized first
TOP_RODS = 10
#: rod ids a note names before it counts the rest
NAMED_RODS = 10


def sign_off_json(model, checks) -> dict:
    """The ``--json`` keys of the sign-off (module docstring)."""
    rods = model.rod_ids
    out = {}
    if checks.corrected:
        out["axial_forces"] = dict(zip(rods, checks.axial_forces.tolist()))
        out["axial_forces_after"] = dict(zip(rods, checks.axial_forces_after.tolist()))
        out["link_loads"] = dict(zip(checks.links, checks.link_loads.tolist()))
        out["reactions_after"] = reactions(model, checks.reactions_after)
    out["reactions"] = reactions(model, checks.reactions)
    letters = DIRECTIONS[:model.dim]
    out["reaction_check"] = {
        name: dict(zip(letters, values.tolist())) for name, values in
        (("applied", checks.applied), ("reactions", checks.reactions_after.sum(axis=0)),
         ("imbalance", checks.imbalance))}
    out["stresses"] = dict(zip(rods, checks.stresses.tolist()))
    u = checks.utilization
    ranked = [i for i in checks.order.tolist() if not np.isnan(u[i])]
    if ranked:
        out["utilization"] = {rods[i]: float(u[i]) for i in ranked}
    note = utilization_omitted(model, checks)
    if note:
        out["utilization_omitted"] = note
    return out


def reactions(model, R: np.ndarray) -> dict:
    """``{node: {direction: R}}`` of the supported directions of ``R`` (n_nodes, dim)."""
    return {model.node_ids[i]: {DIRECTIONS[d]: float(R[i, d])
                                for d in np.flatnonzero(model.fixed[i])}
            for i in np.flatnonzero(model.fixed.any(axis=1))}


def utilization_omitted(model, checks) -> str | None:
    """The note on the checks left out for want of data: which key, for which rods (None
    when every rod has both)."""
    parts = []
    for key, check in (("fy", "yield"), ("I or radius", "buckling")):
        missing = checks.missing[key]
        if missing.size == model.n_rods:
            parts.append(f"no {check} check: no rod has {key}")
        elif missing.size:
            names = ", ".join(model.rod_ids[i] for i in missing[:NAMED_RODS])
            more = f" and {missing.size - NAMED_RODS} more" if missing.size > NAMED_RODS else ""
            parts.append(f"no {check} check for the {missing.size} rods without {key} "
                         f"({names}{more})")
    return "; ".join(parts) or None


def print_sign_off(model, checks) -> None:
    """The sign-off as text tables, after a command's own (module docstring)."""
    units = model.units
    force, after = units.force, " after the correction" if checks.corrected else ""
    if checks.corrected:
        print(f"links{after}: each actuator carries its rod's total axial load, N after, "
              f"not f")
        print(f"{'link':<8}{f'N before ({force})':>18}{f'N after ({force})':>18}"
              f"{f'stroke ({units.length})':>16}")
        N = checks.axial_forces
        for link, i, load, e in zip(checks.links, checks.link_rods, checks.link_loads,
                                    checks.strokes):
            print(f"{link:<8}{N[i]:18.6e}{load:18.6e}{e:16.6e}")
    letters = DIRECTIONS[:model.dim]
    print(f"{f'reactions{after} ({force})':<30}"
          + "".join(f"{'R' + d:>16}" for d in letters))
    R = checks.reactions_after
    for i in np.flatnonzero(model.fixed.any(axis=1)):
        print(f"{model.node_ids[i]:<30}" + "".join(
            f"{R[i, d]:16.6e}" if model.fixed[i, d] else f"{'-':>16}" for d in range(model.dim)))
    sums = ", ".join(f"{d} {x:.3g}" for d, x in zip(letters, checks.imbalance))
    load = ", ".join(f"{d} {x:.6g}" for d, x in zip(letters, checks.applied))
    print(f"equilibrium: Σ reactions + Σ loads = {sums} {force} (loads {load} {force})")
    _print_utilization(model, checks, after)


def _print_utilization(model, checks, after: str) -> None:
    """The :data:`TOP_RODS` most utilized rods, and the note on what is left out."""
    units = model.units
    u = checks.utilization
    ranked = [i for i in checks.order.tolist() if not np.isnan(u[i])][:TOP_RODS]
    if ranked:
        columns = [(f"N before ({units.force})", checks.axial_forces)] if checks.corrected \
            else []
        columns += [(f"N{' after' if checks.corrected else ''} ({units.force})",
                     checks.axial_forces_after),
                    (f"stress ({units.stress})", checks.stresses)]
        print(f"utilization{after} = max(|σ|/fy, −N/N_cr), the {len(ranked)} most utilized "
              f"of {model.n_rods} rods:")
        print(f"{'rod':<8}" + "".join(f"{name:>18}" for name, _ in columns)
              + f"{'utilization':>13}  governs")
        governing = checks.governing
        for i in ranked:
            print(f"{model.rod_ids[i]:<8}" + "".join(f"{x[i]:18.6e}" for _, x in columns)
                  + f"{u[i]:13.4f}  {governing[i]}")
    note = utilization_omitted(model, checks)
    if note:
        print(f"utilization omitted: {note}")
