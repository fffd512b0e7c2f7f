"""Throughput of the bounded correction (:func:`vgtcore.correction.bounded.box_qp`) against the unbounded
batched solve, on VGT placements × scenarios.

Run from anywhere: ``python studies/benchmarks/bounded_throughput.py [--batch 60000]``; writes
``results/benchmarks/bounded_throughput.csv``.

Data: the 12 configurations of ``studies/models/vgt4.toml``
(:func:`vgtexamples.models.vgt4_configurations`) × its 3 load sets = 36 scenarios, the energy
objective (eqs 22-27) over the 93 rods of kind "rod": per configuration the
:class:`~vgtcore.correction.influence.QuadraticForm` ``(Φ, g, 2V)``. For u = 4 and 8 links, random
placements (u distinct candidates each) are paired with every scenario until the batch holds
``--batch`` (placement, scenario) items: ``A = Φ_SS`` (batch, u, u), ``b = g_S`` (batch, u).

* unbounded: ``np.linalg.solve(A, −b)`` (LAPACK ``gesv`` per item, the whole batch in one
  call) — ``f = −Φ_SS⁻¹ g_S`` of eq 25 (no placement here has dependent links);
* bounded: ``box_qp(A, b, c)`` with one force capacity c (N) for every link, chosen as a
  quantile of the unbounded optimum's largest |f_j| per item, so that a chosen share of the
  items has a bound that binds (``share_bound_active``: the measured share of items with an
  active bound in the result); ``c = inf`` is the row with share 0.

Both are timed in the same run, taking turns, the best of ``--repeat`` (default 5) calls
each after a warm-up round; rates are items (placement × scenario pairs) per second and
``ratio`` is
``unbounded_per_s / bounded_per_s`` (how many times slower the bounded solve is; the target
is ≤ 5). Printed, not written: the largest relative KKT residual, the passes and the
fallback count of the bounded results, and at c = inf the largest relative difference of the
forces from the unbounded solve.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import pandas as pd

from placement.campaign.folder.outputs import write_csv
from vgtcore import Influence, Statics
from vgtcore.correction.bounded import box_qp
from vgtexamples.models import vgt4_configurations

ROOT = Path(__file__).resolve().parents[2]
OUT = ROOT / "results" / "benchmarks" / "bounded_throughput.csv"
LINKS = (4, 8)
SHARES = (0.0, 0.1, 0.3, 0.6, 0.9)          # target share of items with a binding bound


def scenario_forms():
    """(Φ (M, c, c), g (M, L, c)) of the VGT energy objective over the rods of kind "rod"."""
    full, models = vgt4_configurations()
    candidates = full.rods_of_kind("rod")
    forms = [Influence(Statics(model), candidates).energy_form for model in models.values()]
    return np.stack([f.Phi for f in forms]), np.stack([f.g for f in forms])


def batch_items(Phi, g, u: int, batch: int, rng):
    """A (batch, u, u), b (batch, u): random placements × every scenario, placement-major."""
    M, L, c = g.shape
    P = -(-batch // (M * L))
    X = np.sort(np.argsort(rng.random((P, c)), axis=1)[:, :u], axis=1)       # (P, u)
    A = Phi[:, X[:, :, None], X[:, None, :]]                                   # (M, P, u, u)
    A = np.broadcast_to(A[:, :, None], (M, P, L, u, u)).transpose(1, 0, 2, 3, 4)
    b = g[:, :, X].transpose(2, 0, 1, 3)                                       # (P, M, L, u)
    return (np.ascontiguousarray(A.reshape(-1, u, u)[:batch]),
            np.ascontiguousarray(b.reshape(-1, u)[:batch]))


def best_times(fns, repeat: int):
    """Best time of each function over ``repeat`` rounds, the functions taking turns within
    a round (so that a change of machine load hits them alike); one warm-up round first."""
    best, outs = [np.inf] * len(fns), [None] * len(fns)
    for k in range(repeat + 1):
        for i, fn in enumerate(fns):
            t = time.perf_counter()
            outs[i] = fn()
            if k:
                best[i] = min(best[i], time.perf_counter() - t)
    return best, outs


def main(batch: int = 60_000, repeat: int = 5) -> pd.DataFrame:
    Phi, g = scenario_forms()
    rng = np.random.default_rng(2024)
    rows = []
    for u in LINKS:
        A, b = batch_items(Phi, g, u, batch, rng)
        f_unb = np.linalg.solve(A, -b[..., None])[..., 0]
        largest = np.abs(f_unb).max(axis=1)
        for share in SHARES:
            c = np.inf if share == 0 else float(np.quantile(largest, 1.0 - share))
            (t_unb, t_bnd), (_, res) = best_times(
                [lambda A=A, b=b: np.linalg.solve(A, -b[..., None])[..., 0],
                 lambda A=A, b=b, c=c: box_qp(A, b, c)], repeat)
            measured = float((res.active != 0).any(axis=1).mean())
            rows.append({"u": u, "batch": batch, "bounded_per_s": batch / t_bnd,
                         "unbounded_per_s": batch / t_unb, "ratio": t_bnd / t_unb,
                         "share_bound_active": measured})
            extra = ""
            if share == 0:
                diff = np.abs(res.forces - f_unb).max(axis=1) / largest
                extra = f", max |f − f_unbounded| / |f| {diff.max():.1e}"
            print(f"u = {u}, c = {c:9.4g} N: bounded {batch / t_bnd:10.4g} /s, unbounded "
                  f"{batch / t_unb:10.4g} /s, ratio {t_bnd / t_unb:5.2f}, share active "
                  f"{measured:.3f}; max KKT {res.kkt.max():.1e}, passes {res.passes}, "
                  f"fallback {res.fallback}{extra}")
    frame = pd.DataFrame(rows)
    write_csv(OUT, frame)
    print(f"wrote {OUT.relative_to(ROOT)}")
    return frame


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch", type=int, default=60_000, help="items per batch")
    parser.add_argument("--repeat", type=int, default=5, help="timed calls (best is kept)")
    args = parser.parse_args()
    main(args.batch, args.repeat)
