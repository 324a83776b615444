"""The alternate continuous law of Sec. 3.4.3, Eqs. (3.66)–(3.69), used with impulsive braking.

Same conventions as :mod:`impctl.swingup.xin_kaneda` (θ1 from the horizontal, E zero at the
hanging equilibrium, E_des = 49.05 J). Replacing k_c θ̇2 by k_c θ̈2 in Eq. (3.38),

    τ_c = −(k_p (q_a − c) + k_d a + k_c v̇_a)/(k_d b + k_e (E − E_des))          (3.66)

gives D⁺V = −k_c v_a v̇_a (3.67), ≤ 0 outside ρ(x) (3.68); substituting v̇_a = a + b τ_c,

    τ_c = −(k_p (q_a − c) + (k_d + k_c) a)/((k_d + k_c) b + k_e (E − E_des))      (3.69)

Angle convention: as Eq. (3.38), the continuous (unwrapped) active angle (the k_p term counts
turns); :class:`impctl.policies.Policy` unwraps sampled angles.

The impulses are those of Eq. (3.47) on ρ(x), as in Sec. 3.4.2: use
``StorageFunctionSwingUp(..., law=alternate_torque, impulsive=True)``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from impctl.swingup.holding import active_acceleration_affine
from impctl.swingup.xin_kaneda import StorageGains, _denominator_check, storage_function

if TYPE_CHECKING:
    from impctl.robot import Robot

__all__ = ["alternate_torque"]

FloatArray = NDArray[np.float64]


def alternate_torque(
    robot: Robot, q: FloatArray, v: FloatArray, g: StorageGains, E_des: float, center: float = 0.0
) -> float:
    """τ_c of Eq. (3.69) [N·m] (k_c may depend on V as in :class:`StorageGains`)."""
    k = int(robot.active_idx[0])
    a, b = active_acceleration_affine(robot, q, v)
    Et = robot.energy(q, v) - E_des
    kc = g.kc_of(storage_function(robot, q, v, g, E_des, center))
    den = (g.kd + kc) * b + g.ke * Et
    _denominator_check(den)
    return -(g.kp * (float(q[k]) - center) + (g.kd + kc) * a) / den
