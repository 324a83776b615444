"""Step A of the safe fall: the offline library (Sec. 5.4, A.1–A.3).

* :mod:`.offline` — the library, its sampling and its parallel builds (local processes or
  Dask); :mod:`.backward` the work of one chunk: desired floor configurations, integrated
  backward with the active joints locked to φ̄_C, the braking relation (5.14) over a range of
  active velocities, backward free fall to φ̄_A;
* :mod:`.libfile` — the file format: JSON metadata and arrays in an ``.npz`` without pickle,
  a hash of the robot and parameters, refused when it does not match; :mod:`.archive` the
  same distrust for the floor planner's library files;
* :mod:`.builders` — the libraries of a run: one requested change, a range of changes, a region
  of initial states (:mod:`.region`);
* :mod:`.accuracy` — the held-out accuracy of a library's look-up.
"""
