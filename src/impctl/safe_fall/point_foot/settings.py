"""Safe-fall settings of a robot: the lean angles of Eq. (5.17) and the library's sampling box.

Read from the robot sidecar's ``[safe_fall]`` table; every key is optional::

    [safe_fall]
    phi_A_deg = 30.0            # fall detected, first impulse set (Eq. 5.17)
    phi_C_deg = 70.0            # braking set, active joints locked (Eq. 5.17)
    phi_E_deg = 90.0            # on the ground (Eq. 5.17)
    yaw_joint = "alpha"         # rotation about the vertical through the contact
    tilt_joint = "beta"         # the passive joint solved for phi = phi_E at the floor
    q0_deg = [...]              # default initial state, seed coordinates (Eq. 5.18)
    v0_deg_s = [...]
    # library sampling box (Step A): half-widths around the nominal solution's floor state
    # and its active velocities at C. Measured (bench/README.md): 60/30/120/400 leaves the
    # seed's algorithm alone 8-12 deg off on humanoid7; 15/10/30/100 brings it within 1 deg
    # of a +20 deg request and raises the share of samples that fall back to phi_A.
    active_angle_halfwidth_deg = 15.0
    free_passive_halfwidth_deg = 10.0
    passive_velocity_halfwidth_deg_s = 30.0
    active_velocity_C_halfwidth_deg_s = 100.0
    t_max = 0.5                 # longest segment A->C, C->E (and backward) [s]
    t_detect = 10.0             # longest time from the initial state to phi_A [s]
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING

from impctl.errors import SidecarError

if TYPE_CHECKING:
    from impctl.robot import Robot

__all__ = ["SafeFallSettings", "settings_for"]


@dataclass(frozen=True)
class SafeFallSettings:
    """Lean angles and sampling ranges of the safe-fall planner (degrees as in the seed)."""

    phi_A_deg: float = 30.0
    phi_C_deg: float = 70.0
    phi_E_deg: float = 90.0
    yaw_joint: str = "alpha"
    tilt_joint: str = "beta"
    q0_deg: tuple[float, ...] | None = None
    v0_deg_s: tuple[float, ...] | None = None
    active_angle_halfwidth_deg: float = 15.0
    free_passive_halfwidth_deg: float = 10.0
    passive_velocity_halfwidth_deg_s: float = 30.0
    active_velocity_C_halfwidth_deg_s: float = 100.0
    t_max: float = 0.5
    t_detect: float = 10.0

    def as_dict(self) -> dict:
        """JSON-able dictionary (for library metadata)."""
        return asdict(self)


def settings_for(robot: Robot) -> SafeFallSettings:
    """The robot's safe-fall settings from its sidecar.

    Raises:
        SidecarError: No contact frame, unknown joints or keys, or inconsistent angles.
    """
    if robot.contact_frame is None:
        raise SidecarError(
            f"robot {robot.name} has no contact frame: the safe-fall planner needs the point the "
            'robot pivots on; set [contact] frame = "<frame>" in its sidecar'
        )
    raw = dict(robot.sidecar.tables.get("safe_fall", {}))
    valid = set(SafeFallSettings.__dataclass_fields__)
    unknown = set(raw) - valid
    if unknown:
        raise SidecarError(
            f"[safe_fall] of {robot.name}: unknown key(s) {sorted(unknown)}; valid keys are: "
            + ", ".join(sorted(valid))
        )
    for k in ("q0_deg", "v0_deg_s"):
        if k in raw:
            raw[k] = tuple(float(x) for x in raw[k])
    s = SafeFallSettings(**raw)
    if not 0.0 < s.phi_A_deg < s.phi_C_deg < s.phi_E_deg <= 90.0:
        raise SidecarError(
            f"[safe_fall] of {robot.name}: need 0 < phi_A < phi_C < phi_E <= 90 deg, got "
            f"{s.phi_A_deg}, {s.phi_C_deg}, {s.phi_E_deg}"
        )
    for j in (s.yaw_joint, s.tilt_joint):
        if j not in robot.passive_names:
            raise SidecarError(
                f"[safe_fall] of {robot.name}: {j!r} is not a passive joint; passive joints are: "
                + ", ".join(robot.passive_names)
            )
    return s
