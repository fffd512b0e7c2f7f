"""Exception classes of vgt.

Every error a user can cause carries a one-line message that names the file (or object),
the item and what is wrong; the command line prints that line and exits with code 2.
"""


class VGTError(Exception):
    """Base class of every error vgt raises on purpose."""


class ModelError(VGTError, ValueError):
    """A model file or model object is invalid (unknown node, bad value, missing key ...)."""


class SingularStructureError(VGTError):
    """The structure is a mechanism under its supports: K (or G) is singular."""


class ConvergenceError(VGTError):
    """An iterative solver (direct or inverse position problem) did not converge."""


class KinematicsError(VGTError):
    """A velocity / acceleration input set is redundant or over-constrained."""


class NothingToCorrect(ModelError):
    """A load leaves nothing to correct: its initial residual V (eqs 22-30) is zero or
    round-off, so β = v / V (eq 27) would be 0/0."""
