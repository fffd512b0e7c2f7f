"""Phase 2 of a campaign: the scenario set, one quadratic form per configuration.

Per configuration, one factorization of K (eq 1) and the form (Φ, g, 2V) of the objective
over the candidate rods (:mod:`placement.search.scenarios`), in parallel (joblib), in chunks
of :data:`CHUNK` configurations, each saved in the checkpoint as soon as it and those before
it are done. The force bounds of the candidates (the study's and the model's limits at each
configuration's rod lengths) are cheap and made again on resume. With limits and random load
sets a chunk also keeps each random set's Gram matrices (``gram<l>``), of which the
objective's Monte Carlo realizations are made (:mod:`placement.search.realizations`; the
sample: the study's ``[monte_carlo]`` table, :func:`monte_carlo_sample`).
"""

from __future__ import annotations

import warnings
from dataclasses import replace

import numpy as np

from placement import parallel
from placement.campaign.phases.configurations import SolvedConfigurations
from placement.campaign.study.types import Study
from placement.search.lazy import LazyPhi
from placement.search.realizations import MonteCarlo
from placement.search.scenarios import (
    ScenarioSet,
    ScenarioStorageWarning,
    build_scenarios,
    candidate_bounds,
    column_layout,
)

#: configurations per precompute chunk (one checkpoint file each; fixed, so that a run
#: resumed with another n_jobs finds the same chunks)
CHUNK = 8


def monte_carlo_sample(study: Study) -> MonteCarlo:
    """The sample of the objective's Monte Carlo estimate (limits with random load sets):
    the study's ``[monte_carlo]`` ``samples`` and ``seed`` (default: the study's seed)."""
    return MonteCarlo(study.monte_carlo["samples"], study.monte_carlo.get("seed", study.seed))


def _sampled(study: Study, layout) -> bool:
    """Whether the study's objective is a Monte Carlo estimate: a candidate with a limit and
    a random load set (the scenario set keeps the Gram matrices of the random sets)."""
    return any(layout) and study.limits.resolved.limited(study.candidates)


def _chunk_forms(names: tuple, model, coords: np.ndarray, candidates: tuple, load_sets: tuple,
                 objective: str, storage: str, grams: bool = False) -> dict:
    """Phi (dense) or its diagonal (lazy), g, twoV of a chunk of configurations (node
    coordinates ``coords``), stacked; one task, so that the model is shipped once per chunk.
    Load sets are evaluated at each configuration's geometry (self-weight follows the
    actuator lengths). ``grams``: with ``gram<l>`` (n, 1+w, 1+w) of every random set l."""
    s = build_scenarios(model, {n: model.with_coords(x) for n, x in zip(names, coords)},
                        loads={ls.name: dict(ls.cases) for ls in load_sets},
                        objective=objective, candidates=list(candidates), n_jobs=1,
                        storage=storage, cache_bytes=0, grams=grams)
    out = {"Phi": s.diagonal() if s.lazy else s.Phi, "g": s.g, "twoV": s.twoV}
    if grams:
        out.update({f"gram{l}": x for l, x in enumerate(s.column_gram) if x is not None})
    return out


def _chunk_arrays(n: int, c: int, L: int, C: int, storage: str, grams=()) -> dict:
    """The arrays of a saved chunk of ``n`` configurations (``L`` load sets, ``C`` load
    columns: a random set has its error columns beside its mean): dtype and shape of each;
    ``grams``: the error columns w of each load set whose Gram matrices it keeps."""
    out = {"Phi": ("f8", (n, c, c) if storage == "dense" else (n, c)), "g": ("f8", (n, C, c)),
           "twoV": ("f8", (n, L))}
    out.update({f"gram{l}": ("f8", (n, 1 + w, 1 + w)) for l, w in enumerate(grams) if w})
    return out


def precompute(study: Study, configs: SolvedConfigurations, ckpt, n_jobs, bar,
               tag: str = "", storage: str | None = None) -> ScenarioSet:
    """The scenario set: each chunk of :data:`CHUNK` configurations missing from the
    checkpoint (or damaged there) is one task, all of them in one parallel call; a chunk is
    saved as soon as it and those before it are done. ``tag`` is appended to the chunks'
    checkpoint names (the configurations a refinement round adds); ``storage`` overrides the
    form of Φ the study decided (``study.storage``, whose note, if any, is given here as a
    :class:`ScenarioStorageWarning`)."""
    if storage is None and study.storage_note is not None:
        warnings.warn(ScenarioStorageWarning(study.storage_note), stacklevel=2)
    model = study.model
    M = len(configs.names)
    candidates = tuple(model.rod_ids[i] for i in study.candidates)
    layout = column_layout(model, {ls.name: dict(ls.cases) for ls in study.loads},
                           study.objective)
    L = len(study.loads)
    grams = _sampled(study, layout)
    storage = storage or study.storage
    chunks = [slice(start, min(start + CHUNK, M)) for start in range(0, M, CHUNK)]
    prefix = ("precompute" if storage == "dense" else "precompute_lazy") + tag  # auto may differ
    names = [f"{prefix}_{k:04d}" for k in range(len(chunks))]
    saved = [ckpt.recall_npz(name, _chunk_arrays(s.stop - s.start, len(candidates), L,
                                                 L + sum(layout), storage,
                                                 layout if grams else ()))
             for name, s in zip(names, chunks)]     # a damaged chunk is None: computed again
    computed = parallel.parallel_imap(
        _chunk_forms, [(configs.names[s], model, configs.coords[s], candidates, study.loads,
                        study.objective, storage, grams)
                       for s, d in zip(chunks, saved) if d is None],
        n_jobs=n_jobs)
    parts = []
    with bar(M, "precompute") as progress:
        for s, name, d in zip(chunks, names, saved):
            if d is None:
                d = next(computed)
                ckpt.save_npz(name, **d)
            parts.append(d)
            progress.update(s.stop - s.start)
    rods = np.asarray(study.candidates, dtype=np.intp)
    Phi = np.concatenate([p["Phi"] for p in parts])
    models = [model.with_coords(x) for x in configs.coords]
    if storage == "lazy":
        Phi = LazyPhi(models, rods, study.objective, Phi)
    return ScenarioSet(objective=study.objective, Phi=Phi,
                       g=np.concatenate([p["g"] for p in parts]),
                       twoV=np.concatenate([p["twoV"] for p in parts]),
                       configurations=configs.names, loads=tuple(l.name for l in study.loads),
                       candidates=candidates, rod_indices=rods,
                       components=tuple(model.component[i] for i in rods), source=model.source,
                       error_columns=layout if any(layout) else None,
                       bounds=candidate_bounds(models, rods, study.limits.resolved),
                       column_gram=(tuple(np.concatenate([p[f"gram{l}"] for p in parts])
                                          if w else None for l, w in enumerate(layout))
                                    if grams else None),
                       monte_carlo=monte_carlo_sample(study) if grams else None)


def joined(study: Study, first: ScenarioSet, then: ScenarioSet, coords: np.ndarray) -> ScenarioSet:
    """The scenario set of ``first``'s configurations followed by ``then``'s (same storage);
    ``coords`` (M, n, dim): the full-model coordinates of all of them, in that order (a lazy
    set computes its columns from them)."""
    diagonal = np.concatenate([first.diagonal(), then.diagonal()])
    Phi = (LazyPhi([study.model.with_coords(x) for x in coords], first.rod_indices,
                   study.objective, diagonal) if first.lazy
           else np.concatenate([first.Phi, then.Phi]))
    bounds = None if first.bounds is None else np.concatenate([first.bounds, then.bounds])
    gram = (None if first.column_gram is None else
            tuple(None if a is None else np.concatenate([a, b])
                  for a, b in zip(first.column_gram, then.column_gram)))
    return replace(first, Phi=Phi, g=np.concatenate([first.g, then.g]),
                   twoV=np.concatenate([first.twoV, then.twoV]), bounds=bounds,
                   column_gram=gram, configurations=first.configurations + then.configurations)
