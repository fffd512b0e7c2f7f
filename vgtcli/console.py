"""Console input and output shared by the commands: ``NAME=VALUE`` arguments and the
``--json`` output."""

from __future__ import annotations

import argparse
import json
import math
import sys

from vgtcli.errors import UsageError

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


def positive_number(text: str) -> float:
    """An argparse ``type``: a positive finite number (a force or stroke limit, a
    requirement); anything else is the parser's one-line error."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return value


def add_limit_arguments(parser) -> None:
    """``--max-force`` and ``--max-stroke``: one limit for every link (vgtcore.limits)."""
    parser.add_argument("--max-force", type=positive_number, metavar="N",
                        help="force limit of every active link, N (replaces the model's)")
    parser.add_argument("--max-stroke", type=positive_number, metavar="M",
                        help="stroke limit of every active link, m (replaces the model's)")
