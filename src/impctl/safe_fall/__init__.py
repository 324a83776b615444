"""Safe fall of humanoid robots (Chapter 5): two sets of impulses change the fall direction.

The package is five rooms, each a sub-package, and one module on top of them:

* :mod:`~impctl.safe_fall.point_foot` — the seed's algorithm on its point-foot model: the
  free and locked flows to a lean angle, the hybrid controllers of Sec. 5.5, Step B (the
  look-up, the first impulse set, the braking set, the shooting correction) and its index;
* :mod:`~impctl.safe_fall.library` — Step A: the offline library built by backward integration
  (A.1–A.3, Eq. 5.14), its distrustful file format, the libraries of a run (one request, a
  range, a region of initial states) and their held-out accuracy;
* :mod:`~impctl.safe_fall.limits` — the first impulse set within the URDF's velocity and effort
  limits (a bounded SQP), and the point-foot reaction's friction-cone check;
* :mod:`~impctl.safe_fall.floor` — the contact engine (MuJoCo): the floor model, the validation
  of a plan on it, contact-feasible plans on a real foot;
* :mod:`~impctl.safe_fall.ocp` — the optimal-control baseline (SciPy's SLSQP, Crocoddyl's
  box-FDDP on its compiled dynamics behind a guard);
* :mod:`~impctl.safe_fall.run` — a whole safe fall: the library, the online decision and the
  simulated fall, beside the default fall and the seed's one-brake baseline.

Dependencies run one way: ``point_foot`` ← ``library`` ← ``limits`` ← ``run`` ← ``floor``;
``ocp`` needs only ``point_foot``. The command line (``impctl safe-fall``) lives on the runner
floor, in :mod:`impctl.commands.safe_fall`.
"""
