"""Ctrl-C and SIGTERM: ``vgt: interrupted``, exit code 130 or 143, never a traceback.

Two phases, two handlers (standard library only, so that this module loads before anything
heavy):

* while the command line's modules load (:func:`during_startup`), nothing has been started
  that needs cleaning up: the handler prints the line and leaves at once;
* while a command runs (:func:`raising`), the handler raises :class:`Interrupted` (a
  ``KeyboardInterrupt``), so that the ``finally`` blocks run — the output-folder lock is
  released, a half-written temporary file removed — and ``vgtcli.main`` stops the worker
  processes before it prints the line. The handler ignores any further signal, so that a
  second Ctrl-C cannot interrupt that cleanup.

An error raised while an interrupt unwinds the command (a library's own cleanup failing
half-way) counts as the interrupt (:func:`interrupt_behind`). The checkpoint of an
interrupted ``vgt place`` stays as it was: ``--resume`` continues it.
"""

from __future__ import annotations

import os
import signal
import threading
from contextlib import contextmanager

#: the signals handled, with the exit code of each (128 + the signal number, as shells do)
SIGNALS = (signal.SIGINT, signal.SIGTERM)
MESSAGE = "vgt: interrupted"


class Interrupted(KeyboardInterrupt):
    """A command was stopped by ``signum`` (SIGINT or SIGTERM)."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum


def exit_code(exc: BaseException) -> int:
    """130 for Ctrl-C (a plain KeyboardInterrupt too), 143 for SIGTERM."""
    return 128 + getattr(exc, "signum", signal.SIGINT)


def interrupt_behind(exc: BaseException) -> KeyboardInterrupt | None:
    """The interrupt that ``exc`` was raised while handling, if any: a library's cleanup
    can fail while the interrupt unwinds it (joblib joining a thread it had not started
    yet), and that failure, not the interrupt, then reaches the command line."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, KeyboardInterrupt):
            return exc
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return None


def _leave_now(signum, frame):
    os.write(2, f"{MESSAGE}\n".encode())
    os._exit(128 + signum)


def _raise(signum, frame):
    for s in SIGNALS:
        signal.signal(s, signal.SIG_IGN)
    raise Interrupted(signum)


@contextmanager
def _handlers(handler):
    """``handler`` for SIGINT and SIGTERM inside the block (main thread only; elsewhere the
    signals are the main thread's business and nothing changes)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {s: signal.signal(s, handler) for s in SIGNALS}
    try:
        yield
    finally:
        for s, h in previous.items():
            signal.signal(s, h)


def during_startup():
    """Handlers for the loading of the command line's modules: print the line, exit."""
    return _handlers(_leave_now)


def raising():
    """Handlers for a running command: raise :class:`Interrupted` once, then ignore."""
    return _handlers(_raise)
