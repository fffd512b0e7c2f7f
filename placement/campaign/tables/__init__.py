"""The CSV tables and summary.json a campaign writes.

``write`` (every table and the summary), ``columns`` (column names with units, what β
measures, the links cell), ``actuators`` (what the tables gain with limits, measures and
requirements), ``error_sources`` (failures.csv and random_errors.csv), ``sizing``
(sizing.csv: the worst total axial load and stroke of each link) and ``refinement`` (the
refinement's tables and summary).

May import the study, the phases' results, the output folder, the search layer and vgtcore;
never the report.
"""
