"""The seed's safe-fall algorithm on its own model (Secs. 5.2–5.5).

A point foot held by three passive z-x-z Euler joints, ideal or high-gain impulses, the fall
direction ψ at φ̄_E.

* :mod:`.flow` (and the batched :mod:`._batch_flow`) — the free fall and the fall with the active
  joints locked, integrated to a lean angle φ (Eqs. 5.3–5.4), forward or backward in time;
* :mod:`.settings` — the angles and tolerances of the algorithm (φ̄_A, φ̄_C, φ̄_E; Sec. 5.5);
* :mod:`.planner` — the hybrid controllers of the three runs (default fall, one-brake baseline,
  two impulse sets);
* :mod:`.online` — Step B: the first impulse set (5.16) from the looked-up library state, the
  braking set at φ̄_C, the shooting correction; its records (:class:`Shot`, :class:`Decision`)
  in :mod:`.records`; :mod:`.nominal` the default fall;
* :mod:`.shooting` — the shooting step (finite-difference Jacobian, step, backtracking) that the
  correction and the within-limits SQP both iterate;
* :mod:`.lookup`, :mod:`.kdtree` (+ the Numba kernels :mod:`._kernels`) — the nearest-state
  look-up (5.15) and impctl's tangent-plane look-up on a compiled KD-tree;
* :mod:`.figures` — the fall's plots.
"""
