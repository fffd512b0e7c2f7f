"""placement: where to put the active links of a variable-geometry truss.

Scenario precompute, the batched worst-case objective, the GA driver and exact and greedy
baselines, study files, the campaign runner, reports and the ``vgt`` command line.
Builds on :mod:`vgtcore`; nothing in :mod:`vgtcore` imports this package.
"""
