"""Twelve placed configurations of the four-component VGT, shared by benchmarks and tests.

The direct position problem (eqs 40-59) on ``studies/models/vgt4_reduced.toml``: nominal,
each actuator alone at its min and at its max stroke, all at min, and two mixed settings;
the full model ``vgt4.toml`` is then placed from each by its components' rigid transforms.
"""

from pathlib import Path

from vgtcore import load_model
from vgtcore.position import solve_direct
from vgtcore.reduced import ReducedPair

MODELS = Path(__file__).resolve().parents[1] / "models"


def vgt4_configurations():
    """``(full model, {name: full model at that configuration})``."""
    full = load_model(MODELS / "vgt4.toml")
    reduced = load_model(MODELS / "vgt4_reduced.toml")
    pair = ReducedPair(full, reduced)
    acts = [reduced.rod_ids[i] for i in reduced.rods_of_kind("actuator")]
    ends = {a: (reduced.min_length[reduced.rod_index(a)], reduced.max_length[reduced.rod_index(a)])
            for a in acts}
    settings = {"nominal": {}}
    for a in acts:
        settings[f"{a}_min"] = {a: ends[a][0]}
        settings[f"{a}_max"] = {a: ends[a][1]}
    settings["all_min"] = {a: ends[a][0] for a in acts}
    settings["a12_max_a34_min"] = {a: ends[a][0 if a in ("a3", "a4") else 1] for a in acts}
    settings["a12_min_a34_max"] = {a: ends[a][1 if a in ("a3", "a4") else 0] for a in acts}
    return full, {name: pair.place(solve_direct(reduced, s).x).model for name, s in settings.items()}
