"""The correction of static deformations by given active links (eqs 2–30).

* :mod:`~vgtcore.correction.kinds` — the objective kinds (energy, points, component): what
  differs between them, as one ``ObjectiveKind`` object each;
* :mod:`~vgtcore.correction.direct` — the direct formulas of eqs 19–30 (β, the optimal
  elongations and forces, the precision-point error), the reference of the fast form;
* :mod:`~vgtcore.correction.influence` — the fast form: ``QuadraticForm`` (Φ, g, 2V),
  ``CandidateColumns``, ``Influence``;
* :mod:`~vgtcore.correction.components` — components in local axes, the rigid/deformable
  split (eqs 2–17);
* :mod:`~vgtcore.correction.initial_residual` — is there something to correct
  (``NothingToCorrect``)?
* :mod:`~vgtcore.correction.load_columns` — a load combination as columns: its mean, one per
  random rod error;
* :mod:`~vgtcore.correction.random_errors` — the expected correction of random errors and
  its Monte Carlo estimate;
* :mod:`~vgtcore.correction.limits` — force and stroke limits: the bounds of each link;
* :mod:`~vgtcore.correction.bounded` — the correction within those bounds: a batched box QP.

May import :mod:`vgtcore.errors`, :mod:`vgtcore.geometry` and :mod:`vgtcore.initial_strain`;
never :mod:`vgtcore.model`, :mod:`vgtcore.statics` or anything above vgtcore. The public names are
exported by
:mod:`vgtcore` itself (``from vgtcore import correct, Influence``).
"""
