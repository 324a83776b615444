"""Safe fall of humanoid robots (Chapter 5): two sets of impulses change the fall direction.

* :mod:`~impctl.safe_fall.flow` — the two flows of the algorithm (free fall, active joints
  locked) integrated to a lean angle φ, forward or backward in time;
* :mod:`~impctl.safe_fall.library` — Step A, the offline library of states at B built by
  backward integration (A.1–A.3, Eq. 5.14), saved as ``.npz`` without pickle;
* :mod:`~impctl.safe_fall.online` — Step B: nearest library state (5.15), the first impulse set
  (5.16), braking at φ̄_C, locked to the ground; plus impctl's shooting correction;
* :mod:`~impctl.safe_fall.planner` — the controllers for :func:`impctl.simulate` and the three
  runs of Sec. 5.5 (default fall, one-brake baseline, two impulse sets).
"""
