"""How bad are a finished study's placements over the whole workspace?

A study (e.g. ``paper_vgt``, a 3^4 grid) promises for its best placement at each u the worst
case over its configurations. This script judges those placements where a refined study
(e.g. ``paper_vgt_refined``) looked: at every configuration of the refined study (sampled and
added) and every point of its check sample, then by local maximizations over the actuator box
(``placement.campaign.phases.workspace.maximize``) from the ``--starts`` worst of them, of the
value the study's search minimizes (β, or what its robust, measure, limits and random sets
make of it).
It writes one row per u: the placement, the value it was promised, the worst found and
where, and the cost (the evaluation at every point, shared by all u, is counted in each
row)::

    python studies/grid_worst_case.py results/paper_vgt studies/paper_vgt_refined.toml \\
        results/paper_vgt_refined --output results/paper_vgt_refined/grid_choice.csv

The refined study gives the model, the loads, the objective and the actuator box; the
placements must be of its candidate rods.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from placement.campaign.folder.outputs import write_csv
from placement.campaign.phases.workspace import evaluate_points, maximize
from placement.campaign.study.designs import chain
from placement.campaign.study.reader import load_study
from placement.campaign.study.types import RefineOptions
from placement.campaign.tables.columns import read_links


def best_placements(folder: Path) -> pd.DataFrame:
    """The best placement per u of a results folder (placements.csv, no reference)."""
    rows = pd.read_csv(folder / "placements.csv", dtype={"links": str, "method": str})
    rows = rows[rows["method"] != "reference"]
    return rows.loc[rows.groupby("u")["objective"].idxmin()].sort_values("u")


def refined_points(folder: Path, actuators, unit: str = "m") -> np.ndarray:
    """Actuator lengths (n, d) of the refined study's configurations and check points
    (columns ``length_<actuator>_<unit>``)."""
    columns = [f"length_{a}_{unit}" for a in actuators]
    configs = pd.read_csv(folder / "configurations.csv", dtype={"status": str})
    check = pd.read_csv(folder / "check.csv", dtype={"status": str})
    check = check[(check["status"] == "ok")].drop_duplicates("point")
    return np.concatenate([configs.loc[configs["status"] == "ok", columns].to_numpy(float),
                           check[columns].to_numpy(float)])


def judge(study, placements: pd.DataFrame, points: np.ndarray, starts: int) -> pd.DataFrame:
    """Per placement: the worst value at the points, then from the ``starts`` worst of them
    (each climbing its worst piece: load set and lost link)."""
    box = study.configurations.box
    rods = study.candidates
    length = study.model.units.length
    index = {study.model.rod_ids[i]: k for k, i in enumerate(rods)}
    positions = [np.array(sorted(index[r] for r in read_links(links, "placements.csv")),
                          dtype=np.intp) for links in placements["links"]]
    own = np.clip(study.solver_model.lengths[study.solver_model.rod_indices(box.actuators)],
                  box.lower, box.upper)
    points = points[chain(box.unit(points), box.unit(own))]
    at = evaluate_points(study, rods, positions, points, None, keep=True)
    iterations = (study.refine or RefineOptions()).iterations
    rows = []
    for k, (_, row) in enumerate(placements.iterrows()):
        worst = np.where(at["usable"][:, None], at["value"][:, k], -np.inf)     # (n, L)
        found = {"value": float(worst.max()), "lengths": points[int(worst.max(1).argmax())]}
        solves, evaluations, seconds = at["direct_solves"], at["evaluations"], at["seconds"]
        for j in np.argsort(-worst.max(axis=1), kind="stable")[:starts]:
            load = int(worst[j].argmax())
            out = maximize(study, rods, positions[k], (at["lost"][j, k, load], load),
                           box.unit(points[j]), at["solver_x"][j], iterations)
            solves, evaluations = solves + out["direct_solves"], evaluations + out["evaluations"]
            seconds += out["seconds"]
            if out["value"] > found["value"]:
                found = out
        rows.append({"u": int(row["u"]), "method": row["method"], "links": row["links"],
                     "promised": float(row["objective"]), "worst_found": found["value"],
                     **{f"at_{a}_{length}": float(x)
                        for a, x in zip(box.actuators, found["lengths"])},
                     "points": len(points), "direct_solves": solves, "evaluations": evaluations,
                     "seconds": seconds})
    return pd.DataFrame(rows)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("placements", type=Path, help="results folder of the study judged")
    parser.add_argument("study", type=Path, help="the refined study file")
    parser.add_argument("refined", type=Path, help="its results folder")
    parser.add_argument("--starts", type=int, default=4, help="maximizations per u")
    parser.add_argument("--output", type=Path, required=True, help="CSV file written")
    args = parser.parse_args(argv)
    study = load_study(args.study)
    table = judge(study, best_placements(args.placements),
                  refined_points(args.refined, study.configurations.box.actuators,
                                 study.model.units.length), args.starts)
    write_csv(args.output, table)
    print(table[["u", "links", "promised", "worst_found"]].to_string(index=False))
    return 0


if __name__ == "__main__":
    sys.exit(main())
