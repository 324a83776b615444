"""The safe fall on a floor: the contact engine (MuJoCo, the ``validate`` extra).

* :mod:`.mujoco_model` — the robot as a floating base on a frictional, push-only floor;
* :mod:`.replay` — a plan's impulse sets replayed on that floor, realised by :mod:`.jumps`
  (ideal jumps, a rigid impact, saturated torque pulses); :mod:`.validate` — the validation
  that plans a fall and replays it beside a pinned reference;
* :mod:`.contact_plan` — plans whose every set a floor can carry, on a real foot's edges and
  corners (:mod:`.foot_pivot`);
* :mod:`.landing` — where a fall ends: the landing direction at the first impact of a non-foot
  body, on the model in which every body pushes;
* the floor planner: :mod:`.profiles` (torque knots, then brakes, rolled out by
  ``mujoco.rollout``), :mod:`.cem` (the CEM and its random-search baseline),
  :mod:`.floor_library` (detection states → profiles → achieved landings; the look-up), and
  :mod:`.robustness` (held-out falls under contact-model variants).

Importing a module here imports MuJoCo; the command line checks for it first.
"""
