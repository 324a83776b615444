"""Steps A.1–A.3 for a chunk of samples: floor states, braking undone, backward free fall.

The worker side of :func:`~impctl.safe_fall.library.offline.build_library`: a picklable
:class:`ChunkJob` (shipped to processes or Dask workers) and :func:`solve_chunk`, which solves
the floor configuration of each floor sample (A.1, :func:`floor_configuration`), integrates it
backward locked to φ̄_C, undoes the braking impulse for each braking sample (A.2, Eq. 5.14)
and integrates backward in free fall to φ̄_A (A.3), in one batch.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import brentq

from impctl.errors import LibraryError
from impctl.impulse import jump_from_active_velocities, partition
from impctl.safe_fall.point_foot._batch_flow import free_fall_to_phi_batch
from impctl.safe_fall.point_foot.flow import FallFlow, FlowResult
from impctl.safe_fall.point_foot.settings import SafeFallSettings, settings_for

if TYPE_CHECKING:
    from impctl.robot import Robot

__all__ = [
    "ChunkJob",
    "floor_configuration",
    "reference_floor_state",
    "robot_from_job",
    "sampling_halfwidths",
    "solve_chunk",
]

FloatArray = NDArray[np.float64]


def floor_configuration(
    flow: FallFlow,
    settings: SafeFallSettings,
    q_guess: FloatArray,
    psi_target: float,
) -> FloatArray | None:
    """Solve the yaw and tilt joints so that φ(q) = φ̄_E and ψ(q) = ψ* (step A.1).

    The tilt joint is found by a bracketed root search of φ = φ̄_E near its guess, then the yaw
    joint (a rotation about the vertical through the contact) is shifted by ψ* − ψ(q), which
    rotates the whole robot and leaves φ unchanged. Returns None if no root is bracketed.
    """
    robot = flow.robot
    iy = robot.coordinate_names.index(settings.yaw_joint)
    it = robot.coordinate_names.index(settings.tilt_joint)
    phi_E = math.radians(settings.phi_E_deg)
    q = np.array(q_guess, dtype=float)

    def g(b: float) -> float:
        q[it] = b
        return flow.phi(q) - phi_E

    b0 = float(q_guess[it])
    root = None
    for width in (0.25, 0.5, 1.0):
        lo, hi = b0 - width, b0 + width
        try:
            if g(lo) * g(hi) < 0:
                root = brentq(g, lo, hi, xtol=1e-13)
                break
        except ValueError:
            continue
    if root is None:
        return None
    q[it] = root
    q[iy] += psi_target - flow.psi(q)
    return q


def reference_floor_state(
    robot: Robot, q0: FloatArray, v0: FloatArray, settings: SafeFallSettings | None = None
) -> tuple[FloatArray, FloatArray]:
    """Floor state of the one-brake fall: free fall to φ̄_A, brake, locked to φ̄_E."""
    s = settings or settings_for(robot)
    flow = FallFlow(robot)
    a = flow.to_phi(q0, v0, math.radians(s.phi_A_deg), t_max=s.t_detect)
    if a is None:
        raise LibraryError(f"{robot.name} does not reach phi_A = {s.phi_A_deg} deg from q0")
    part = partition(robot.mass_matrix(a.q), robot.passive_idx, robot.active_idx)
    vb = jump_from_active_velocities(part, a.v, np.zeros(robot.na))
    e = flow.to_phi(a.q, vb, math.radians(s.phi_E_deg), locked=True, t_max=s.t_max)
    if e is None:
        raise LibraryError(f"{robot.name} does not reach phi_E = {s.phi_E_deg} deg after braking")
    return e.q, e.v


@dataclass(frozen=True)
class ChunkJob:
    """One chunk of a build: its floor and braking samples, the robot and settings (picklable)."""

    urdf: str
    sidecar: str | None
    locked: tuple[tuple[str, float], ...]
    settings: dict[str, Any]
    floor_rows: list[list[float]]
    brake_rows: list[list[float]]
    psi_target: float
    centre_q: list[float]
    centre_v: list[float]
    centre_vC: list[float]
    first_index: int
    rtol: float
    method: str = "batch"
    halfwidths: tuple[float, float, float, float] | None = None


def sampling_halfwidths(
    s: SafeFallSettings, override: tuple[float, float, float, float] | None
) -> tuple[float, float, float, float]:
    """The sampling box's half-widths [deg, deg, deg/s, deg/s]: the override or the settings'."""
    if override is not None:
        return override
    return (
        s.active_angle_halfwidth_deg,
        s.free_passive_halfwidth_deg,
        s.passive_velocity_halfwidth_deg_s,
        s.active_velocity_C_halfwidth_deg_s,
    )


def robot_from_job(job: ChunkJob) -> Robot:
    """The job's robot, rebuilt in the worker from its URDF, sidecar and locked joints."""
    from impctl.robot.model import Robot
    from impctl.robot.sidecar import load_sidecar

    side = load_sidecar(Path(job.sidecar)) if job.sidecar else None
    return Robot(Path(job.urdf), side, extra_locked=dict(job.locked))


def solve_chunk(job: ChunkJob) -> dict[str, Any]:
    """Solve A.1–A.3 for a chunk of floor samples; returns arrays (rows of failures dropped)."""
    robot = robot_from_job(job)
    fields: dict[str, Any] = {
        k: (tuple(v) if isinstance(v, list) else v) for k, v in job.settings.items()
    }
    s = SafeFallSettings(**fields)
    flow = FallFlow(robot, rtol=job.rtol, max_step=0.05)
    n = robot.nv
    p, a = robot.passive_idx, robot.active_idx
    iy = robot.coordinate_names.index(s.yaw_joint)
    it = robot.coordinate_names.index(s.tilt_joint)
    free_p = [i for i in p if i not in (iy, it)]
    phi_A, phi_C = math.radians(s.phi_A_deg), math.radians(s.phi_C_deg)
    cq = np.array(job.centre_q)
    cv = np.array(job.centre_v)
    hw_a, hw_fp, hw_pv, hw_vc = (math.radians(x) for x in sampling_halfwidths(s, job.halfwidths))
    out: dict[str, list] = {k: [] for k in ("qB", "vB", "qE", "vE", "vC", "index", "tBE")}
    brake = np.asarray(job.brake_rows, float)
    vCa_all = np.asarray(job.centre_vC) + hw_vc * (2 * brake - 1)
    # A.1 and A.2 per floor sample; A.3 for all braked states of the chunk at once
    starts: list[tuple[int, int, FloatArray, FloatArray, FlowResult]] = []
    braked: list[FloatArray] = []
    for k, row in enumerate(job.floor_rows):
        u = np.asarray(row, float)
        qE = cq.copy()
        qE[a] += hw_a * (2 * u[: len(a)] - 1)
        qE[free_p] += hw_fp * (2 * u[len(a) : len(a) + len(free_p)] - 1)
        vE = np.zeros(n)
        vE[p] = cv[p] + hw_pv * (2 * u[len(a) + len(free_p) :] - 1)
        qE = floor_configuration(flow, s, qE, job.psi_target)
        if qE is None:
            continue
        d = flow.to_phi(qE, vE, phi_C, locked=True, backward=True, t_max=s.t_max)
        if d is None:
            continue
        part = partition(robot.mass_matrix(d.q), p, a)
        for j in range(len(brake)):
            starts.append((k, j, qE, vE, d))
            braked.append(jump_from_active_velocities(part, d.v, vCa_all[j]))
    ends: list[FlowResult | None]
    if job.method == "batch":
        ends = free_fall_to_phi_batch(
            flow,
            np.array([d.q for (_, _, _, _, d) in starts], float).reshape(-1, n),
            np.array(braked, float).reshape(-1, n),
            phi_A,
            backward=True,
            t_max=s.t_max,
            rtol=job.rtol,
            max_step=0.05,
        )
    else:  # one state at a time through FallFlow.to_phi (the reference)
        ends = [
            flow.to_phi(d.q, vC, phi_A, backward=True, t_max=s.t_max)
            for (_, _, _, _, d), vC in zip(starts, braked)
        ]
    for (k, j, qE, vE, d), b in zip(starts, ends):
        if b is None:
            continue
        out["qB"].append(b.q)
        out["vB"].append(b.v)
        out["qE"].append(qE)
        out["vE"].append(vE)
        out["vC"].append(vCa_all[j])
        out["index"].append((job.first_index + k) * len(brake) + j)
        out["tBE"].append(-(b.dt + d.dt))
    m = len(out["qB"])
    width = {"qB": n, "vB": n, "qE": n, "vE": n, "vC": len(a)}
    res: dict[str, Any] = {key: np.array(out[key], float).reshape(m, w) for key, w in width.items()}
    res["index"] = np.array(out["index"], dtype=int).reshape(m)
    res["tBE"] = np.array(out["tBE"], dtype=float).reshape(m)
    return res
