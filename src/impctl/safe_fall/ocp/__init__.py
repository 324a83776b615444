"""The optimal-control baseline of the safe fall: torques during the whole fall.

* :mod:`.problem` — :class:`~impctl.safe_fall.ocp.problem.FallOCP`, the task and its SLSQP solve;
* :mod:`.common` — what both solvers share (the result, the fall angles with gradients, the
  solver choice);
* :mod:`.box_fddp` and :mod:`.dynamics` — the Crocoddyl solve (box-FDDP; the ``ocp`` extra).
"""
