"""The batched worst-case objective of a scenario set.

* :mod:`~placement.search.objective.batched` — ``Objective``: β (or the residual) of many
  placements over every scenario at once, the semidefinite reduction, drop-one and
  one-failure values, the aggregates;
* :mod:`~placement.search.objective.bounded` — its box QPs, where a force or stroke limit
  binds;
* :mod:`~placement.search.objective.measures` — what is aggregated: β or the absolute
  residual;
* :mod:`~placement.search.objective.failures` — one failed link: the Schur-complement
  downdate of every link;
* :mod:`~placement.search.objective.composed` — one failed link with force or stroke limits:
  each placement with a link lost a bounded correction of its own;
* :mod:`~placement.search.objective.sampled` — limits with random load sets: the seeded
  Monte Carlo estimate of the pooled β and its standard errors.

May import :mod:`placement.search.scenarios`, :mod:`placement.search.lazy`,
:mod:`placement.errors` and vgtcore; never the problem, the methods or the campaign.
"""
