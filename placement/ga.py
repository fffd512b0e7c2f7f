"""Genetic search for placements with pygad, resumable value for value.

A chromosome is u distinct candidate positions, kept sorted (a canonical set). pygad does
parent selection (tournament) and crossover (uniform by default); mutation is ours: each
gene is replaced with probability ``mutation`` by a random candidate, then every row is
*repaired* — a gene that repeats an earlier one or exceeds a component quota is replaced by
a random allowed candidate — so no evaluated placement ever repeats a rod (pygad's
``allow_duplicate_genes=False`` is not a guarantee). The whole population is one batched
objective call (``fitness_batch_size`` = population; fitness = −max_s β_s, eq 27). The best
``elitism`` placements survive each generation. The run stops after ``generations``, after
``stall`` generations without improvement, or when the objective reaches ``target``.

Checkpoint/resume: everything a run needs is in :class:`GAState` — population, fitness,
generation, both pygad generator states (numpy ``RandomState`` and Python ``random``), the
best set, the stall count and the history — as plain arrays (:meth:`GAState.to_arrays`).
:meth:`GeneticSearch.advance` builds a fresh ``pygad.GA`` from a state, restores the
generators and runs on, so stopping after G generations and continuing from the saved state
gives exactly the uninterrupted run. Nothing relies on pickling pygad objects.

:func:`run_ga` is the ``"ga"`` method of :func:`placement.search.search`: optionally several
starts in parallel (seeds from ``SeedSequence(seed).spawn(starts)``) and an exchange polish of
the best set.
"""

from __future__ import annotations

import random
import time
from dataclasses import dataclass, replace

import numpy as np
import pandas as pd
import pygad

from .baselines import exchange
from .parallel import parallel_map
from .scenarios import PlacementError
from .search import Problem, SearchResult, make_result, random_integers

DEFAULTS = {"population": 60, "generations": 150, "parents": None, "elitism": 2,
            "tournament": 3, "crossover": "uniform", "mutation": None, "stall": 40,
            "target": None}
CROSSOVERS = ("uniform", "single_point", "two_points", "scattered")
_HISTORY = ("generation", "best", "mean", "evaluations")


def evaluation_budget(population: int = DEFAULTS["population"],
                      generations: int = DEFAULTS["generations"]) -> int:
    """Largest number of placements one GA start evaluates: population × (generations + 1)."""
    return int(population) * (int(generations) + 1)


@dataclass(frozen=True, eq=False)
class GAState:
    """Complete state of a GA run after ``generation`` generations (plain arrays).

    ``population`` (P, u) sorted rows, ``fitness`` (P,) = −objective; ``numpy_state`` /
    ``python_state``: pygad's generators; ``best`` (u,), ``best_value``; ``stall``:
    generations since the last improvement; ``evaluations`` / ``scenario_evaluations`` so
    far; ``history`` (n, 4): generation, best, population mean, evaluations; ``message``:
    why the run stopped ("" while it can go on).
    """

    generation: int
    population: np.ndarray
    fitness: np.ndarray
    numpy_state: dict
    python_state: tuple
    best: np.ndarray
    best_value: float
    stall: int
    evaluations: int
    scenario_evaluations: int
    history: np.ndarray
    message: str = ""

    @property
    def done(self) -> bool:
        return bool(self.message)

    def history_frame(self) -> pd.DataFrame:
        frame = pd.DataFrame(self.history, columns=list(_HISTORY))
        return frame.astype({"generation": int, "evaluations": int})

    def to_arrays(self) -> dict[str, np.ndarray]:
        """The state as named numpy arrays (for ``numpy.savez``; exact round trip)."""
        version, mt, gauss = self.python_state
        return {
            "generation": np.array(self.generation), "population": self.population,
            "fitness": self.fitness,
            "numpy_key": self.numpy_state["state"]["key"],
            "numpy_pos": np.array(self.numpy_state["state"]["pos"]),
            "numpy_has_gauss": np.array(self.numpy_state["has_gauss"]),
            "numpy_gauss": np.array(self.numpy_state["gauss"]),
            "python_version": np.array(version), "python_mt": np.array(mt, dtype=np.uint64),
            "python_gauss": np.array(np.nan if gauss is None else gauss),
            "best": self.best, "best_value": np.array(self.best_value),
            "stall": np.array(self.stall), "evaluations": np.array(self.evaluations),
            "scenario_evaluations": np.array(self.scenario_evaluations),
            "history": self.history, "message": np.array(self.message),
        }

    @classmethod
    def from_arrays(cls, d) -> "GAState":
        gauss = float(d["python_gauss"])
        return cls(
            generation=int(d["generation"]), population=np.array(d["population"], dtype=np.intp),
            fitness=np.array(d["fitness"], dtype=float),
            numpy_state={"bit_generator": "MT19937",
                         "state": {"key": np.array(d["numpy_key"], dtype=np.uint32),
                                   "pos": int(d["numpy_pos"])},
                         "has_gauss": int(d["numpy_has_gauss"]), "gauss": float(d["numpy_gauss"])},
            python_state=(int(d["python_version"]), tuple(int(x) for x in d["python_mt"]),
                          None if np.isnan(gauss) else gauss),
            best=np.array(d["best"], dtype=np.intp), best_value=float(d["best_value"]),
            stall=int(d["stall"]), evaluations=int(d["evaluations"]),
            scenario_evaluations=int(d["scenario_evaluations"]),
            history=np.array(d["history"], dtype=float), message=str(d["message"]))


class GeneticSearch:
    """The GA driver for one problem; ``start`` a run from a seed, ``advance`` it.

    Options (see the module docstring): ``population``, ``generations``, ``parents``
    (mating pool, default population/2), ``elitism``, ``tournament`` (K), ``crossover``
    (a pygad name: uniform, single_point, two_points, scattered), ``mutation`` (per-gene
    probability, default 1/u), ``stall``, ``target``; ``on_batch``: called with every
    evaluated batch (P, u) of placements (for tests and logging).
    """

    def __init__(self, problem: Problem, population=DEFAULTS["population"],
                 generations=DEFAULTS["generations"], parents=DEFAULTS["parents"],
                 elitism=DEFAULTS["elitism"], tournament=DEFAULTS["tournament"],
                 crossover=DEFAULTS["crossover"], mutation=DEFAULTS["mutation"],
                 stall=DEFAULTS["stall"], target=DEFAULTS["target"], on_batch=None):
        self.problem = problem
        self.population = _positive(population, "population", 2)
        self.generations = _positive(generations, "generations", 0)
        self.parents = _positive(self.population // 2 if parents is None else parents, "parents", 1)
        self.elitism = _positive(elitism, "elitism", 0)
        self.tournament = _positive(tournament, "tournament", 1)
        self.stall = None if stall is None else _positive(stall, "stall", 1)
        self.target = None if target is None else float(target)
        self.mutation = 1.0 / problem.u if mutation is None else float(mutation)
        if crossover not in CROSSOVERS:
            raise PlacementError(f"unknown crossover {crossover!r} (use {', '.join(CROSSOVERS)})")
        if not 0.0 <= self.mutation <= 1.0:
            raise PlacementError(f"mutation probability must lie in [0, 1], got {mutation!r}")
        if self.parents > self.population or self.elitism >= self.population:
            raise PlacementError(f"parents ({self.parents}) and elitism ({self.elitism}) must be "
                                 f"smaller than the population ({self.population})")
        self.crossover = crossover
        self.on_batch = on_batch
        self.objective = problem.objective()

    # -- runs ----------------------------------------------------------------------------
    def start(self, seed) -> GAState:
        """Generation 0: a random feasible population (evaluated) and fresh generators."""
        seq = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
        rng = np.random.default_rng(seq)
        population = self.problem.random_placements(self.population, rng)
        seed32 = int(rng.integers(2**32))
        fitness = -self._evaluate(population)
        best = int(np.argmax(fitness))
        state = GAState(generation=0, population=population, fitness=fitness,
                        numpy_state=np.random.RandomState(seed32).get_state(legacy=False),
                        python_state=random.Random(seed32).getstate(),
                        best=population[best].copy(), best_value=float(-fitness[best]), stall=0,
                        evaluations=self.objective.evaluations,
                        scenario_evaluations=self.objective.scenario_evaluations,
                        history=np.array([[0, -fitness[best], -fitness.mean(),
                                           self.objective.evaluations]], dtype=float))
        return replace(state, message=self._stop_reason(state))

    def advance(self, state: GAState, generations: int | None = None) -> GAState:
        """Run up to ``generations`` more generations (default: to the end) from ``state``.

        ``state`` is not modified; the returned state can be saved and advanced again.
        """
        if state.done:
            return state
        left = self.generations - state.generation
        n = left if generations is None else min(int(generations), left)
        if n <= 0:
            return state
        self.objective.evaluations = state.evaluations
        self.objective.scenario_evaluations = state.scenario_evaluations
        run = _Run(self, state)
        ga = pygad.GA(num_generations=n, num_parents_mating=self.parents,
                      fitness_func=run.fitness, fitness_batch_size=self.population,
                      initial_population=state.population.copy(), gene_type=int,
                      parent_selection_type="tournament", K_tournament=self.tournament,
                      keep_elitism=self.elitism, crossover_type=self.crossover,
                      mutation_type=run.mutate, on_generation=run.on_generation,
                      allow_duplicate_genes=True, suppress_warnings=True, random_seed=0)
        ga.numpy_random_generator.set_state(state.numpy_state)
        ga.python_random_generator.setstate(state.python_state)
        ga.run()
        return run.state

    def run(self, seed) -> GAState:
        """``start`` then ``advance`` to the end."""
        return self.advance(self.start(seed))

    # -- pieces --------------------------------------------------------------------------
    def _evaluate(self, X: np.ndarray) -> np.ndarray:
        if self.on_batch is not None:
            self.on_batch(X.copy())
        return self.objective(X)

    def _stop_reason(self, state: GAState) -> str:
        if self.target is not None and state.best_value <= self.target:
            return f"target {self.target:g} reached"
        if self.stall is not None and state.stall >= self.stall:
            return f"no improvement in {self.stall} generations"
        if state.generation >= self.generations:
            return f"{self.generations} generations done"
        return ""


class _Run:
    """The callbacks of one pygad run, collecting the state after every generation."""

    def __init__(self, search: GeneticSearch, state: GAState):
        self.search = search
        self.state = state
        self.pending = state        # the first fitness call is the saved population

    def fitness(self, ga, solutions, indices):
        X = np.asarray(solutions, dtype=np.intp)
        if self.pending is not None:
            saved, self.pending = self.pending, None
            if np.array_equal(X, saved.population[indices]):
                return saved.fitness[indices]
        return -self.search._evaluate(X)

    def mutate(self, offspring, ga):
        rng = ga.numpy_random_generator
        X = np.asarray(offspring, dtype=np.intp).copy()
        hit = rng.random(X.shape) < self.search.mutation
        X[hit] = random_integers(rng, self.search.problem.n_candidates, size=int(hit.sum()))
        return self.search.problem.repair(X, rng)

    def on_generation(self, ga):
        s, search = self.state, self.search
        population = np.asarray(ga.population, dtype=np.intp).copy()
        fitness = np.asarray(ga.last_generation_fitness, dtype=float).copy()
        k = int(np.argmax(fitness))
        better = -fitness[k] < s.best_value
        best = population[k].copy() if better else s.best
        best_value = float(-fitness[k]) if better else s.best_value
        ev = search.objective.evaluations
        row = [[s.generation + 1, best_value, -fitness.mean(), ev]]
        state = GAState(generation=s.generation + 1, population=population, fitness=fitness,
                        numpy_state=ga.numpy_random_generator.get_state(legacy=False),
                        python_state=ga.python_random_generator.getstate(), best=best,
                        best_value=best_value, stall=0 if better else s.stall + 1,
                        evaluations=ev, scenario_evaluations=search.objective.scenario_evaluations,
                        history=np.vstack([s.history, row]))
        self.state = replace(state, message=search._stop_reason(state))
        return "stop" if self.state.done else None


def _positive(value, name: str, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise PlacementError(f"GA option {name} must be an integer ≥ {minimum}, got {value!r}")
    return int(value)


def _ga_start(problem: Problem, options: dict, seed: np.random.SeedSequence) -> GAState:
    """One complete GA start (a joblib task)."""
    return GeneticSearch(problem, **options).run(seed)


def run_ga(problem: Problem, seed=None, n_jobs=None, starts: int = 1, polish: bool = True,
           population=DEFAULTS["population"], generations=DEFAULTS["generations"],
           parents=DEFAULTS["parents"], elitism=DEFAULTS["elitism"],
           tournament=DEFAULTS["tournament"], crossover=DEFAULTS["crossover"],
           mutation=DEFAULTS["mutation"], stall=DEFAULTS["stall"], target=DEFAULTS["target"],
           on_batch=None) -> SearchResult:
    """The ``"ga"`` method: ``starts`` independent runs (in parallel), best of them, polished.

    ``polish``: exchange descent from the best set (its evaluations are counted).
    ``on_batch`` works with one start or ``n_jobs=1`` (a callback does not cross processes).
    ``info``: ``starts``, ``best_per_start``, ``generations`` per start, ``stop`` reasons,
    ``polish_gain``, ``seed_entropy``.
    """
    started = time.perf_counter()
    starts = _positive(starts, "starts", 1)
    options = dict(population=population, generations=generations, parents=parents,
                   elitism=elitism, tournament=tournament, crossover=crossover,
                   mutation=mutation, stall=stall, target=target)
    GeneticSearch(problem, **options)          # validate the options before any work
    seq = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
    seeds = seq.spawn(starts)
    if on_batch is not None:
        states = [GeneticSearch(problem, on_batch=on_batch, **options).run(s) for s in seeds]
    else:
        states = parallel_map(_ga_start, [(problem, options, s) for s in seeds], n_jobs=n_jobs)
    values = [s.best_value for s in states]
    winner = states[int(np.argmin(values))]
    objective = problem.objective()
    objective.evaluations = sum(s.evaluations for s in states)
    objective.scenario_evaluations = sum(s.scenario_evaluations for s in states)
    frames = []
    for i, s in enumerate(states):
        frame = s.history_frame().rename(columns={"generation": "iteration"})
        frame.insert(0, "start", i)
        frames.append(frame)
    best, value = winner.best, winner.best_value
    if polish:
        best, value, _ = exchange(problem, objective, best, value)
    info = {"starts": starts, "best_per_start": values,
            "generations": [s.generation for s in states], "stop": [s.message for s in states],
            "ga_objective": winner.best_value, "polish_gain": winner.best_value - value,
            "seed_entropy": seq.entropy}
    return make_result(problem, "ga", best, objective, started, pd.concat(frames, ignore_index=True),
                       info=info, message=winner.message)
