"""The ``vgt`` command line.

Each group of subcommands lives in its own module with a ``register(subparsers)`` function
that adds its parsers and sets ``func`` (called with the parsed arguments; it returns the
exit code or ``None`` for 0). Errors a user can cause (:class:`vgtcore.VGTError`, unreadable
files, bad arguments) end the program with one line on stderr and exit code 2; warnings
(e.g. a scenario set that turns lazy to fit in memory) are one ``vgt: note:`` line each.
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import sys
import warnings

from vgtcore.errors import VGTError

#: the modules that contribute subcommands, in the order they appear in ``vgt --help``
COMMAND_MODULES = (
    "placement.cli_core",
    "placement.cli_position",
    "placement.cli_place",
    "placement.cli_search",
)


class UsageError(VGTError):
    """A command-line argument is malformed."""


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


def emit_json(obj) -> None:
    """Print one JSON object on stdout (the ``--json`` output of every command)."""
    json.dump(obj, sys.stdout, indent=2, allow_nan=False)
    sys.stdout.write("\n")


def parse_assignments(items, what: str, n_values: int | None = 1) -> dict[str, list[float]]:
    """Parse ``NAME=V`` or ``NAME=X,Y[,Z]`` arguments into ``{NAME: [floats]}``."""
    out: dict[str, list[float]] = {}
    for item in items or ():
        name, sep, values = item.partition("=")
        if not sep or not name:
            raise UsageError(f"{what} {item!r}: expected NAME=VALUE")
        try:
            numbers = [float(v) for v in values.split(",")]
        except ValueError:
            raise UsageError(f"{what} {item!r}: {values!r} is not a number list") from None
        if n_values is not None and len(numbers) != n_values:
            raise UsageError(f"{what} {item!r}: expected {n_values} number(s)")
        if name in out:
            raise UsageError(f"{what} {name!r} given twice")
        out[name] = numbers
    return out


def _note(message, category, filename, lineno, file=None, line=None):
    print(f"vgt: note: {message}", file=sys.stderr)


def main(argv=None) -> int:
    try:
        with warnings.catch_warnings():
            warnings.showwarning = _note
            args = build_parser().parse_args(argv)
            code = args.func(args)
    except VGTError as exc:
        print(f"vgt: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # the reader went away (e.g. `vgt ... | head`): not an error
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except OSError as exc:
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"vgt: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("vgt: interrupted", file=sys.stderr)
        return 130
    return 0 if code is None else int(code)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
