"""Safe-fall plans within the robot's limits.

* :mod:`.within_limits` — the first impulse set chosen inside the URDF's velocity and effort
  limits by a bounded SQP on the fall direction (the seed's Remark 5.5.1 made a constraint);
* :mod:`.contact_check` — whether the point-foot pivot's reaction stays in a friction cone
  with a push-only floor along a plan.
"""
