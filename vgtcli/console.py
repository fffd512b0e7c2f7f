"""Console input and output shared by the commands: ``NAME=VALUE`` arguments, rod and link
lists, the ``--quiet`` / ``--json`` flags every command shares, and the ``--json`` output."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from vgtcli.errors import UsageError
from vgtcore.validation import positive_float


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


def add_output_flags(p, json_flag: bool = True) -> None:
    """``--quiet`` (every command) and ``--json`` (every command that reports results)."""
    p.add_argument("--quiet", action="store_true",
                   help="no progress bars on stderr (the results are printed all the same)")
    if json_flag:
        p.add_argument("--json", action="store_true", help="print one JSON object")


def rod_list(text, flag: str) -> list[str] | None:
    """Rod ids separated by commas (None when the flag was not given)."""
    if text is None:
        return None
    ids = [r.strip() for r in text.split(",")]
    if not any(ids):
        raise UsageError(f"{flag}: give at least one rod id")
    if not all(ids):
        raise UsageError(f"{flag} {text!r}: give rod ids separated by commas")
    return ids


def link_list(text, flag: str = "--links") -> list[str]:
    """Active links: rod ids separated by commas, or a JSON file that vgt wrote with the links
    in it — the output of ``vgt search --json`` or ``vgt correct --json`` (its ``links``), or
    a campaign's ``summary.json`` (its ``featured`` placement)."""
    path = Path(text)
    if text.lower().endswith(".json") and path.is_file():
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise UsageError(f"{flag} {text}: cannot read it as JSON ({exc})") from None
        links = data.get("links", data.get("featured", {}).get("links")) \
            if isinstance(data, dict) else None
        if not isinstance(links, list) or not links or \
                not all(isinstance(r, str) for r in links):
            raise UsageError(f"{flag} {text}: holds no list of links (give the JSON output of "
                             f"vgt search / vgt correct, or a summary.json)")
        return links
    return rod_list(text, flag)
def positive_number(text: str) -> float:
    """An argparse ``type``: a positive finite number (a force or stroke limit, a
    requirement); anything else is the parser's one-line error."""
    try:
        value = positive_float(float(text))
    except ValueError:
        value = None
    if value is None:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return value


def add_limit_arguments(parser) -> None:
    """``--max-force`` and ``--max-stroke``: one limit for every link (vgtcore.correction.limits)."""
    parser.add_argument("--max-force", type=positive_number, metavar="N",
                        help="force limit of every active link, N (replaces the model's)")
    parser.add_argument("--max-stroke", type=positive_number, metavar="M",
                        help="stroke limit of every active link, m (replaces the model's)")
