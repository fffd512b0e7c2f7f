"""What a person reads: the plots, report.html and the exported files, from the CSV files.

``plots`` (every PNG, drawn from the tables alone: ``draw_report``), ``html`` (report.html, one
self-contained page), ``truss_views`` (truss drawings in 2D and 3D), ``refinement_plots``,
``results_folder`` and ``results_reader`` (an output folder as its readers see it, every
cell checked) and ``exports`` (the best placements as VTK files and OpenSeesPy scripts).

May import the tables' column names, the study, the output folder and vgtcore; never the
phases.
"""
