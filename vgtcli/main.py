"""The ``vgt`` command line.

Each group of subcommands lives in its own module with a ``register(subparsers)`` function
that adds its parsers and sets ``func`` (called with the parsed arguments; it returns the
exit code or ``None`` for 0). Errors a user can cause (:class:`vgtcore.VGTError`, unreadable
files, bad arguments) end the program with one line on stderr and exit code 2; warnings
(e.g. a scenario set that turns lazy to fit in memory) are one ``vgt: note:`` line each;
Ctrl-C and SIGTERM end it with ``vgt: interrupted`` and exit code 130 / 143.
"""

from __future__ import annotations

import argparse
import importlib
import os
import re
import sys
import warnings

from vgtcli import interrupts
from vgtcli.errors import UsageError
from vgtcore.errors import VGTError

#: the modules that contribute subcommands, in the order they appear in ``vgt --help``
COMMAND_MODULES = (
    "vgtcli.mechanics",
    "vgtcli.position",
    "vgtcli.place",
    "vgtcli.compensate",
    "vgtcli.search",
    "vgtcli.plot",
    "vgtcli.export",
    "vgtcli.schema",
)


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit code 2, as for every other bad input
        raise UsageError(f"{self.prog}: {message}")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="vgt", description="Variable-geometry truss studies: statics, "
                     "active-link correction, position problems and active-link placement.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return parser



#: NumPy's floating-point warnings
_FLOATING = re.compile(r"(overflow|underflow|invalid value|divide by zero) encountered")


class _Notes:
    """The ``vgt: note:`` lines of a command (a ``warnings.showwarning``): printed as they
    come, except NumPy's floating-point warnings, which are held back — when an error
    follows, its one line says what went wrong; after a success each is printed once."""

    def __init__(self):
        self.held: dict[str, None] = {}

    def __call__(self, message, category, filename, lineno, file=None, line=None):
        text = one_line(str(message))
        if issubclass(category, RuntimeWarning) and _FLOATING.match(text):
            self.held.setdefault(text)
        else:
            print(f"vgt: note: {text}", file=sys.stderr)

    def flush(self) -> None:
        for text in self.held:
            print(f"vgt: note: {text}", file=sys.stderr)


def one_line(text: str) -> str:
    """``text`` on one line (a message that quotes a library's multi-line text stays one)."""
    return " ".join(part.strip() for part in text.splitlines() if part.strip())


def main(argv=None) -> int:
    """Run one command; the exit code: 0, 2 for any error a user can cause, 130 / 143 when
    interrupted by Ctrl-C / SIGTERM (worker processes stopped first, :mod:`vgtcli.interrupts`)."""
    with interrupts.raising():
        try:
            return _run(argv)
        except BaseException as exc:
            interrupt = interrupts.interrupt_behind(exc)
            if interrupt is None:
                raise
            _stop_workers()
            print(interrupts.MESSAGE, file=sys.stderr)
            return interrupts.exit_code(interrupt)


def _run(argv) -> int:
    notes = _Notes()
    try:
        with warnings.catch_warnings():
            warnings.showwarning = notes
            args = build_parser().parse_args(argv)
            code = args.func(args)
        notes.flush()
    except VGTError as exc:
        print(f"vgt: error: {one_line(str(exc))}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # the reader went away (e.g. `vgt ... | head`): not an error
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except OSError as exc:
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"vgt: error: {one_line(where + str(exc.strerror or exc))}", file=sys.stderr)
        return 2
    except MemoryError as exc:       # past the limits (placement.search.resources): still one line
        print(f"vgt: error: out of memory ({one_line(str(exc)) or 'an allocation failed'}): "
              f"ask for less, or run where more memory is free", file=sys.stderr)
        return 2
    return 0 if code is None else int(code)


def _stop_workers() -> None:
    """Terminate the worker processes of the parallel backend, if a command started any."""
    parallel = sys.modules.get("placement.parallel")
    if parallel is not None:
        parallel.stop_workers()
