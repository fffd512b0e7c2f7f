"""The batched worst-case objective of a scenario set.

* :mod:`~placement.search.objective.batched` — ``Objective``: β (or the residual) of many
  placements over every scenario at once, the semidefinite reduction, drop-one and
  one-failure values, the aggregates;
* :mod:`~placement.search.objective.bounded` — its box QPs, where a force or stroke limit
  binds;
* :mod:`~placement.search.objective.measures` — what is aggregated: β or the absolute
  residual;
* :mod:`~placement.search.objective.failures` — one failed link: the Schur-complement
  downdate of every link.

May import :mod:`placement.search.scenarios`, :mod:`placement.search.lazy`,
:mod:`placement.errors` and vgtcore; never the problem, the methods or the campaign.
"""
