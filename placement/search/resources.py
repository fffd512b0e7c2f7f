"""The limits on what one study or search may ask for (:class:`Resources`), checked before
any work starts.

A slip of the keyboard can ask for a grid of 10⁹ configurations, a GA population of 10¹⁰ or
10¹² random samples: hours of work or terabytes of memory before anything fails. So every
such quantity is compared with a limit before the first configuration is solved or the
first placement evaluated, and a request above it is refused with a
:class:`~placement.errors.LimitError` that gives the number asked for, the limit and how to
raise it. The defaults are far above what the bundled studies and benchmarks use:

============== ============================================================ ==============
key            what is counted                                              default
============== ============================================================ ==============
configurations configurations of a study (a grid's size, a sequence, ...)   100,000
population     placements per GA generation                                 100,000
samples        placements the ``random`` method draws                       100,000,000
evaluations    placement × scenario evaluations a run may make (its budget) 10¹¹
memory         bytes of the largest array a run allocates                   half the free
                                                                            memory
============== ============================================================ ==============

A method states what a run of it asks for in :meth:`SearchMethod.demand
<placement.search.driver.SearchMethod.demand>` (a :class:`Demand`), from its options and the
problem's sizes alone; :func:`check_demand` compares it with the :class:`Resources`. Raise a
limit in a study file's ``[resources]`` table, with ``vgt search --limit KEY=VALUE``, or with
``Resources(KEY=VALUE)`` in the library.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields

from placement.errors import LimitError
from placement.search.lazy import available_memory
from placement.search.scenarios import human_bytes

#: how a limit is raised, by default (the library's wording; study files and the command
#: line give their own)
LIBRARY_HINT = "Resources({key}=...)"


@dataclass(frozen=True)
class Resources:
    """The limits (module docstring); ``memory`` None: half of the free memory."""

    configurations: int = 100_000
    population: int = 100_000
    samples: int = 100_000_000
    evaluations: int = 10 ** 11
    memory: int | None = None

    def memory_bytes(self) -> int | None:
        """The memory limit in bytes (None when the free memory cannot be read)."""
        if self.memory is not None:
            return int(self.memory)
        free = available_memory()
        return free // 2 if free else None


#: the keys of :class:`Resources`, in order
RESOURCE_KEYS = tuple(f.name for f in fields(Resources))


@dataclass(frozen=True)
class Demand:
    """What one run of a method asks for: ``counts`` ({limit key: number}, e.g. the GA's
    population), ``evaluations`` (placements it evaluates at most, None when not known in
    advance) and ``memory`` (bytes of its largest array, with what it holds)."""

    counts: dict[str, int] = field(default_factory=dict)
    evaluations: int | None = None
    memory: tuple[int, str] = (0, "")


def human(n: float) -> str:
    """A count as people read it: ``100,000``, ``1e+12`` for the very large."""
    return f"{int(n):,}" if n < 1e15 else f"{n:.3g}"


def refuse(key: str, asked: str, limit: str, hint: str = LIBRARY_HINT, source: str = ""):
    """Raise the :class:`LimitError` of limit ``key``: ``asked`` (what was asked, with its
    number) is above ``limit`` (its value, written); ``source`` (a file) starts the line."""
    raise LimitError(f"{source + ': ' if source else ''}{asked}, more than the limit of "
                     f"{limit} (raise it with {hint.format(key=key)})")


def check_count(key: str, number: int, what: str, resources: Resources, hint: str = LIBRARY_HINT,
                source: str = "") -> None:
    """``number`` of ``what`` (e.g. "configurations") against limit ``key``."""
    limit = getattr(resources, key)
    if number > limit:
        refuse(key, f"{human(number)} {what}", human(limit), hint, source)


def check_demand(name: str, demand: Demand, n_scenarios: int, resources: Resources,
                 hint: str = LIBRARY_HINT, source: str = "") -> None:
    """A run of method ``name`` asking for ``demand`` on ``n_scenarios`` scenarios, against
    ``resources``: its counts, its evaluation budget (× the scenarios) and its memory."""
    for key, number in demand.counts.items():
        what = {"population": "placements per generation",
                "samples": "random placements"}.get(key, key)
        check_count(key, number, f"{what} ({name}.{key})", resources, hint, source)
    if demand.evaluations is not None:
        total = demand.evaluations * n_scenarios
        if total > resources.evaluations:
            refuse("evaluations", f"{name} would evaluate up to {human(total)} placement × "
                   f"scenario pairs ({human(demand.evaluations)} placements × {n_scenarios} "
                   f"scenarios)", human(resources.evaluations), hint, source)
    size, what = demand.memory
    budget = resources.memory_bytes()
    if budget is not None and size > budget:
        limit = human_bytes(budget) + ("" if resources.memory is not None
                                       else " (half the free memory)")
        refuse("memory", f"{name} would hold {human_bytes(size)} in one array ({what})",
               limit, hint, source)
