"""A generated 3D lattice mast: the parametric model of the scaling benchmarks.

The cross-section is a grid of ``cells × cells`` square cells of side ``width``; each bay of
height ``height`` adds a level of (cells + 1)² nodes joined to the level below by legs and by
X bracing in every vertical cell face, a grid of ring members and one plan diagonal per cell.
The base nodes are pinned. With one cell a bay has 17 rods (4 legs, 4 ring members, 8 face
diagonals, 1 plan diagonal): 89 bays give 1513 rods. In general a bay has
(c+1)² + 6c(c+1) + c² rods for c cells (1921 for c = 15).
"""

import numpy as np

from vgtcore import model_from_arrays

#: steel, and the rod area of the benchmarks
E_STEEL, AREA = 2.1e11, 1e-4


def mast_arrays(bays: int, cells: int = 1, width: float = 1.0, height: float = 1.0):
    """Node coordinates (n, 3) and rod end indices (b, 2) of the mast."""
    m = cells + 1
    i, j = np.meshgrid(np.arange(m), np.arange(m), indexing="ij")
    grid = np.column_stack([i.ravel(), j.ravel()]) * width
    coords = np.column_stack([np.tile(grid, (bays + 1, 1)),
                              np.repeat(np.arange(bays + 1) * height, m * m)])
    node = lambda z, a, b: z * m * m + a * m + b  # noqa: E731
    z = np.arange(bays)[:, None, None]
    a, b = np.arange(m)[None, :, None], np.arange(m)[None, None, :]
    pairs = []

    def add(p, q, mask):
        p, q = np.broadcast_arrays(p, q)
        mask = np.broadcast_to(mask, p.shape)
        pairs.append(np.stack([p[mask], q[mask]], -1))

    everywhere = np.ones((1, m, m), dtype=bool)
    ai, bj = a < cells, b < cells
    add(node(z, a, b), node(z + 1, a, b), everywhere)                       # legs
    add(node(z + 1, a, b), node(z + 1, a + 1, b), ai & everywhere)          # ring, x
    add(node(z + 1, a, b), node(z + 1, a, b + 1), bj & everywhere)          # ring, y
    add(node(z, a, b), node(z + 1, a + 1, b), ai & everywhere)              # x faces
    add(node(z, a + 1, b), node(z + 1, a, b), ai & everywhere)
    add(node(z, a, b), node(z + 1, a, b + 1), bj & everywhere)              # y faces
    add(node(z, a, b + 1), node(z + 1, a, b), bj & everywhere)
    add(node(z + 1, a, b), node(z + 1, a + 1, b + 1), ai & bj)              # plan diagonals
    return coords, np.concatenate(pairs).astype(np.intp)


def mast_supports_and_loads(coords: np.ndarray, cells: int = 1, n_loads: int = 1, seed: int = 0):
    """``fixed`` (n, 3): the base level pinned; ``loads``: ``n_loads`` cases ``{"L1": (n, 3), ...}``
    of random forces (σ = 1 kN per component) on the top level."""
    per_level = (cells + 1) ** 2
    rng = np.random.default_rng(seed)
    F = np.zeros((n_loads,) + coords.shape)
    F[:, -per_level:, :] = rng.normal(size=(n_loads, per_level, 3)) * 1e3
    fixed = np.zeros(coords.shape, dtype=bool)
    fixed[:per_level] = True
    return fixed, {f"L{k + 1}": F[k] for k in range(n_loads)}


def mast_model(bays: int, cells: int = 1, n_loads: int = 1, seed: int = 0, E=E_STEEL, A=AREA):
    """The mast as a vgt Model with ``n_loads`` random load cases on the top level."""
    coords, rods = mast_arrays(bays, cells)
    fixed, loads = mast_supports_and_loads(coords, cells, n_loads, seed)
    return model_from_arrays(coords, rods, E=E, A=A, fixed=fixed, density=7850.0, loads=loads,
                             name=f"mast-{bays}x{cells}")
