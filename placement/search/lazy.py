"""Φ on demand: the candidate matrix of a scenario set, in cached column blocks.

A dense scenario set stores Φ (M, c, c): M·c² doubles, 18 GB for 1,500 candidate rods in
1,000 configurations. A placement search only ever reads the u×u blocks Φ_SS of the
placements it tries, and a GA or a swap search keeps coming back to the same few hundred
rods. :class:`LazyPhi` stores instead, per configuration, what a column needs
(:class:`vgtcore.correction.influence.CandidateColumns`: the factorized K for the energy objective,
eqs 22-27; W for the precision points, eqs 28-30; the component blocks, eqs 2-17) and the
diagonal Φ_jj, and computes ``Φ[:, J]`` of every configuration for a block of
:data:`BLOCK` consecutive candidates when a placement first needs one of them. Blocks are
kept in a cache of fixed size, the least recently used evicted first: ``cache_bytes``, or a
quarter of the memory free when the process first holds the set (each parallel worker sizes
its own, after the others have taken theirs).

Same answer everywhere: a block is always computed whole, by the same code from the same
configuration, so its bits do not depend on which placements asked for it, on what was
evicted before, or on the process (parallel workers rebuild the factors they need from the
configuration models; factors and cache are not pickled). The u×u blocks are symmetrized,
``½(Φ_SS + Φ_SSᵀ)``, as the dense Φ is.
"""

from __future__ import annotations

import os

import numpy as np

from placement.parallel import one_blas_thread
from vgtcore.correction.influence import CandidateColumns
from vgtcore.linalg import BLOCKED_RHS
from vgtcore.statics import Statics

#: candidates per cached column block: as many right-hand sides as the band solves of
#: :mod:`vgtcore.statics` need to switch to level-3 BLAS (a block of fewer is solved column
#: by column)
BLOCK = BLOCKED_RHS
#: fewest blocks the cache holds, whatever its byte budget (any placement of up to 16 links
#: fits; :meth:`LazyPhi.gather` grows the cache for a batch that needs more)
MIN_SLOTS = 16
#: cache bytes when the free memory cannot be told
UNKNOWN_MEMORY_CACHE = 256 * 2**20


class LazyPhi:
    """Φ (M, c, c) of M configurations over c candidates, computed block by block.

    ``models``: the M configuration :class:`~vgtcore.model.Model` s; ``rods``: the c
    candidate rod indices; ``objective``: the objective kind's name (``"energy"``, ``"points"``
    or ``"component"``, :mod:`vgtcore.correction.kinds`);
    ``diagonal`` (M, c): Φ_jj (from :func:`diagonal_blocks`, the same block computation);
    ``cache_bytes``: memory of the block cache (default: a quarter of the free memory, in
    each process; at least :data:`MIN_SLOTS` blocks, never more than Φ has).
    Counter: ``blocks_computed`` (block × configuration computations in this process).
    """

    def __init__(self, models, rods, objective: str, diagonal: np.ndarray, cache_bytes=None):
        self.models = tuple(models)
        self.rods = np.asarray(rods, dtype=np.intp)
        self.objective = objective
        self.diag = np.asarray(diagonal, dtype=float)
        self.cache_bytes = cache_bytes
        M, c = self.diag.shape
        self.shape = (M, c, c)
        self.n_blocks = -(-c // BLOCK)
        self._reset()

    def _reset(self):
        """Per-process state: no factors, an empty cache sized now."""
        M, c, _ = self.shape
        budget = self.cache_bytes
        if budget is None:
            budget = available_memory() // 4 or UNKNOWN_MEMORY_CACHE
        self.slots = max(MIN_SLOTS, min(self.n_blocks, int(budget) // (8 * BLOCK * c * max(M, 1))))
        self._sources = None                                       # CandidateColumns per m
        self._store = None                                         # (slots, BLOCK, c, M)
        self._slot_of = np.full(self.n_blocks, -1, dtype=np.intp)
        self._block_in = np.full(self.slots, -1, dtype=np.intp)
        self._used = np.zeros(self.slots, dtype=np.int64)
        self._clock = 0
        self.blocks_computed = 0

    def __getstate__(self):
        state = self.__dict__.copy()
        for key in ("slots", "_sources", "_store", "_slot_of", "_block_in", "_used", "_clock",
                    "blocks_computed"):
            del state[key]
        return state

    def __setstate__(self, state):
        self.__dict__.update(state)
        self._reset()

    @property
    def nbytes(self) -> int:
        """Bytes of the diagonal and of the full block cache (what this form may hold)."""
        M, c, _ = self.shape
        return int(self.diag.nbytes + 8 * self.slots * BLOCK * c * M)

    def diagonal(self) -> np.ndarray:
        """Φ_jj (M, c)."""
        return self.diag

    def gather(self, cols: np.ndarray) -> np.ndarray:
        """``Φ_m[s_i, s_j]`` (u, u, P, M) for placements ``cols`` (u, P) of candidate positions.

        Batches should need at most ``slots`` distinct blocks (see :meth:`fits`); the
        cache grows for one that needs more."""
        blocks = np.unique(cols // BLOCK)
        if blocks.size > self.slots:
            self._grow(blocks.size)
        self._load(blocks)
        G = self._store[self._slot_of[cols // BLOCK][None, :, :], (cols % BLOCK)[None, :, :],
                        cols[:, None, :]]
        return 0.5 * (G + G.transpose(1, 0, 2, 3))

    def fits(self, cols: np.ndarray) -> bool:
        """Whether the placements ``cols`` (u, P) need no more blocks than the cache holds."""
        return np.unique(cols // BLOCK).size <= self.slots

    def visit_order(self, X: np.ndarray) -> np.ndarray:
        """An order of the placements X (P, u) that spares the cache: sorted by the blocks
        they miss (resident blocks count as none), so that those needing no new block come
        first and the others follow grouped by the blocks they share — a batch larger than
        the cache (a whole swap neighbourhood) then loads each missing block once instead of
        cycling through the cache. Values do not depend on the order."""
        blocks = X // BLOCK
        missing = np.sort(np.where(self._slot_of[blocks] >= 0, -1, blocks), axis=1)
        return np.lexsort(missing.T[::-1])

    def submatrix(self, m: int, S) -> np.ndarray:
        """Φ_{m,SS} (u, u) of one configuration and one placement."""
        S = np.asarray(S, dtype=np.intp)
        return self.gather(S[:, None])[:, :, 0, m]

    def rows(self, b: int) -> np.ndarray:
        """``Φ_m[J, :]`` (``|J|``, c, M) of column block ``b`` (positions J), every configuration,
        computed as the cache computes it but not kept: a pass over all of Φ (the coupling
        of the candidates, :func:`placement.search.lower_bounds.coupling_blocks`) leaves the cache
        as it was."""
        if self._sources is None:
            self._sources = [CandidateColumns(Statics(model), self.rods, self.objective)
                             for model in self.models]
        J = block_positions(b, self.shape[1])
        with one_blas_thread():
            return np.stack([columns(J).T for columns in self._sources], axis=-1)

    # -- the cache -------------------------------------------------------------------------
    def _grow(self, slots: int):
        """Room for ``slots`` blocks, keeping the resident ones."""
        extra = slots - self.slots
        if self._store is not None:
            self._store = np.concatenate([self._store,
                                          np.empty((extra,) + self._store.shape[1:])])
        self._block_in = np.concatenate([self._block_in, np.full(extra, -1, dtype=np.intp)])
        self._used = np.concatenate([self._used, np.zeros(extra, dtype=np.int64)])
        self.slots = slots

    def _load(self, blocks: np.ndarray):
        """Make every block of ``blocks`` resident, evicting the least recently used others."""
        self._clock += 1
        missing = blocks[self._slot_of[blocks] < 0]
        if missing.size:
            if self._store is None:
                M, c, _ = self.shape
                self._store = np.empty((self.slots, BLOCK, c, M))
            keep = np.zeros(self.slots, dtype=bool)
            keep[self._slot_of[blocks[self._slot_of[blocks] >= 0]]] = True
            order = np.argsort(np.where(keep, np.iinfo(np.int64).max, self._used), kind="stable")
            with one_blas_thread():    # as in the precompute
                for b, slot in zip(missing, order[:missing.size]):
                    if self._block_in[slot] >= 0:
                        self._slot_of[self._block_in[slot]] = -1
                    self._compute(b, slot)
                    self._block_in[slot], self._slot_of[b] = b, slot
        self._used[self._slot_of[blocks]] = self._clock

    def _compute(self, b: int, slot: int):
        if self._sources is None:
            self._sources = [CandidateColumns(Statics(model), self.rods, self.objective)
                             for model in self.models]
        J = block_positions(b, self.shape[1])
        for m, columns in enumerate(self._sources):
            self._store[slot, :J.size, :, m] = columns(J).T
        self.blocks_computed += len(self._sources)


def available_memory() -> int:
    """Bytes of physical memory free now (Linux/macOS ``sysconf``; 0 if it cannot tell)."""
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return 0


def block_positions(b: int, c: int) -> np.ndarray:
    """Candidate positions of column block ``b`` among c candidates."""
    return np.arange(b * BLOCK, min((b + 1) * BLOCK, c), dtype=np.intp)


def diagonal_blocks(columns: CandidateColumns) -> np.ndarray:
    """Φ_jj (c,) of one configuration, computed block by block as :class:`LazyPhi` does,
    keeping only the diagonal (memory of one block)."""
    c = columns.n_candidates
    out = np.empty(c)
    for b in range(-(-c // BLOCK)):
        J = block_positions(b, c)
        out[J] = columns(J)[J, np.arange(J.size)]
    return out
