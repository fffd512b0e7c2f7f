"""Fig. 7 of the paper: move P through 12 positions by the inverse problem in succession.

Reads studies/models/fig7.toml and the positions in studies/models/fig7_trajectory.csv
(a circle of radius 0.3 m through the start point, back to the start), solves the inverse
position problem position after position (each warm-started from the last, eqs 60-79) and
writes results/fig7/actuators.csv (actuator lengths and Newton iterations per position,
Fig. 7b) and results/fig7/actuators.png. Run from the repository root:

    python studies/fig7_trajectory.py [--tol 1e-10]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import pandas as pd
from matplotlib.collections import LineCollection

from vgtcore import load_model
from vgtcore.position import solve_inverse_sequence

ROOT = Path(__file__).resolve().parents[1]


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tol", type=float, default=1e-10, help="eq-79 tolerance")
    parser.add_argument("--out", type=Path, default=ROOT / "results" / "fig7")
    args = parser.parse_args(argv)

    model = load_model(ROOT / "studies" / "models" / "fig7.toml")
    path = pd.read_csv(ROOT / "studies" / "models" / "fig7_trajectory.csv")
    targets = [{"P": [x, y]} for x, y in zip(path.x, path.y)]
    seq = solve_inverse_sequence(model, targets, tol=args.tol)

    actuators = [model.rod_ids[i] for i in model.rods_of_kind("actuator")]
    P0 = model.coords[model.node_index("P")]
    rows = [{"step": 0, "Px": P0[0], "Py": P0[1], "iterations": 0,
             **{a: model.lengths[model.rod_index(a)] for a in actuators}}]
    rows += [{"step": int(s), "Px": x, "Py": y, "iterations": r.nit, **r.actuator_lengths}
             for s, x, y, r in zip(path.step, path.x, path.y, seq.steps)]
    table = pd.DataFrame(rows)
    args.out.mkdir(parents=True, exist_ok=True)
    table.to_csv(args.out / "actuators.csv", index=False, float_format="%.9g")

    fig, (ax0, ax1) = plt.subplots(1, 2, figsize=(11, 4.5))
    shown = [(0, model.coords)] + [(j + 1, seq.steps[j].x) for j in (2, 5, 8)]
    for (step, X), color in zip(shown, ["black", "tab:blue", "tab:green", "tab:purple"]):
        ax0.add_collection(LineCollection(X[model.rod_nodes], colors=color, lw=1.0,
                                          label=f"position {step}"))
    ax0.plot(table.Px, table.Py, "o-", color="tab:red", ms=4, label="P (12 positions)")
    ax0.set_aspect("equal")
    ax0.set_title("Fig. 7a: the VGT at four positions, and the path of P")
    ax0.autoscale()
    ax0.legend(loc="lower right", fontsize=8)
    for a in actuators:
        ax1.plot(table.step, table[a], "o-", label=a)
    ax1.set_xlabel("position of P")
    ax1.set_ylabel("actuator length (m)")
    ax1.set_title(f"Fig. 7b: actuator movements ({seq.total_nit} iterations in all)")
    ax1.legend()
    fig.tight_layout()
    fig.savefig(args.out / "actuators.png", dpi=120)
    print(f"{len(seq.steps)} positions, iterations per position {list(seq.nit)}, "
          f"total {seq.total_nit} (paper: 45); wrote {args.out / 'actuators.csv'}")


if __name__ == "__main__":
    main()
