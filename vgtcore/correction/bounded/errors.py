"""The error of the box QP (:mod:`vgtcore.correction.bounded`)."""

from ...errors import VGTError


class BoxQPError(VGTError, ValueError):
    """Invalid input of the bounded correction (or a problem unbounded below)."""
