"""Checks of parsed input files (models, studies) that fail with one line naming the place.

A :class:`Checker` is made for one source (a file name, or the name of an object built in
code) and one error class (:class:`~vgtcore.errors.ModelError` for models, the study
reader's own for studies). Every check returns the value it accepts and otherwise raises
that error with the line ``<source>: <where>: <what is wrong>``.

Two kinds of place, two wordings, both kept word for word from the readers that use them:

* a **key path** of a study file (``ga.population``, ``configurations.grid[2]``): the
  checks :meth:`~Checker.keys`, :meth:`~Checker.table`, :meth:`~Checker.list`,
  :meth:`~Checker.string`, :meth:`~Checker.boolean`, :meth:`~Checker.integer`,
  :meth:`~Checker.number`, :meth:`~Checker.choice` and :meth:`~Checker.path` say what was
  expected and what came (``ga.population: expected an integer >= 2, got 1``);
* an **item** of a model file (``rod 'cd'``, ``load case 'tip'``, ``precision point #2``) and
  a quantity in it: :meth:`~Checker.item_keys`, :meth:`~Checker.item_table`,
  :meth:`~Checker.item_number`, :meth:`~Checker.vector` and :meth:`~Checker.directions` say
  what the quantity must be (``rod 'cd': E must be finite, got inf``).

Values are quoted by :func:`show` in the key-path wording (as TOML writes them) and by
``repr`` in the item wording.
"""

from __future__ import annotations

import json
import math
import reprlib
from pathlib import Path

import numpy as np

from .errors import VGTError

#: largest ratio of the longest rod to the shortest (beyond it the stiffness matrix mixes
#: scales that double precision cannot resolve)
LENGTH_RATIO = 1e12

_TYPE_NAMES = {str: "a string", bool: "a boolean", int: "an integer", float: "a number",
               list: "a list", dict: "a table"}


def read_text(path: Path, what: str, error: type[Exception]) -> str:
    """The UTF-8 text of the file ``path`` (a ``what``, e.g. "model file"); a file that
    cannot be read or is not UTF-8 raises ``error`` with one line naming it."""
    try:
        return path.read_text(encoding="utf-8")
    except OSError as exc:
        raise error(f"{path}: cannot read {what} ({exc.strerror})") from None
    except UnicodeDecodeError as exc:
        raise error(f"{path}: not UTF-8 text ({exc.reason} at byte {exc.start})") from None


#: how much of a value a message quotes: list items, nesting depth, characters
SHOWN_ITEMS, SHOWN_DEPTH, SHOWN_CHARS = 6, 3, 80

_BRIEF = reprlib.Repr()
_BRIEF.maxlevel, _BRIEF.maxlist, _BRIEF.maxtuple = SHOWN_DEPTH, SHOWN_ITEMS, SHOWN_ITEMS
_BRIEF.maxdict, _BRIEF.maxstring, _BRIEF.maxother = SHOWN_ITEMS, SHOWN_CHARS, SHOWN_CHARS


def show(value, depth: int = SHOWN_DEPTH) -> str:
    """A value as a message quotes it: strings in double quotes, the rest as TOML-ish; a
    long or deeply nested list is cut short (``[1, 2, ...]``), so a message stays short."""
    if isinstance(value, str):
        text = json.dumps(value)
        return text if len(text) <= SHOWN_CHARS else text[:SHOWN_CHARS] + '..."'
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, list):
        if depth == 0:
            return "[...]"
        items = [show(x, depth - 1) for x in value[:SHOWN_ITEMS]]
        return "[" + ", ".join(items + ["..."] * (len(value) > SHOWN_ITEMS)) + "]"
    if isinstance(value, dict):
        return "a table"
    return brief(value)


def brief(value) -> str:
    """``repr(value)`` cut short like :func:`show` (the item wording of model files)."""
    return _BRIEF.repr(value)


def positive_float(value) -> float | None:
    """``value`` as a float when it is a positive finite number — an integer or a float
    (NumPy's too), not a boolean — else None: the one test of a force or stroke limit and of
    a requirement, wherever one is given (a study file, :meth:`Limits.of
    <vgtcore.correction.limits.Limits.of>`, a command-line flag); each caller words its own
    refusal."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        return None
    try:
        value = float(value)
    except OverflowError:  # an integer beyond the float range
        return None
    return value if math.isfinite(value) and value > 0 else None


def type_name(value) -> str:
    """``a string``, ``a list``, ... for the file types; the Python type name otherwise."""
    for t, name in _TYPE_NAMES.items():
        if type(value) is t:
            return name
    return type(value).__name__


class Checker:
    """Checks that raise ``error`` with one line naming ``source`` and the place (see module)."""

    def __init__(self, source, error: type[Exception]):
        self.source, self.error = source, error

    def fail(self, where: str, message: str):
        """Raise ``<source>: <where>: <message>`` (``<source>: <message>`` when where is empty)."""
        raise self.error(f"{self.source}: {where + ': ' if where else ''}{message}")

    def relay(self, where: str, call, *args):
        """``call(*args)``, a :class:`~vgtcore.errors.VGTError` it raises (e.g. a model file
        that a study names is invalid) reported at ``where``."""
        try:
            return call(*args)
        except VGTError as exc:
            self.fail(where, str(exc))

    # -- a value at a key path: "expected …, got …" -----------------------------------
    def keys(self, table: dict, allowed: set, where: str):
        """Every key of ``table`` (at key path ``where``, "" at the top) is allowed."""
        for key in table:
            if key not in allowed:
                path = f"{where}.{key}" if where else key
                self.fail(path, f"unknown key (allowed{' in ' + where if where else ''}: "
                          f"{', '.join(sorted(allowed))})")

    def _expect(self, value, what: str, where: str):
        if value is None:
            got = "nothing"
        elif isinstance(value, (dict, list)):
            got = type_name(value)
        else:
            got = show(value)
        self.fail(where, f"expected {what}, got {got}")

    def table(self, value, where: str) -> dict:
        if not isinstance(value, dict):
            self._expect(value, "a table", where)
        return value

    def list(self, value, where: str) -> list:
        if not isinstance(value, list):
            self._expect(value, "a list", where)
        return value

    def string(self, value, where: str) -> str:
        if not isinstance(value, str):
            self._expect(value, "a string", where)
        return value

    def boolean(self, value, where: str) -> bool:
        if not isinstance(value, bool):
            self._expect(value, "true or false", where)
        return value

    def integer(self, value, where: str, lower=None) -> int:
        """An integer (not a boolean), at least ``lower`` when given."""
        if isinstance(value, bool) or not isinstance(value, int):
            self._expect(value, "an integer", where)
        if lower is not None and value < lower:
            self.fail(where, f"expected an integer >= {lower:g}, got {value}")
        return value

    def number(self, value, where: str, lower=None) -> float:
        """A finite number (an integer or a float, not a boolean), at least ``lower`` when
        given, as a float."""
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self._expect(value, "a number", where)
        value = float(value)
        if not math.isfinite(value):
            self.fail(where, f"expected a finite number, got {value}")
        if lower is not None and value < lower:
            self.fail(where, f"expected a number >= {lower:g}, got {value:g}")
        return value

    def choice(self, value, where: str, allowed) -> str:
        """One of the strings ``allowed``."""
        if not isinstance(value, str) or value not in allowed:
            self.fail(where, f"expected one of {', '.join(allowed)}, got {show(value)}")
        return value

    def path(self, value, where: str, base: Path) -> Path:
        """A file that exists, named relative to the folder ``base`` of the input file."""
        if value is None:
            self.fail(where, "missing (give a path relative to the study file)")
        p = base / self.string(value, where)
        if not p.is_file():
            self.fail(where, f"no such file {show(value)} (looked for {p})")
        return p

    # -- an item and a quantity in it: "<quantity> must be …" -------------------------
    def item_keys(self, table: dict, allowed: set, where: str):
        """Every key of the item ``where`` is allowed; the first unknown one (sorted) named."""
        unknown = sorted(set(table) - allowed)
        if unknown:
            self.fail(where, f"unknown key {unknown[0]!r} (allowed: {', '.join(sorted(allowed))})")

    def item_table(self, value, where: str) -> dict:
        """The item ``where`` is given, and is a table of keys."""
        if value is None:
            self.fail(where, "missing")
        if not isinstance(value, dict):
            self.fail(where, "must be a table of keys")
        return value

    def item_number(self, value, where: str, name: str, positive: bool = False,
                    nonnegative: bool = False, allow_nan: bool = False) -> float:
        """Quantity ``name`` of the item ``where``: a finite number (positive, or not negative,
        when asked), as a float; a float NaN passes as it is with ``allow_nan`` (no bound)."""
        if allow_nan and isinstance(value, float) and math.isnan(value):
            return value
        quantity = f"{name} must"
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.fail(where, f"{quantity} be a number, got {brief(value)}")
        try:
            value = float(value)
        except OverflowError:  # a JSON integer beyond the float range
            self.fail(where, f"{quantity} be finite, got an integer too large for a float")
        if not math.isfinite(value):
            self.fail(where, f"{quantity} be finite, got {value!r}")
        if positive and not value > 0:
            self.fail(where, f"{quantity} be positive, got {value!r}")
        if nonnegative and value < 0:
            self.fail(where, f"{quantity} not be negative, got {value!r}")
        return value

    def vector(self, value, dim: int, where: str) -> list[float]:
        """``dim`` finite numbers (coordinates, a force, gravity) at the item ``where``."""
        if not isinstance(value, list) or len(value) != dim:
            got = len(value) if isinstance(value, list) else type(value).__name__
            self.fail(where, f"needs {dim} numbers (dim = {dim}), got {got}")
        return [self.item_number(x, where, f"component {k + 1}") for k, x in enumerate(value)]

    def directions(self, letters, allowed: str, where: str) -> list[int]:
        """A list of distinct direction letters out of ``allowed`` (the model's, e.g. "xy"),
        as their positions in ``allowed`` (the DOF directions)."""
        if isinstance(letters, str) or not isinstance(letters, list) or not letters:
            self.fail(where, "give a list of direction letters such as [\"x\", \"y\"]")
        out = []
        for d in letters:
            if not isinstance(d, str) or len(d) != 1 or d not in allowed:
                self.fail(where, f"unknown dof letter {brief(d)} (use {', '.join(allowed)})")
            if allowed.index(d) in out:
                self.fail(where, f"dof letter {d!r} given twice")
            out.append(allowed.index(d))
        return out


def check_rod_lengths(v: Checker, rod_ids, a: np.ndarray, b: np.ndarray) -> None:
    """Every rod (ends ``a``, ``b`` (rods, dim), ids ``rod_ids``) is longer than round-off of
    its own end coordinates (nodes at 1e6 m need more than 1e-6 m between them), its length
    a finite number (computed without squaring overflow) and no more than
    :data:`LENGTH_RATIO` times the shortest: a mistyped coordinate blames its own rod."""
    with np.errstate(over="ignore", invalid="ignore"):
        r = b - a
        scale = np.abs(r).max(axis=1)
        unit = r / np.where(scale > 0, scale, 1.0)[:, None]                # no overflow
        lengths = scale * np.sqrt(np.einsum("ij,ij->i", unit, unit))
        size = np.maximum(np.abs(a).max(axis=1), np.abs(b).max(axis=1))
    for k in np.flatnonzero(~np.isfinite(lengths) | ~(lengths > 1e-12 * np.maximum(size, 1.0))):
        if not np.isfinite(lengths[k]):
            v.fail(f"rod {rod_ids[k]!r}", "its length overflows (coordinates too far apart)")
        v.fail(f"rod {rod_ids[k]!r}", "zero length (its two nodes coincide)")
    longest, shortest = int(np.argmax(lengths)), int(np.argmin(lengths))
    if lengths[longest] > LENGTH_RATIO * lengths[shortest]:
        v.fail(f"rod {rod_ids[longest]!r}", f"{lengths[longest]:.3g} m long, more than "
               f"{LENGTH_RATIO:.0e} times rod {rod_ids[shortest]!r} ({lengths[shortest]:.3g} m): "
               f"double precision cannot resolve both (a mistyped coordinate?)")
