"""The optimal-control baseline of the safe fall: torques during the whole fall.

* :mod:`.problem` — :class:`~impctl.safe_fall.ocp.problem.FallOCP`, the task and its SLSQP solve;
* :mod:`.common` — what both solvers share (the result, the fall angles with gradients, the
  solver choice);
* :mod:`.box_fddp` and :mod:`.dynamics` — the Crocoddyl solve (box-FDDP on Crocoddyl's compiled
  dynamics, or impctl's Python model; the ``ocp`` extra);
* :mod:`.floor_ocp` — :class:`~impctl.safe_fall.ocp.floor_ocp.FloorOCP`, the fall on the floor
  with Crocoddyl's contact models (:mod:`.floor_model`: the free flyer on the stance foot and
  the sole's contact sets; :mod:`.floor_problem`: the shooting problem), every solution
  replayed in MuJoCo with the floor planner's landing measure (the ``ocp`` and ``validate``
  extras);
* :mod:`.pairing` — the guard: Crocoddyl's compiled dynamics against ``pin.aba`` and a KKT
  contact solve, refused with the pairing to install when they disagree.
"""
