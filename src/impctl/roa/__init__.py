"""Region-of-attraction enlargement (Chapter 4).

* :mod:`~impctl.roa.supervisor` — the impulsive supervisor (Eqs. 4.8–4.13);
* :mod:`~impctl.roa.lyapunov_linear`, :mod:`~impctl.roa.controlled_lagrangian`,
  :mod:`~impctl.roa.ida_pbc` — the stabilisers with their Lyapunov functions;
* :mod:`~impctl.roa.build` — a stabiliser and constraints from a parameter table;
* :mod:`~impctl.roa.level_set` — sampling a level set of V, V̇ < 0 on it, the rollout test;
* :mod:`~impctl.roa.maps`, :mod:`~impctl.roa.statistics`, :mod:`~impctl.roa.figures` —
  ROA maps, their confidence intervals and their figures.
"""
