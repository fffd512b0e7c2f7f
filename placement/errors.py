"""The errors a placement study can raise: each a :class:`vgtcore.errors.VGTError`, so the
command line reports any of them as one line on stderr with exit code 2.

* :class:`PlacementError` — a placement problem or search is ill-posed (u out of range, no
  scenarios, an unknown method or option, a bad parallel setting);
* :class:`StudyError` — a study file is invalid (unknown key, wrong type, bad path, a name
  the model lacks); the message is ``<file>: <key path>: <what is wrong>``;
* :class:`UnreachableError` — settings or targets of a study cannot be assembled (the
  message names every one and why; a :class:`StudyError`);
* :class:`OutputError` — an output folder cannot be used as asked (it exists, its study
  changed, there is nothing to resume, another run is using it);
* :class:`CheckpointError` — a checkpoint file is damaged (unreadable, truncated, a wrong
  checksum, another format version, arrays of the wrong shape or type);
* :class:`LimitError` — a study or search asks for more than a limit allows (a grid of
  10⁹ configurations, a population of 10¹⁰): the message gives the number, the limit and
  how to raise it;
* :class:`ReportError` — a results folder lacks a file or a column that the plots need.
"""

from __future__ import annotations

from vgtcore.errors import VGTError


class PlacementError(VGTError, ValueError):
    """A placement problem is ill-posed (u out of range, no scenarios, bad option ...)."""


class StudyError(VGTError, ValueError):
    """A study file is invalid: unknown key, wrong type, bad path or a name the model lacks."""


class UnreachableError(StudyError):
    """Settings (or targets) of a study cannot be assembled: the position problem does not
    reach them, or the structure is a mechanism there; ``unreachable = "skip"`` drops them."""


class OutputError(VGTError):
    """The output folder cannot be used as asked (exists, changed study, nothing to resume)."""


class CheckpointError(OutputError):
    """A checkpoint file cannot be trusted (damaged, truncated, another format version)."""


class LimitError(PlacementError):
    """A study or search asks for more than a limit allows (the number, the limit, how to
    raise it)."""


class ReportError(VGTError):
    """A results folder lacks a CSV file (or a column) the plots need."""
