"""The study file and its types: what a campaign is asked to do.

``types`` (``Study`` and its parts), ``reader`` (a study file read and checked in one pass),
``configurations`` (its ``[configurations]`` table), ``loads`` (load sets, random ones, the
``[monte_carlo]`` table), ``limits`` (``[limits]``, ``measure``, ``require``), ``designs``
(grid, Sobol' and LHS sampling designs), ``coordinates`` (node-coordinate files),
``builder`` (studies built in code, written back) and ``schema`` (the study JSON Schema,
shipped as ``schemas/study.schema.json``).

May import :mod:`placement.search`, :mod:`placement.errors` and vgtcore; never the phases,
tables, report or output folder.
"""
