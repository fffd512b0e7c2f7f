"""A load combination as load columns: its mean load and, for random cases, one column per
independent rod error.

A combination ``Σ factor · case`` of fixed cases is one load vector. A random case adds
independent zero-mean free elongations ``e⁰_i = s_i z_i`` (``z_i`` standard normal, ``s_i``
from :func:`~vgtcore.initial_strain.error_deviations`), so the realized load is

    F(z) = F_mean + Σ_j z_j F_j,      F_j = s_j k_j h_j     (the load of one rod's error, eq 1)

— the columns ``F_j`` are those of ``Σ^½`` for the covariance ``Σ = diag(s²)`` of the free
elongations, mapped to loads. Every quantity the correction reads is linear in F, and every
measure of the correction (eqs 22, 29) quadratic, so the expectation of a measure over the
errors is the sum of that measure over the columns, with the mean load as one more column
(the cross terms vanish: the errors have zero mean). A factor f on a random case scales its
deviations by ``|f|``; a rod that two random cases of a combination name gets two independent
columns.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry import expanded_rod_vectors
from ..initial_strain import error_deviations, free_elongations


@dataclass(frozen=True, eq=False)
class LoadColumns:
    """The load columns of a combination at one configuration.

    ``mean`` (N,): the fixed part's load (zero when there is none); ``mean_elongations`` (b,):
    its free elongations; ``rods`` (r,) and ``deviations`` (r,): the rod and the standard
    deviation of the free elongation of each independent error (r = 0: not random).
    """

    mean: np.ndarray
    mean_elongations: np.ndarray
    rods: np.ndarray
    deviations: np.ndarray

    @property
    def random(self) -> bool:
        return self.rods.size > 0

    @property
    def n_errors(self) -> int:
        return int(self.rods.size)

    def error_forces(self, model) -> np.ndarray:
        """``F_j = s_j k_j h_j`` (N, r): the load of each error at one standard deviation."""
        H = expanded_rod_vectors(model.coords, model.rod_nodes)[:, self.rods].toarray()
        return H * (model.axial_stiffness[self.rods] * self.deviations)[None, :]

    def error_elongations(self, n_rods: int) -> np.ndarray:
        """Free elongations (b, r) of each error column at one standard deviation."""
        out = np.zeros((n_rods, self.n_errors))
        out[self.rods, np.arange(self.n_errors)] = self.deviations
        return out


def load_columns(model, cases: dict) -> LoadColumns:
    """The :class:`LoadColumns` of ``{case: factor}`` at ``model``'s geometry."""
    mean = np.zeros(model.n_dofs)
    e0 = np.zeros(model.n_rods)
    rods, deviations = [], []
    for name, factor in cases.items():
        case = model.load_case(name)
        if case.random:
            s = abs(factor) * error_deviations(model, case)
            nz = np.flatnonzero(s > 0)
            rods.append(nz)
            deviations.append(s[nz])
        else:
            mean = mean + factor * model.load_vector(name)
            e0 = e0 + factor * free_elongations(model, case)
    cat = lambda parts, dtype: (np.concatenate(parts).astype(dtype) if parts  # noqa: E731
                                else np.zeros(0, dtype=dtype))
    return LoadColumns(mean, e0, cat(rods, np.intp), cat(deviations, float))
