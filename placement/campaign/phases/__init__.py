"""The phases of a campaign, in the order the runner calls them.

``configurations`` (phase 1: the configurations from files, direct or inverse problems,
every setting probed), ``precompute`` (phase 2: the scenario set in checkpointed chunks),
``searches`` (phase 3: every method at every u), ``workspace`` (β of placements anywhere in
the actuator box, its maximization) and ``refine`` (refinement rounds and the final check).

May import :mod:`placement.campaign.study`, :mod:`placement.campaign.folder`, the search and
parallel layers and vgtcore; never the tables or the report.
"""
