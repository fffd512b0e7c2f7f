"""Method options: one dataclass per method, the one schema its checks derive from.

Each search method declares its options as a frozen dataclass whose fields carry their kind
and bounds (:func:`option`). :func:`parse_options` checks a mapping of values against it —
unknown names, types, bounds, choices — and returns the dataclass; ``placement.search.search``
(keyword options), study files (a ``[ga]`` table, ...) and the command line all go through it,
so the three can never disagree about what an option accepts. Messages name the option with
the caller's prefix: ``ga.population: expected an integer >= 2, got 1``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import MISSING, field, fields

#: kinds of option values
KINDS = ("int", "float", "probability", "bool", "choice")


def option(default, kind: str, lower=None, choices: tuple = (), optional: bool = False,
           doc: str = ""):
    """A dataclass field for a method option.

    ``kind``: ``"int"`` / ``"float"`` (with ``lower`` bound), ``"probability"`` (in [0, 1]),
    ``"bool"`` or ``"choice"`` (one of ``choices``); ``optional``: None is accepted (it means
    "derived from the problem", see ``doc``).
    """
    if kind not in KINDS:
        raise ValueError(f"unknown option kind {kind!r}")
    return field(default=default, metadata={"kind": kind, "lower": lower, "choices": choices,
                                            "optional": optional, "doc": doc})


def describe(options_class) -> dict[str, dict]:
    """``{name: {"kind", "lower", "choices", "optional", "default", "doc"}}`` of a class."""
    out = {}
    for f in fields(options_class):
        default = None if f.default is MISSING else f.default
        out[f.name] = {**f.metadata, "default": default}
    return out


def _show(value) -> str:
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, bool):
        return "true" if value else "false"
    return repr(value)


def check_value(value, spec: dict, fail: Callable[[str], None]):
    """``value`` checked against one option's ``spec`` (see :func:`describe`); ``fail`` is
    called with the message (it raises)."""
    kind, lower = spec["kind"], spec["lower"]
    if value is None and spec["optional"]:
        return None
    if kind == "bool":
        if not isinstance(value, bool):
            fail(f"expected true or false, got {_show(value)}")
        return value
    if kind == "choice":
        if not isinstance(value, str) or value not in spec["choices"]:
            fail(f"expected one of {', '.join(spec['choices'])}, got {_show(value)}")
        return value
    if kind == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            fail(f"expected an integer, got {_show(value)}")
        if lower is not None and value < lower:
            fail(f"expected an integer >= {lower:g}, got {value}")
        return int(value)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        fail(f"expected a number, got {_show(value)}")
    value = float(value)
    if not math.isfinite(value):
        fail(f"expected a finite number, got {value}")
    if kind == "probability" and not 0.0 <= value <= 1.0:
        fail(f"expected a probability in [0, 1], got {value:g}")
    if lower is not None and value < lower:
        fail(f"expected a number >= {lower:g}, got {value:g}")
    return value


def parse_options(options_class, values: Mapping, prefix: str, error: type[Exception]):
    """An ``options_class`` instance from ``values`` (defaults for what is not given).

    Raises ``error`` with one line ``<prefix>.<name>: <what is wrong>`` (an unknown name
    lists the known ones).
    """
    spec = describe(options_class)
    out = {}
    for name, value in values.items():
        if name not in spec:
            raise error(f"{prefix}: unknown option {name!r} (options: "
                        f"{', '.join(spec) or 'none'})")

        def fail(message, name=name):
            raise error(f"{prefix}.{name}: {message}")
        out[name] = check_value(value, spec[name], fail)
    return options_class(**out)


def check_options(options, prefix: str, error: type[Exception]) -> None:
    """Check every field of an options dataclass instance (its ``__post_init__``)."""
    for name, spec in describe(type(options)).items():
        def fail(message, name=name):
            raise error(f"{prefix}.{name}: {message}")
        check_value(getattr(options, name), spec, fail)
