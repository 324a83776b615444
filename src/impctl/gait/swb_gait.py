"""The Synthetic-Wheel Biped's energy-conserving gait (Sec. 7.3.1, Eqs. 7.26–7.29, Fig. 7.3–7.5).

φ(θ) = π − θ + 𝒜 sin(2πθ/β), ψ(θ) = −β sin(πθ/β), θ from −β/2 to β/2. The torso amplitude 𝒜
decides whether a step completes from a given θ̇ⁱ (Fig. 7.3: θⁱ = −11.25°, θ̇ⁱ = 45°/s;
𝒜 = 0.10, 0.08 fail, 𝒜 ≤ 0.06 succeed). The work of each motor over a step is
W_k = ∫ τ_k^θ dθ (Eqs. 7.28–7.29), zero for the gait.
"""

from __future__ import annotations

import math
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from impctl.errors import GaitError
from impctl.gait.conditions import ConditionReport, check_step
from impctl.gait.motion import StepMotion, constrained_motion
from impctl.gait.trajectory_family import swb_step
from impctl.robot.model import Robot

__all__ = [
    "SweepPoint",
    "amplitude_sweep",
    "critical_amplitude",
    "swb_gait_step",
    "with_com",
    "plot_swb",
]


@dataclass
class SweepPoint:
    """One amplitude of the sweep of Fig. 7.3."""

    A: float
    motion: StepMotion

    @property
    def completed(self) -> bool:
        """The step completed (θ̇ never changed sign)."""
        return self.motion.completed


def _beta(robot: Robot, beta: float | None) -> float:
    if beta is not None:
        return beta
    deg = robot.sidecar.tables.get("gait", {}).get("beta_deg")
    if deg is None:
        raise GaitError(f"robot {robot.name}: give beta or set [gait] beta_deg in its sidecar")
    return math.radians(float(deg))


def amplitude_sweep(
    robot: Robot,
    amplitudes: Sequence[float],
    thetadot_i: float,
    beta: float | None = None,
    n_samples: int = 201,
) -> list[SweepPoint]:
    """Constrained motion of one SWB step for each torso amplitude 𝒜 (Fig. 7.3)."""
    b = _beta(robot, beta)
    return [
        SweepPoint(
            float(A), constrained_motion(robot, swb_step(b, float(A)), thetadot_i, n_samples)
        )
        for A in amplitudes
    ]


def critical_amplitude(
    robot: Robot,
    thetadot_i: float,
    lo: float,
    hi: float,
    beta: float | None = None,
    tol: float = 1e-5,
) -> float:
    """The 𝒜 above which the step fails, by bisection on [lo, hi] (lo succeeds, hi fails).

    Raises:
        GaitError: The bracket does not straddle the threshold.
    """
    b = _beta(robot, beta)

    def ok(A: float) -> bool:
        return constrained_motion(robot, swb_step(b, A), thetadot_i, n_samples=3).completed

    if not ok(lo) or ok(hi):
        raise GaitError(f"critical amplitude: A = {lo} must complete a step and A = {hi} must fail")
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
    return 0.5 * (lo + hi)


def swb_gait_step(
    robot: Robot, A: float, thetadot_i: float, beta: float | None = None, n_samples: int = 401
) -> tuple[StepMotion, ConditionReport]:
    """One SWB step and its conditions (7.15)–(7.17) (7.17 via the arc's contact point)."""
    b = _beta(robot, beta)
    m = constrained_motion(robot, swb_step(b, A), thetadot_i, n_samples)
    if not m.completed:
        raise GaitError(f"the SWB step with A = {A} does not complete from {thetadot_i} rad/s")
    return m, check_step(robot, m.q[0], m.v[0], m.q[-1], m.v[-1])


def with_com(robot: Robot, link: str, xyz: Sequence[float]) -> Robot:
    """A copy of ``robot`` with the COM of ``link`` moved to ``xyz`` (for what-if analyses).

    Raises:
        GaitError: Unknown link or a link without an inertial element.
    """
    root = ET.fromstring(robot.urdf_text)
    for ln in root.iter("link"):
        if ln.get("name") == link:
            org = ln.find("inertial/origin")
            if org is None:
                raise GaitError(f"link {link!r} of {robot.name} has no <inertial><origin>")
            org.set("xyz", " ".join(str(float(x)) for x in xyz))
            break
    else:
        names = ", ".join(str(ln.get("name")) for ln in root.iter("link"))
        raise GaitError(f"unknown link {link!r} of {robot.name}; links are: {names}")
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"{robot.name}.urdf"
        path.write_text(ET.tostring(root, encoding="unicode"), encoding="utf-8")
        return Robot(path, robot.sidecar, name=f"{robot.name}_com_{link}")


def plot_swb(sweep: list[SweepPoint], gait: StepMotion, path: Path) -> None:
    """Phase portraits (Fig. 7.3), torques (Fig. 7.4) and generalized torques (Fig. 7.5)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7, 10))
    ax = fig.subplots(3, 1)
    for p in sweep:
        m = p.motion
        ax[0].plot(
            np.degrees(m.s),
            np.degrees(m.v[:, 0]),
            label=f"A = {p.A:.2f} ({'steps' if p.completed else 'fails'})",
        )
    ax[0].set(xlabel="θ [deg]", ylabel="θ̇ [deg/s]", title="Phase portraits (cf. Fig. 7.3)")
    ax[0].legend(fontsize=7)
    for j in range(gait.tau.shape[1]):
        ax[1].plot(gait.t, gait.tau[:, j], label=f"τ{j + 2}")
        ax[2].plot(
            np.degrees(gait.s),
            gait.tau_theta_joint[:, j],
            label=f"τ{j + 2}^θ, W = {gait.work_joint[j]:.1e} J",
        )
    ax[1].set(xlabel="t [s]", ylabel="torque [N·m] (cf. Fig. 7.4)")
    ax[2].set(xlabel="θ [deg]", ylabel="τ^θ [N·m] (cf. Fig. 7.5)")
    ax[1].legend()
    ax[2].legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
