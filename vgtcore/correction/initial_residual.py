"""Is there something to correct? The checks of a load before its correction (eqs 22-30).

β = v / V (eq 27) is a ratio to the initial residual V: the energy ½ δᵀKδ of the structure
(eq 22), of the precision points ½ δ_cᵀ ξ δ_c (eqs 28-30) or of the components' deformable
parts (eqs 2-17). When V is zero, or zero up to round-off, β is 0/0: no placement is better
than another, and a β of 0 would read as a perfect correction. So such a load is refused,
by name, with the reason (:class:`~vgtcore.errors.NothingToCorrect`):

* a load set whose cases cancel (``F1 + F2 − (F1+F2)``, a factor of 0): its force is zero
  up to round-off of the forces combined (:func:`load_set_vector`);
* a load that reaches no free DOF (every force on a supported direction):
  :func:`check_reaches_free_dofs`;
* an initial residual at round-off level (:func:`check_initial_residual`, the test of each
  objective kind its :meth:`~vgtcore.correction.kinds.ObjectiveKind.check_residual`): for the
  energy kind ``2V = Fᵀδ`` against ``|F| |δ|`` (for an SPD K their ratio is at least
  ``2/√κ(K)``, far above :data:`ROUNDOFF`); for the points kind the precision points'
  displacements against the largest displacement of the structure, and a 2V that underflows
  although they move (stiffnesses so large that δ_c² is below the smallest double); for the
  component kind the components' energy against the structure's.
"""

from __future__ import annotations

import numpy as np

from ..errors import NothingToCorrect

#: below this fraction of its own scale a quantity is round-off
ROUNDOFF = 1e-12


def load_set_vector(model, name: str, cases: dict) -> np.ndarray:
    """``Σ factor · F_case`` (length N) of load set ``name`` at ``model``'s geometry (the
    mean load of a set with random cases, :mod:`vgtcore.correction.load_columns`), refused when the
    cases cancel (module docstring), a random part has no variance and the rest is zero, or
    neither the load nor its errors reach a free DOF."""
    from .load_columns import load_columns  # a cycle at import time otherwise

    cols = load_columns(model, cases)
    F = cols.mean
    fixed = {c: f for c, f in cases.items() if not model.load_case(c).random}
    scale = sum((abs(f) * np.abs(model.load_vector(c)) for c, f in fixed.items()),
                np.zeros(model.n_dofs))
    if cols.random:
        errors = cols.error_forces(model)
        if not (np.any(F[model.free_dofs]) or np.any(errors[model.free_dofs])):
            raise NothingToCorrect(f"{model.source}: load set {name!r}: neither its load nor "
                                   f"its random errors put force on a free DOF (the supports "
                                   f"take all of it): nothing to correct")
        return F
    if not np.abs(F).max(initial=0.0) > ROUNDOFF * np.max(scale, initial=0.0):
        terms = " + ".join(f"{f:g} × {c}" for c, f in cases.items())
        random = [c for c in cases if model.load_case(c).random]
        why = (f" (its random cases {', '.join(random)} have no variance)" if random else "")
        raise NothingToCorrect(f"{model.source}: load set {name!r} = {terms} sums to zero"
                               f"{why}: nothing to correct")
    check_reaches_free_dofs(model, name, F)
    return F


def check_reaches_free_dofs(model, name: str, F: np.ndarray) -> None:
    """Load ``name`` (force vector ``F``, length N) puts some force on a free DOF."""
    if not np.any(np.asarray(F)[model.free_dofs]):
        raise NothingToCorrect(f"{model.source}: load {name!r} puts no force on a free DOF "
                               f"(the supports take all of it): nothing to correct")


def check_initial_residual(model, kind, names, F: np.ndarray, delta: np.ndarray,
                           twoV: np.ndarray) -> None:
    """2V of every load (``F``, ``delta`` (N, L), ``twoV`` (L,)) of objective kind ``kind``
    (an :class:`~vgtcore.correction.kinds.ObjectiveKind`) is positive, finite and above
    round-off (module docstring); else :class:`NothingToCorrect` naming the first load that
    is not."""
    F, delta = np.asarray(F).reshape(F.shape[0], -1), np.asarray(delta).reshape(F.shape[0], -1)
    twoV = np.atleast_1d(twoV)
    energy = np.einsum("nl,nl->l", F, delta)
    for l, name in enumerate(names):
        where = f"{model.source}: load {name!r}"
        if not np.isfinite(twoV[l]):
            raise NothingToCorrect(f"{where}: its initial residual overflows (2V = "
                                   f"{twoV[l]}): check the model's units")
        kind.check_residual(model, where, F[:, l], delta[:, l], twoV[l], energy[l])
