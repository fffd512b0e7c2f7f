"""Genetic search for placements with pygad, resumable value for value.

A chromosome is u distinct candidate positions, kept sorted (a canonical set). pygad does
parent selection (tournament) and crossover (uniform by default); mutation is ours: each
gene is replaced with probability ``mutation`` by another candidate, then every row is
*repaired* — a gene that repeats an earlier one or exceeds a component quota is replaced by
a random allowed candidate — so no evaluated placement ever repeats a rod (pygad's
``allow_duplicate_genes=False`` is not a guarantee). The whole population is one batched
objective call (``fitness_batch_size`` = population; fitness = −max_s β_s, eq 27). The best
``elitism`` placements survive each generation. The run stops after ``generations``, after
``stall`` generations without improvement, or when the objective reaches ``target``.

What the GA knows about the structure: the *single-link profile*, ``1 − β_s({j})`` of every
candidate j in every scenario s (eq 27 with one link: ``g_{s,j}² / (Φ_jj 2V_s)`` for the
energy objective), evaluated once per start (c one-link placements, counted in
``evaluations``). Two candidates with close profiles correct the same scenarios by about the
same amounts — in a truss they are neighbours (the next chord panel, the next leg of the
same line) — so the profile gives

* *neighbour moves*: ``neighbours`` (k) nearest candidates of each one (Euclidean distance of
  the profiles). A mutated gene becomes one of its k neighbours with probability ``local``,
  otherwise a candidate drawn at random;
* *biased draws*: the random candidates (initial population and mutation) are drawn with
  probability ∝ (mean profile)^``bias``, mixed with ``UNIFORM_SHARE`` of uniform draws so
  that every candidate stays reachable (``bias=0``: uniform);
* *neighbour descent* (``descent``): whenever a generation improves the best placement, a
  best-improvement exchange over the u·k neighbour moves (one gene for one of its
  neighbours) runs from it until no move improves, and the result takes its place in the
  population. A full exchange costs u·(c − u) evaluations per sweep, this one u·k.

*Elimination seeds* (``seeds``, ``screen``): the profile also ranks the candidates for a
worst-case set — by their best rank in any scenario (:func:`screening_order`). From the first
``screen`` (default 4u) of them, a randomized backward elimination drops one rod at a time —
one of the ``ELIMINATION_CHOICES`` whose removal raises the objective least, at random — down
to u links (monotonicity, eqs 22-27: the pool as a whole is the best any subset of it can
do, and elimination gives up the least at each step, so it sees the interactions of the
links that forward selection cannot), then a best-improvement swap descent within the pool
(u·(P − u) sets a sweep, not u·(c − u)). ``seeds`` such sets, each from the start's own
generator, replace random members of the initial population; the GA then searches all c
candidates from there. One elimination costs Σ_{k=u+1}^{P} k evaluations (subsets larger
than u, counted like placements).

Why these defaults (:class:`GAOptions`; measured by ``studies/benchmarks/ga_vgt_seeds.py`` and
``large_placement.py``): on vgt4 (93 candidates, u = 4, 36 scenarios) the second-best set
is 6e-9 worse than the optimum and two swaps away from it (c2_t6 → c2_t7, c3_t4 → c3_t3,
each a neighbour move), so the plain GA (no neighbour moves, ``stall`` 40) stopped there in
9 of 20 seeds; with neighbour moves one start finds the optimum in 19 of 20 seeds (97 of
seeds 0-99) with a median of 3.8k evaluations (0.13 % of C(93, 4)). In the tuning runs
(100 seeds, ``bias`` 0) ``neighbours`` 8 found it in 92 seeds, 6 in 90 and 12 in 74, and
``stall`` 60 rather than 40 gained a few seeds (92 → 96) for ~20 % more evaluations.
``bias`` 2 matters when most candidates hardly correct anything: on the 1513-rod mast
(u = 8) the median gap to the best value found after 10k evaluations is 2.6e-3 with
``bias`` 2, 2.8e-2 with ``bias`` 0 and 1.4e-2 for the plain GA (all without seeds); on vgt4
it changes the success rate by less than the seed-to-seed noise.

Elimination seeds: the mast has many swap-local optima within 0.3 % (legs of the lowest
bays at different corners; the best two differ by a pair of legs, a two-swap), and without
seeds no GA seed of 0-9 reached the best set (0.9330286) even after 40-80k evaluations.
From the 4u = 32 screened candidates one randomized elimination costs 492 evaluations, the
descent that follows ~400, and 28 of 30 of them end in that set (5 of 30 before the
descent; from the 32 best by mean profile, without the descent, 3 of 20). In the tuning
runs, with ``seeds`` 1, 2, 4 the GA held it after generation 0 in 8, 10, 10 of seeds 0-9
(2.5k, 3.4k, 5.1k evaluations with the profile). The same set is the certified optimum of
the 32 screened candidates (branch-and-bound restricted to them) and no single swap with
any of the 1513 improves it. On vgt4 ``seeds`` 4 finds the optimum in 100 of seeds 0-99
(97 without) for a median of 4.3k rather than 3.8k evaluations.

Checkpoint/resume: everything a run needs is in :class:`GAState` — population, fitness,
generation, both pygad generator states (numpy ``RandomState`` and Python ``random``), the
best set, the stall count and the history — as plain arrays (:meth:`GAState.to_arrays`).
The profile, neighbour table and draw weights are recomputed from the problem (they are
deterministic). :meth:`GeneticSearch.advance` builds a fresh ``pygad.GA`` from a state,
restores the generators and runs on, so stopping after G generations and continuing from the
saved state gives exactly the uninterrupted run. Nothing relies on pickling pygad objects.

:class:`GeneticSearch` is the ``"ga"`` method of :func:`placement.search.search` on the driver
protocol of :mod:`placement.search.driver`: a generation a step, optionally several starts in
parallel (seeds from ``SeedSequence(seed).spawn(starts)``), and in :meth:`GeneticSearch.finish`
an exchange polish of the best set. Its options are :class:`GAOptions`.
"""

from __future__ import annotations

import random
from dataclasses import dataclass, replace

import numpy as np
import pandas as pd
import pygad

from placement.errors import PlacementError
from placement.search.driver import SearchMethod, StartRun
from placement.search.methods.local import exchange, swap_neighbourhood, without_each
from placement.search.options import check_options, option
from placement.search.problem import Problem, random_integers
from placement.search.resources import Demand
from placement.search.result import SearchResult, make_result

#: pool of the elimination seeds when ``screen`` is not given: this many times u candidates
SCREEN_FACTOR = 4
#: an elimination step drops one of this many least harmful rods, at random
ELIMINATION_CHOICES = 2
#: share of the biased random draws that are uniform over all candidates
UNIFORM_SHARE = 0.1
#: rows of the profile distance matrix computed at a time (memory bound of the neighbour table)
DISTANCE_BLOCK = 1024
CROSSOVERS = ("uniform", "single_point", "two_points", "scattered")
_HISTORY = ("generation", "best", "mean", "evaluations")


@dataclass(frozen=True)
class GAOptions:
    """Options of the ``"ga"`` method (see the module docstring for what each does)."""

    population: int = option(60, "int", lower=2, doc="placements per generation")
    generations: int = option(150, "int", lower=0, doc="most generations of a start")
    parents: int | None = option(None, "int", lower=1, optional=True,
                                 doc="mating pool (default: population / 2)")
    elitism: int = option(2, "int", lower=0, doc="best placements kept each generation")
    tournament: int = option(3, "int", lower=1, doc="K of the tournament selection")
    crossover: str = option("uniform", "choice", choices=CROSSOVERS, doc="pygad crossover")
    mutation: float | None = option(None, "probability", optional=True,
                                    doc="per-gene mutation probability (default 1/u)")
    stall: int | None = option(60, "int", lower=1, optional=True,
                               doc="stop after this many generations without improvement")
    target: float | None = option(None, "float", optional=True,
                                  doc="stop when the objective reaches it")
    neighbours: int = option(8, "int", lower=0, doc="k nearest candidates by profile")
    local: float = option(0.5, "probability", doc="share of mutations that are neighbour moves")
    bias: float = option(2.0, "float", lower=0.0, doc="exponent of the draw weights")
    descent: bool = option(True, "bool", doc="neighbour descent of every new best")
    seeds: int = option(4, "int", lower=0, doc="elimination seeds in the first population")
    screen: int | None = option(None, "int", lower=1, optional=True,
                                doc="pool of the elimination seeds (default 4u)")
    starts: int = option(1, "int", lower=1, doc="independent starts (in parallel)")
    polish: bool = option(True, "bool", doc="exchange descent from the best set at the end")

    def __post_init__(self):
        check_options(self, "ga", PlacementError)


DEFAULTS = GAOptions()


def evaluation_budget(population: int = DEFAULTS.population,
                      generations: int = DEFAULTS.generations) -> int:
    """Placements the generations of one GA start evaluate at most: population ×
    (generations + 1). The single-link profile adds c evaluations and every neighbour
    descent at most u·k per sweep (both counted in the result's ``evaluations``)."""
    return int(population) * (int(generations) + 1)


def single_link_profile(objective) -> np.ndarray:
    """``1 − β_s({j})`` (c, n_scenarios) of every candidate j alone (eq 27 with u = 1).

    ``objective``: an :class:`~placement.search.objective.batched.Objective`; its counters grow by c.
    The links work (``intact``) even under ``one-failure``, where a single link that fails
    leaves every scenario as it is and the profile would say nothing.
    """
    c = objective.n_candidates
    beta = objective.beta(np.arange(c, dtype=np.intp)[:, None], intact=True)
    return 1.0 - beta.reshape(c, -1)


def nearest_candidates(profile: np.ndarray, k: int) -> np.ndarray:
    """(c, k): the k candidates whose profiles are nearest (Euclidean) to each one's, nearest
    first, ties to the lower position; a candidate is never its own neighbour."""
    c = profile.shape[0]
    sq = np.einsum("ij,ij->i", profile, profile)
    out = np.empty((c, k), dtype=np.intp)
    for start in range(0, c, DISTANCE_BLOCK):
        rows = np.arange(start, min(start + DISTANCE_BLOCK, c))
        D = sq[rows, None] + sq[None, :] - 2.0 * profile[rows] @ profile.T
        D[np.arange(rows.size), rows] = np.inf
        out[rows] = np.argsort(D, axis=1, kind="stable")[:, :k]
    return out


def draw_weights(profile: np.ndarray, bias: float) -> np.ndarray | None:
    """Probabilities (c,) of the random draws: ∝ (mean profile)^bias, with
    ``UNIFORM_SHARE`` spread uniformly; None (uniform) when ``bias`` is 0 or no candidate
    corrects anything."""
    if bias == 0:
        return None
    w = np.maximum(profile.mean(axis=1), 0.0) ** bias
    total = w.sum()
    if not total > 0:
        return None
    return (1.0 - UNIFORM_SHARE) * w / total + UNIFORM_SHARE / w.size


def screening_order(profile: np.ndarray) -> np.ndarray:
    """Candidates ordered by their best rank in any scenario (ties: by the mean rank).

    The rank of j in scenario s orders the candidates by ``profile[:, s]``, largest first;
    scenarios in which every candidate corrects the same (a load no link can touch) carry no
    information and are left out. The first P candidates of this order are the union of every
    scenario's best few: the rods a worst-case set has to draw on.
    """
    informative = np.ptp(profile, axis=0) > 0
    if not informative.any():
        return np.arange(profile.shape[0])
    p = profile[:, informative]
    rank = np.argsort(np.argsort(-p, axis=0, kind="stable"), axis=0, kind="stable")
    return np.lexsort((rank.mean(axis=1), rank.min(axis=1)))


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

    @property
    def step(self) -> int:
        return self.generation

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
    def from_arrays(cls, d) -> GAState:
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


class GeneticSearch(SearchMethod):
    """The ``"ga"`` method: one GA start per :meth:`start`, a generation per :meth:`advance`.

    ``options``: :class:`GAOptions` (see the module docstring); ``on_batch``: called with
    every evaluated batch (P, u) of placements (for tests and logging; the single-link
    profile and the supersets of an elimination are not placements). :meth:`finish` takes
    the best of the starts and polishes it by exchange.
    """

    name = "ga"
    Options = GAOptions
    uses_seed = True
    step_history = True

    def __init__(self, problem: Problem, options: GAOptions | None = None, n_jobs=None,
                 on_batch=None):
        super().__init__(problem, options, n_jobs)
        for name, value in _settings(problem, self.options).items():
            setattr(self, name, value)
        self.max_steps = self.generations
        self.on_batch = on_batch
        self.objective = problem.objective()
        moves = self.k > 0 and (self.local > 0 or self.descent)
        needed = moves or self.bias > 0 or self.seeds > 0
        profile = single_link_profile(self.objective) if needed else None
        self.table = nearest_candidates(profile, self.k) if moves else None
        self.weights = draw_weights(profile, self.bias) if profile is not None else None
        self.pool = np.sort(screening_order(profile)[: self.screen]) if self.seeds > 0 else None
        #: what building the driver evaluated (the profile): every start counts from there
        self.setup_counts = (self.objective.evaluations, self.objective.scenario_evaluations)

    @classmethod
    def demand(cls, options: GAOptions, u, n_candidates, n_configurations, n_loads) -> Demand:
        """The population, the generations' evaluations of every start (plus its single-link
        profile) and the first population's random keys (P × c doubles, and their order)."""
        P = options.population
        per_start = evaluation_budget(P, options.generations) + n_candidates
        return Demand(counts={"population": P}, evaluations=options.starts * per_start,
                      memory=(16 * P * n_candidates,
                              f"the first population's random keys, {P:,} × {n_candidates}"))

    def start_seeds(self, seq):
        """``options.starts`` independent starts: ``seq.spawn(starts)``."""
        return seq.spawn(self.options.starts)

    def state_from_arrays(self, arrays) -> GAState:
        return GAState.from_arrays(arrays)

    # -- runs ----------------------------------------------------------------------------
    def start(self, seed) -> GAState:
        """Generation 0: a random feasible population with ``seeds`` elimination seeds in
        random rows (evaluated), and fresh generators."""
        self.objective.evaluations, self.objective.scenario_evaluations = self.setup_counts
        seq = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
        rng = np.random.default_rng(seq)
        population = self._random_placements(rng)
        seed32 = int(rng.integers(2**32))
        if self.seeds > 0:
            rows = rng.choice(self.population, size=self.seeds, replace=False)
            population[rows] = [self._elimination_seed(rng) for _ in rows]
        fitness = -self._evaluate(population)
        best = int(np.argmax(fitness))
        population[best], fitness[best] = self._descend(population[best], fitness[best])
        state = GAState(generation=0, population=population, fitness=fitness,
                        numpy_state=np.random.RandomState(seed32).get_state(legacy=False),
                        python_state=random.Random(seed32).getstate(),
                        best=population[best].copy(), best_value=float(-fitness[best]), stall=0,
                        evaluations=self.objective.evaluations,
                        scenario_evaluations=self.objective.scenario_evaluations,
                        history=np.array([[0, -fitness[best], -fitness.mean(),
                                           self.objective.evaluations]], dtype=float))
        return replace(state, message=self._stop_reason(state))

    def advance(self, state: GAState, generations: int = 1) -> GAState:
        """Run up to ``generations`` more generations (default one: a step) from ``state``.

        ``state`` is not modified; the returned state can be saved and advanced again.
        """
        if state.done:
            return state
        left = self.generations - state.generation
        n = min(int(generations), left)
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

    def finish(self, runs: list[StartRun], seq, started: float) -> SearchResult:
        """The ``"ga"`` result from the final states of its starts: the best, polished by
        exchange (``options.polish``). The history has a ``start`` column first and the
        callbacks' columns last; ``info``: ``starts``, ``best_per_start``, ``generations`` per
        start, ``stop`` reasons, ``ga_objective``, ``polish_gain``, ``seed_entropy``."""
        problem = self.problem
        states = [r.state for r in runs]
        values = [s.best_value for s in states]
        winner = states[int(np.argmin(values))]
        objective = problem.objective()
        objective.evaluations = sum(s.evaluations for s in states)
        objective.scenario_evaluations = sum(s.scenario_evaluations for s in states)
        frames = []
        for k, r in enumerate(runs):
            frame = r.state.history_frame().rename(columns={"generation": "iteration"})
            frame = frame.assign(**r.history_columns())
            frames.append(frame.assign(start=k)[["start", *frame.columns]])
        best, value = winner.best, winner.best_value
        if self.options.polish:
            best, value, _ = exchange(problem, objective, best, value)
        info = {"starts": len(states), "best_per_start": values,
                "generations": [s.generation for s in states], "stop": [s.message for s in states],
                "ga_objective": winner.best_value, "polish_gain": winner.best_value - value,
                "seed_entropy": seq.entropy}
        return make_result(problem, "ga", best, objective, started,
                           pd.concat(frames, ignore_index=True), info=info, message=winner.message)

    # -- pieces --------------------------------------------------------------------------
    def _random_placements(self, rng) -> np.ndarray:
        """The initial population: feasible placements, drawn with ``self.weights``
        (weighted sampling without replacement: the u largest keys log(U)/w)."""
        if self.weights is None:
            return self.problem.random_placements(self.population, rng)
        keys = np.log(rng.random((self.population, self.weights.size))) / self.weights
        return self.problem.repair(np.argsort(-keys, axis=1)[:, : self.problem.u], rng)

    def _replacements(self, genes: np.ndarray, rng) -> np.ndarray:
        """New values for the mutated ``genes``: a neighbour with probability ``local``,
        else a random draw (``rng``: pygad's RandomState)."""
        n = genes.size
        if self.weights is None:
            new = random_integers(rng, self.problem.n_candidates, size=n)
        else:
            new = rng.choice(self.weights.size, size=n, p=self.weights)
        if self.table is not None and self.local > 0:
            near = rng.random(n) < self.local
            new = np.where(near, self.table[genes, random_integers(rng, self.k, size=n)], new)
        return new

    def _descend(self, S: np.ndarray, fitness: float) -> tuple[np.ndarray, float]:
        """Neighbour descent from S (fitness = −objective); (S, fitness) unchanged when off."""
        if not self.descent or self.table is None:
            return S, fitness
        S, value = np.asarray(S, dtype=np.intp), -float(fitness)
        u = S.size
        while True:
            X = np.repeat(S[None, :], u * self.k, axis=0)
            X[np.arange(u * self.k), np.repeat(np.arange(u), self.k)] = self.table[S].ravel()
            X = np.sort(X, axis=1)
            X = np.unique(X[np.all(np.diff(X, axis=1) > 0, axis=1) & self.problem.feasible(X)],
                          axis=0)
            if X.shape[0] == 0:
                break
            values = self._evaluate(X)
            k = int(np.argmin(values))
            if not values[k] < value:
                break
            S, value = X[k], float(values[k])
        return S, -value

    def _elimination_seed(self, rng) -> np.ndarray:
        """A randomized backward elimination from ``self.pool`` down to u links, repaired to
        the quotas, then a swap descent within the pool (see the module docstring)."""
        S = self.pool
        while S.size > self.problem.u:
            X = without_each(S)
            values = self.objective.drop_one(S)     # supersets: not placements, no on_batch
            keep = np.argsort(values, kind="stable")[:ELIMINATION_CHOICES]
            S = X[keep[rng.integers(keep.size)]]
        S = self.problem.repair(S[None, :], rng)[0]
        return self._pool_descent(S)

    def _pool_descent(self, S: np.ndarray) -> np.ndarray:
        """Best-improvement swap descent from S with the rods of ``self.pool``."""
        value = float(self._evaluate(S[None, :])[0])
        while True:
            X = swap_neighbourhood(S, self.pool)
            X = X[self.problem.feasible(X)]
            if X.shape[0] == 0:
                return S
            values = self._evaluate(X)
            k = int(np.argmin(values))
            if not values[k] < value:
                return S
            S, value = X[k], float(values[k])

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
        X[hit] = self.search._replacements(X[hit], rng)
        return self.search.problem.repair(X, rng)

    def on_generation(self, ga):
        s, search = self.state, self.search
        population = np.asarray(ga.population, dtype=np.intp).copy()
        fitness = np.asarray(ga.last_generation_fitness, dtype=float).copy()
        k = int(np.argmax(fitness))
        better = -fitness[k] < s.best_value
        if better:
            population[k], fitness[k] = search._descend(population[k], fitness[k])
            ga.population[k], ga.last_generation_fitness[k] = population[k], fitness[k]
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


def _settings(problem: Problem, o: GAOptions) -> dict:
    """The driver's attributes from checked options: defaults that depend on the problem
    and the checks that involve several options (no evaluation, no profile)."""
    u, c = problem.u, problem.n_candidates
    parents = o.population // 2 if o.parents is None else o.parents
    if parents > o.population or o.elitism >= o.population:
        raise PlacementError(f"ga: parents ({parents}) and elitism ({o.elitism}) must be "
                             f"smaller than the population ({o.population})")
    screen = SCREEN_FACTOR * u if o.screen is None else o.screen
    return dict(population=o.population, generations=o.generations, parents=parents,
                elitism=o.elitism, tournament=o.tournament, stall=o.stall, target=o.target,
                mutation=1.0 / u if o.mutation is None else o.mutation,
                k=min(o.neighbours, c - 1), local=o.local, bias=o.bias, descent=o.descent,
                crossover=o.crossover, seeds=min(o.seeds, o.population) if c > u else 0,
                screen=min(max(screen, u + 1), c))
