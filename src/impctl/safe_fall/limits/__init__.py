"""Safe-fall plans within the robot's limits.

* :mod:`.within_limits` — the first impulse set chosen inside the URDF's velocity and effort
  limits by a bounded SQP on the fall direction (the seed's Remark 5.5.1 made a constraint);
* :mod:`.problem` — that problem at one state at A: one cached shot and its limits stacked;
* :mod:`.joint_limits` — the velocity boxes, the impulse budgets and the velocity at C, each
  a limit object that gives its constraint rows;
* :mod:`.friction_cone` — the friction cone (and the sole above the floor) as such a limit;
* :mod:`.reachable` — the range of fall directions reachable within the limits;
* :mod:`.contact_check` — whether the point-foot pivot's reaction stays in a friction cone
  with a push-only floor along a plan.
"""
