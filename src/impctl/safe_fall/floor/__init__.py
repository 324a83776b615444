"""The safe fall on a floor: the contact engine (MuJoCo, the ``validate`` extra).

* :mod:`.mujoco_model` — the robot as a floating base on a frictional, push-only floor;
* :mod:`.validate` — a plan's impulse sets replayed on that floor (ideal jumps, a rigid impact,
  saturated torque pulses) beside a pinned reference;
* :mod:`.contact_plan` — plans whose every set a floor can carry, on a real foot's edges and
  corners (:mod:`.foot_pivot`).

Importing a module here imports MuJoCo; the command line checks for it first.
"""
