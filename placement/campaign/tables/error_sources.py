"""The tables of the error sources: ``failures.csv`` (each result with each link lost) and
``random_errors.csv`` (each random load set's closed form beside its Monte Carlo estimate).

``failures.csv`` — per result, one row with every link working (``lost`` empty) and one row
per link lost (it becomes a passive rod): the aggregate objective (of the study's measure) and
its worst scenario; with force or stroke limits the links left keep their bounds (each row a
bounded correction). Under ``robust = "one-failure"`` the result's objective is the largest
of its lost rows.

``random_errors.csv`` — per result and random load set, at the configuration where that set's
β (links intact) is largest: the closed-form β = E[v]/E[V] (``beta``), a seeded Monte Carlo
estimate of the same ratio (``mc_beta``, ``mc_standard_error``) from ``mc_samples``
realizations corrected by the direct formulas (:func:`vgtcore.correction.random_errors.monte_carlo`,
seed ``SeedSequence([seed, u, load set index])``), and the ``quantile`` of the residual v of
those realizations (``residual_quantile``, J for energy) and of their own ratios v/V
(``beta_quantile``); ``errors`` independent errors, ``columns`` error columns kept. With force
or stroke limits a random set's β has no closed form: ``beta`` is then the objective's own
Monte Carlo estimate (``estimate`` = ``monte carlo``, ``beta_standard_error``; the sample of
the scenario set, :mod:`placement.search.realizations`), ``beta_unbounded`` the closed form
without limits, and ``mc_beta`` an independent estimate (other realizations, each corrected
by the direct formulas with the limits).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from placement.search import Problem
from placement.search.objective.batched import KERNEL
from placement.search.objective.sampled import standard_errors
from vgtcore.correction.load_columns import load_columns
from vgtcore.correction.random_errors import expected_correction, monte_carlo
from vgtcore.statics import Statics


def failure_table(study, scenarios, results) -> tuple[pd.DataFrame, dict]:
    """(failures.csv, {id(result): {"intact", "lost": {link: value}}} for summary.json)."""
    labels = scenarios.labels
    rows, per = [], {}
    for r in results:
        objective = Problem(scenarios, r.u, study.aggregate, measure=study.measure).objective()
        intact, intact_worst, lost, worst = objective.failure_values(r.positions)
        links = [scenarios.candidates[p] for p in r.positions]
        entries = [("", intact, intact_worst)]
        entries += [(link, float(v), int(w)) for link, v, w in zip(links, lost, worst)]
        for link, value, w in entries:
            rows.append({"method": r.method, "u": r.u, "lost": link, "objective": value,
                         "worst_configuration": labels[w][0], "worst_load_set": labels[w][1]})
        per[id(r)] = {"intact": entries[0][1], "lost": {e[0]: e[1] for e in entries[1:]}}
    return pd.DataFrame(rows), per


def random_table(study, configs, scenarios, results) -> tuple[pd.DataFrame, dict]:
    """(random_errors.csv, {id(result): [rows]} for summary.json); empty without random sets."""
    model = study.model
    sets = [l for l, w in enumerate(scenarios.error_columns or ()) if w]
    rows, per, factored = [], {}, {}
    sampled = scenarios.sampled
    limits = study.limits.resolved if sampled else None
    for r in results:
        problem = Problem(scenarios, r.u, study.aggregate)
        beta = problem.objective().beta(r.positions[None, :], intact=True)[0]   # (M, L)
        if sampled:
            se = standard_errors(problem.objective(), r.positions[None, :], KERNEL)[0][0]
        links = [scenarios.candidates[p] for p in r.positions]
        per[id(r)] = []
        for l in sets:
            m = int(np.argmax(beta[:, l]))
            if m not in factored:
                factored[m] = Statics(model.with_coords(configs.coords[m]))
            seed = np.random.SeedSequence([study.seed, r.u, l])
            mc = monte_carlo(factored[m], study.loads[l].cases, links, study.objective,
                             samples=study.monte_carlo["samples"], seed=seed,
                             quantile=study.monte_carlo["quantile"], limits=limits)
            row = {"method": r.method, "u": r.u, "load_set": scenarios.loads[l],
                   "configuration": scenarios.configurations[m], "beta": float(beta[m, l]),
                   "mc_beta": mc.beta, "mc_standard_error": mc.standard_error,
                   "mc_samples": mc.samples, "quantile": mc.quantile,
                   "residual_quantile": mc.residual_quantile, "beta_quantile": mc.beta_quantile,
                   "errors": load_columns(model, study.loads[l].cases).n_errors,
                   "columns": int(scenarios.error_columns[l])}
            if sampled:
                row.update(estimate="monte carlo", beta_standard_error=float(se[m, l]),
                           beta_unbounded=expected_correction(
                               factored[m], study.loads[l].cases, links, study.objective).beta)
            rows.append(row)
            per[id(r)].append({k: v for k, v in row.items() if k not in ("method", "u")})
    return pd.DataFrame(rows), per
