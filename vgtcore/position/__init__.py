"""Direct and inverse position problems of a VGT (eqs 38-79), solved by Newton's method.

The package, one concept per module:

* :mod:`~vgtcore.position.direct` — the direct problem (eqs 40-59): actuator lengths given
  (:class:`~vgtcore.position.direct.DirectProblem`: many of them on one model, each from a
  start of the caller's);
* :mod:`~vgtcore.position.inverse` — the inverse problem (eqs 60-79): node targets given;
* :mod:`~vgtcore.position.results` — their results;
* :mod:`~vgtcore.position.assembly` — the Newton terms summed over the free DOFs, dense or
  sparse (:data:`~vgtcore.position.assembly.DENSE_LIMIT`);
* :mod:`~vgtcore.position.lean` — the lean dense path of small models
  (:data:`~vgtcore.position.lean.LEAN_LIMIT`);
* :mod:`~vgtcore.position.mirror` — the mirror-image (other branch) test of components;
* :mod:`~vgtcore.position.steps` — the model's extent and the divergence test of a step.

The tunable limits are read from the module that defines them, each time a problem is set
up: to change one (e.g. in a test), set it there (``vgtcore.position.lean.LEAN_LIMIT``).

Failures are never silent: a model that is a mechanism with its inputs set raises
:class:`~vgtcore.errors.SingularStructureError`; a setting or target that cannot be reached
(Newton stalls, diverges, meets a singular matrix or runs out of iterations) raises
:class:`~vgtcore.errors.ConvergenceError` saying how far it got. Sequences (eq 78 applied
position after position) warm-start each step from the previous solution, and can skip the
steps that cannot be reached (``skip_unreachable``: every step is probed, the reasons are
kept in :attr:`SequenceResult.skipped`); the structural checks (mechanism, redundant rods)
and the index maps are done once per sequence, and a position that is singular shows as a
singular Newton matrix at that step.
"""

from .direct import (
                     ACCEL_LIMIT,
                     NEWTON_RANGE,
                     ROUND_OFF,
                     STEP_CAP,
                     DirectProblem,
                     solve_direct,
                     solve_direct_sequence,
)
from .inverse import RANK_TOL, solve_inverse, solve_inverse_sequence
from .mirror import mirrored_components
from .results import RESULT_KEYS, InverseResult, PositionResult, SequenceResult
from .steps import DIVERGENCE_STEPS

__all__ = ["solve_direct", "solve_direct_sequence", "DirectProblem", "solve_inverse",
           "solve_inverse_sequence", "mirrored_components", "RESULT_KEYS", "PositionResult",
           "InverseResult", "SequenceResult",
           "STEP_CAP", "NEWTON_RANGE", "ROUND_OFF", "ACCEL_LIMIT", "RANK_TOL",
           "DIVERGENCE_STEPS"]
