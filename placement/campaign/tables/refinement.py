"""The outputs of a refinement (:mod:`placement.campaign.phases.refine`): tables and summary.

* ``refinement.csv`` — one row per u: the sampled choice (links, objective on the sampled
  configurations, its worst found), the refined choice (links, objective at the end), the
  rounds that added configurations for u and how many, the final check, the cost;
* ``check.csv`` — the value of the sampled and the refined choice at every point of the check
  sample (``status`` ``unreachable`` where the point cannot be assembled): β of its worst
  load set, with the residual measure ``residual_<unit>`` beside it (the value itself), under
  one-failure ``lost_link`` (the link whose loss is worst there);
* rows of ``history.csv`` with method ``refine``: one per maximization (u, start, round);
* ``summary.json``'s ``refinement``: options, box, rounds (per round the maximizations, the
  configurations added, the u run again, the probe sample), per u what was added (as
  actuator settings), before and after, the check, and the cost (direct solves, evaluations,
  seconds; the maximizations' seconds include the probes').
"""

from __future__ import annotations

from dataclasses import asdict

import numpy as np
import pandas as pd

from placement.campaign.folder.outputs import plain
from placement.campaign.tables.columns import links_text, with_unit
from placement.search.objective.measures import unit as measure_unit


def _residual(study) -> str | None:
    """The column of the residual (``residual_<unit>``) with the residual measure, else None."""
    if study.measure == "ratio":
        return None
    return with_unit("residual", measure_unit(study.objective, study.measure, study.model.units))


def _check_arrays(record):
    """(lengths (n, d), usable (n,), then for the sampled and the refined choice: the value
    — the worst over the load sets of the measure — (n, U; −inf where unusable), the index of
    that load set, β there and the index of its lost link among the placement's (n, U))."""
    c = record.check
    usable = np.array(c["usable"], dtype=bool)
    out = [np.array(c["lengths"], dtype=float), usable]
    for choice in ("sampled", "refined"):
        beta = np.array(c[f"beta_{choice}"], dtype=float)
        value = np.where(usable[:, None, None],
                         np.array(c.get(f"value_{choice}", beta), dtype=float), -np.inf)
        lost = np.array(c.get(f"lost_{choice}", np.full(beta.shape, -1)), dtype=np.intp)
        load = value.argmax(axis=2)
        pick = lambda a, load=load: np.take_along_axis(a, load[:, :, None], axis=2)[:, :, 0]  # noqa: E731
        out.append((value.max(axis=2), load, pick(beta), pick(lost)))
    return out


def _lost_links(record, choice: str, u: int, lost: np.ndarray) -> list[str]:
    """The rod ids of lost links (indices into the placement of ``choice`` at u; "" for
    none)."""
    result = (record.sampled if choice == "sampled" else record.final)[u]
    ids = [record.study.model.rod_ids[record.study.candidates[p]] for p in result.positions]
    return [ids[k] if k >= 0 else "" for k in lost]


def check_table(record) -> pd.DataFrame:
    """check.csv: point, status, length_<actuator>_<unit>, u, choice, beta (of the worst
    piece), [residual_<unit>: the value, with the residual measure], load_set, [lost_link,
    under one-failure]."""
    study = record.study
    box, loads = study.configurations.box, [ls.name for ls in study.loads]
    unit = study.model.units.length
    residual = _residual(study)
    lengths, usable, *choices = _check_arrays(record)
    frames = []
    for k, u in enumerate(record.check["u"]):
        for choice, (value, load, beta, lost) in zip(("sampled", "refined"), choices):
            frame = {
                "point": np.arange(len(lengths)) + 1,
                "status": np.where(usable, "ok", "unreachable"),
                **{f"length_{a}_{unit}": lengths[:, i] for i, a in enumerate(box.actuators)},
                "u": u, "choice": choice, "beta": np.where(usable, beta[:, k], np.nan)}
            if residual is not None:
                frame[residual] = np.where(usable, value[:, k], np.nan)
            frame["load_set"] = [loads[j] if ok else "" for j, ok in zip(load[:, k], usable)]
            if study.robust != "none":
                frame["lost_link"] = [name if ok else "" for name, ok in zip(
                    _lost_links(record, choice, u, lost[:, k]), usable)]
            frames.append(pd.DataFrame(frame))
    return pd.concat(frames, ignore_index=True)


def _check_of(record, k: int, u: int) -> dict:
    """The final check at the k-th u: points, unreachable, worst of each choice (the value
    the search minimizes), passed."""
    lengths, usable, (sampled, *_), (refined, *_) = _check_arrays(record)
    box = record.study.configurations.box
    out = {"points": int(len(usable)), "unreachable": int((~usable).sum())}
    if not usable.any():
        return {**out, "worst": None, "worst_sampled": None, "passed": None}
    at = int(np.argmax(refined[:, k]))
    value = float(refined[at, k])
    return {**out, "worst": value, "worst_at": box.setting(lengths[at]),
            "worst_sampled": float(sampled[:, k].max()),
            "passed": bool(value <= record.final[u].objective + record.study.refine.tol)}


def _added_for(record, u: int) -> list[dict]:
    """The configurations added from u's maximizations, as actuator settings."""
    box = record.study.configurations.box
    out = []
    for found in record.rounds:
        for k in found["added"]:
            task = found["tasks"][k]
            if task["u"] == u:
                out.append({"configuration": task["configuration"], "round": found["round"],
                            "lengths": box.setting(task["lengths"]),
                            "beta": task.get("beta", task["value"]),
                            **({"residual": task["value"]}
                               if record.study.measure != "ratio" else {}),
                            "load_set": task["worst_load"],
                            **({"lost_link": task.get("worst_lost")}
                               if record.study.robust != "none" else {})})
    return out


def per_u(record) -> list[dict]:
    """Per u: rounds, added, before and after, the sampled choice's worst found, the check,
    and the maximizations' cost."""
    out = []
    for k, u in enumerate(record.check["u"]):
        before, after = record.sampled[u], record.final[u]
        added = _added_for(record, u)
        check = _check_of(record, k, u)
        tasks = [t for f in record.rounds for t in f["tasks"] if t["u"] == u]
        found_worst = [record.sampled_final[u]] + [check["worst_sampled"]] * (
            check["worst_sampled"] is not None)
        out.append({
            "u": u, "rounds": len({a["round"] for a in added}), "added": added,
            "before": {"method": before.method, "links": list(before.links),
                       "objective": before.objective},
            "after": {"method": after.method, "links": list(after.links),
                      "objective": after.objective},
            "sampled_choice_worst": max(found_worst), "check": check,
            "cost": {"maximizations": len(tasks),
                     "direct_solves": sum(t["direct_solves"] for t in tasks),
                     "evaluations": sum(t["evaluations"] for t in tasks)}})
    return out


def refinement_table(record) -> pd.DataFrame:
    """refinement.csv: one row per u (module docstring)."""
    rows = []
    for d in per_u(record):
        c = d["check"]
        rows.append({"u": d["u"], "rounds": d["rounds"], "added": len(d["added"]),
                     "sampled_method": d["before"]["method"],
                     "sampled_links": links_text(d["before"]["links"]),
                     "sampled_objective": d["before"]["objective"],
                     "sampled_worst": d["sampled_choice_worst"],
                     "refined_method": d["after"]["method"],
                     "refined_links": links_text(d["after"]["links"]),
                     "refined_objective": d["after"]["objective"],
                     "check_points": c["points"], "check_unreachable": c["unreachable"],
                     "check_worst": c["worst"], "check_passed": c["passed"],
                     "direct_solves": d["cost"]["direct_solves"],
                     "evaluations": d["cost"]["evaluations"]})
    return pd.DataFrame(rows)


def refine_history(record) -> pd.DataFrame:
    """history.csv rows of the maximizations: method ``refine``, u, start (its index in the
    round), generation (the round), evaluations, best (the value found: the worst over the
    load sets, and lost links, of the measure), the point's configuration when added, β of
    its worst piece, and the start; with the residual measure ``worst_residual_<unit>`` and
    ``start_residual_<unit>``, under one-failure ``worst_lost_link`` and
    ``start_lost_link``."""
    study = record.study
    residual = _residual(study)
    rows = []
    for found in record.rounds:
        starts = {}
        for k, t in enumerate(found["tasks"]):
            j = starts[t["u"]] = starts.get(t["u"], -1) + 1
            row = {"method": "refine", "u": t["u"], "start": j,
                   "generation": found["round"], "evaluations": t["evaluations"],
                   "best": t["value"], "worst_configuration": t.get("configuration", ""),
                   "worst_load_set": t.get("worst_load", ""),
                   "worst_beta": t.get("beta", t["value"]),
                   "value_before": t["value_before"], "start_configuration": t["start"],
                   "start_load_set": t["load"], "start_beta": t["start_beta"],
                   "direct_solves": t["direct_solves"], "added": k in found["added"]}
            if residual is not None:
                row[f"worst_{residual}"] = t["value"]
                row[f"start_{residual}"] = t.get("start_value")
            if study.robust != "none":
                row["worst_lost_link"] = t.get("worst_lost") or ""
                row["start_lost_link"] = t.get("start_lost") or ""
            rows.append(row)
    return pd.DataFrame(rows)


def refinement_summary(record) -> dict:
    """summary.json's ``refinement`` (module docstring)."""
    box, check = record.study.configurations.box, record.check
    rounds = record.rounds
    tasks = [t for f in rounds for t in f["tasks"]]
    probes = [f["probe"] for f in rounds]
    cost = {"direct_solves": sum(t["direct_solves"] for t in tasks)
            + sum(p["direct_solves"] for p in probes) + check["direct_solves"],
            "evaluations": sum(t["evaluations"] for t in tasks)
            + sum(p["evaluations"] for p in probes) + check["evaluations"],
            "search_evaluations": sum(f.get("rerun", {}).get("evaluations", 0) for f in rounds),
            "seconds": {"maximization": sum(f["seconds"] for f in rounds),
                        "precompute": sum(f.get("precompute_seconds", 0.0) for f in rounds),
                        "search": sum(f.get("rerun", {}).get("seconds", 0.0) for f in rounds),
                        "check": check["seconds"]}}
    cost["seconds"]["total"] = sum(cost["seconds"].values())
    return plain({
        "options": asdict(record.study.refine),
        "box": {"actuators": list(box.actuators), "lower": box.lower, "upper": box.upper,
                "fixed": box.fixed},
        "rounds": len(rounds), "converged": record.converged,
        "added": sum(len(f["added"]) for f in rounds),
        "per_round": [{"round": f["round"], "maximizations": len(f["tasks"]),
                       "added": [f["tasks"][k]["configuration"] for k in f["added"]],
                       "rerun": f.get("rerun", {}).get("u", []), "probe": f["probe"],
                       "seconds": f["seconds"]} for f in rounds],
        "per_u": per_u(record), "cost": cost})
