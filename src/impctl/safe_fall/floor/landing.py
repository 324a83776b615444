"""Where a fall ends: the landing direction at the first impact of a non-foot body.

The seed measures the fall direction ψ at φ̄_E = 90° (Eq. 5.4), on a model whose only contact is
the pivot. On a floor where every body pushes, the torso (or an arm, a knee) reaches the floor
long before φ = 90°; what follows is a different motion. The **landing** of a fall is measured
at the first instant t_L at which a body other than the feet (the stance sole and, in double
support, the other foot) touches the floor:

* the **landing direction** ψ_L: the azimuth of the centre of mass c(t_L) seen from the initial
  pivot p₀ (the contact point at fall detection), ψ_L = atan2(c_y − p₀_y, c_x − p₀_x);
* the azimuth of the **impact point** r(t_L) (the first contact point of that body) from p₀;
* the impact time t_L (from fall detection) [s], the body (its URDF link), its **normal speed**
  −ṙ_z just before the impact [m/s], and the **peak contact force** on non-foot bodies within
  :data:`IMPACT_WINDOW` after t_L [N] (the engine's soft-contact number, a comparison between
  falls on the same model, not a prediction of a load cell);
* beside them, ψ(φ̄_E), the seed's number, with φ and ψ measured as in Eq. (5.4) from the moving
  pivot site (None when the fall never reaches φ̄_E within the horizon).

Everything is read from MuJoCo's sensors (:func:`build_contact_model` with
``every_body_pushes=True``): one floor-contact sensor per non-foot geom, the centre of mass and
the pivot site. :func:`landing_directions` reads only the landing direction of many rollouts at
once (the planners' cost); :func:`landing_of` the whole record of one.

A **landing curve** is the change of the landing direction along a family of profiles scaled by
s (:mod:`.floor_library`), tabulated at a few scales. It jumps where another body lands first:
:func:`curve_pieces` splits it there (and where it leaves the URDF limits), :func:`crossings`
gives where a piece reaches a change and its margin to the nearer jump, :func:`piece_reach`
the changes a piece reaches at a given margin from its jumps.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from impctl.errors import ContactModelError
from impctl.safe_fall.floor.mujoco_model import ContactModel

__all__ = [
    "GAP_DEG",
    "IMPACT_WINDOW",
    "CurvePiece",
    "Landing",
    "crossings",
    "crossings_in",
    "curve_pieces",
    "pair_table",
    "landing_directions",
    "landing_of",
    "piece_reach",
    "state_of",
    "union",
]

FloatArray = NDArray[np.float64]

#: Window after the first non-foot impact in which its peak contact force is read [s].
IMPACT_WINDOW = 0.1
#: The state vector the landing measure's rollouts record (time first, then qpos, qvel, ...).
STATE_SPEC = mujoco.mjtState.mjSTATE_FULLPHYSICS


@dataclass(frozen=True)
class Landing:
    """The landing of one fall (see the module docstring).

    Attributes:
        landed: Whether a non-foot body reached the floor within the horizon.
        t_impact: Impact time from fall detection [s] (the horizon if not landed).
        body: URDF link of the first non-foot body on the floor ("" if not landed).
        com_azimuth_deg: Landing direction ψ_L, azimuth of the centre of mass from the initial
            pivot [deg].
        point_azimuth_deg: Azimuth of the impact point from the initial pivot [deg].
        impact_point: The impact point, shape (3,) [m] (world).
        com: The centre of mass at the impact, shape (3,) [m].
        normal_speed: Speed of the impact point towards the floor just before the impact [m/s].
        peak_force: Peak normal contact force on non-foot bodies in the impact window [N].
        psi_E_deg: ψ at φ̄_E (Eq. 5.4), the seed's number (None: φ̄_E not reached) [deg].
        pivot: The initial pivot p₀, shape (3,) [m].
    """

    landed: bool
    t_impact: float
    body: str
    com_azimuth_deg: float
    point_azimuth_deg: float
    impact_point: FloatArray
    com: FloatArray
    normal_speed: float
    peak_force: float
    psi_E_deg: float | None
    pivot: FloatArray

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready record (arrays as lists)."""
        out = asdict(self)
        for k in ("impact_point", "com", "pivot"):
            out[k] = [float(x) for x in np.asarray(out[k])]
        return out


def _require_sensors(cm: ContactModel) -> None:
    if not cm.every_body_pushes or cm.com_sensor < 0:
        raise ContactModelError(
            "the landing measure needs the contact model in which every body pushes: "
            "build_contact_model(robot, every_body_pushes=True)"
        )
    if len(cm.body_geoms) == 0:
        raise ContactModelError(
            f"{cm.robot.name} has no collision geometry besides its feet: no body can land"
        )


def state_of(cm: ContactModel, data: mujoco.MjData) -> FloatArray:
    """The full physics state of ``data`` (the start of a rollout), shape (nstate,)."""
    n = mujoco.mj_stateSize(cm.model, STATE_SPEC)
    out = np.empty(n)
    mujoco.mj_getState(cm.model, data, out, STATE_SPEC)
    return out


def _found(cm: ContactModel, sensordata: FloatArray) -> NDArray[np.bool_]:
    """Per rollout and step: whether any non-foot geom touches the floor, shape (..., nstep)."""
    return np.any(sensordata[..., cm.body_sensors] > 0.0, axis=-1)


def landing_directions(
    cm: ContactModel, sensordata: FloatArray, pivot: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Landing directions of a batch of rollouts (the planners' cost).

    Args:
        cm: The contact model (every body pushes).
        sensordata: ``mujoco.rollout`` sensor output, shape (nbatch, nstep, nsensordata).
        pivot: The initial pivot p₀ of each rollout, shape (nbatch, 3) or (3,) [m].

    Returns:
        (ψ_L [rad], impact step index) per rollout, shapes (nbatch,); a rollout that does not
        land within its steps has ψ_L = NaN and index −1.
    """
    _require_sensors(cm)
    hit = _found(cm, sensordata)
    landed = hit.any(axis=1)
    k = np.where(landed, hit.argmax(axis=1), -1)
    rows = np.arange(len(k))
    com = sensordata[rows, np.maximum(k, 0), cm.com_sensor : cm.com_sensor + 3]
    rel = com - np.broadcast_to(np.asarray(pivot, float), com.shape)
    psi = np.arctan2(rel[:, 1], rel[:, 0])
    return np.where(landed, psi, np.nan), k


def _azimuth_deg(x: FloatArray, p0: FloatArray) -> float:
    return math.degrees(math.atan2(float(x[1] - p0[1]), float(x[0] - p0[0])))


def landing_of(
    cm: ContactModel,
    start: FloatArray,
    states: FloatArray,
    sensordata: FloatArray,
    phi_E: float,
) -> Landing:
    """The whole landing record of one rollout.

    ``mujoco.rollout`` reads the sensors of the state each step starts from, so
    ``sensordata[i]`` belongs to ``states[i - 1]`` (``start`` for i = 0).

    Args:
        cm: The contact model (every body pushes).
        start: Initial full-physics state (:func:`state_of`), shape (nstate,).
        states: Rollout states, shape (nstep, nstate).
        sensordata: Rollout sensors, shape (nstep, nsensordata).
        phi_E: The seed's end lean angle φ̄_E [rad].

    Returns:
        The landing.
    """
    _require_sensors(cm)
    m = cm.model
    c0 = cm.com_sensor
    pivots = sensordata[:, c0 + 3 : c0 + 6]
    p0 = pivots[0]
    rel = sensordata[:, c0 : c0 + 3] - pivots
    phi = np.arctan2(np.hypot(rel[:, 0], rel[:, 1]), rel[:, 2])
    past = np.flatnonzero(phi >= phi_E)
    psi_E = None if len(past) == 0 else math.degrees(math.atan2(*rel[past[0], [1, 0]]))
    hit = _found(cm, sensordata)
    dt = float(m.opt.timestep)
    if not hit.any():
        end = sensordata[-1, c0 : c0 + 3].copy()
        nan3 = np.full(3, np.nan)
        return Landing(
            False, len(sensordata) * dt, "", math.nan, math.nan, nan3, end, math.nan, 0.0, psi_E, p0
        )
    k = int(hit.argmax())
    at = start if k == 0 else states[k - 1]
    before = start if k <= 1 else states[k - 2]
    d = mujoco.MjData(m)
    mujoco.mj_setState(m, d, at, STATE_SPEC)
    mujoco.mj_forward(m, d)
    body_ids = {g for g, _ in cm.body_geoms}
    link_of = dict(cm.body_geoms)
    best: tuple[float, int] | None = None
    for i in range(d.ncon):
        con = d.contact[i]
        pair = {int(con.geom1), int(con.geom2)}
        if cm.floor_geom in pair and pair & body_ids and (best is None or con.dist < best[0]):
            best = (float(con.dist), i)
    if best is None:  # the sensor's state and the contact list always agree; be explicit
        raise ContactModelError("the landing's contact sensor and contact list disagree")
    con = d.contact[best[1]]
    geom = (set((int(con.geom1), int(con.geom2))) & body_ids).pop()
    point = np.array(con.pos, float)
    mujoco.mj_setState(m, d, before, STATE_SPEC)
    mujoco.mj_forward(m, d)
    jac = np.zeros((3, m.nv))
    mujoco.mj_jac(m, d, jac, None, point, int(m.geom_bodyid[geom]))
    vz = float((jac @ d.qvel)[2])
    window = sensordata[k : k + max(1, round(IMPACT_WINDOW / dt))]
    fz = np.zeros(len(window))
    for a in cm.body_sensors:  # net world force of each geom: found, fx, fy, fz
        fz += np.abs(window[:, a + 3]) * (window[:, a] > 0)
    com = sensordata[k, c0 : c0 + 3].copy()
    return Landing(
        landed=True,
        t_impact=k * dt,
        body=link_of[geom],
        com_azimuth_deg=_azimuth_deg(com, p0),
        point_azimuth_deg=_azimuth_deg(point, p0),
        impact_point=point,
        com=com,
        normal_speed=-vz,
        peak_force=float(fz.max()),
        psi_E_deg=psi_E,
        pivot=p0.copy(),
    )


# ------------------------------------------------------------------ landing curves and jumps


@dataclass(frozen=True)
class CurvePiece:
    """A stretch of a tabulated landing curve Δψ_L(s) without a jump of the landing.

    Attributes:
        k0, k1: First and last tabulated scale of the stretch (indices, k0 < k1).
        low, high: What ends it below k0 and above k1: ``"extreme"`` (the table's end, s = ±1),
            ``"limits"`` (the next scale leaves the URDF limits or does not land) or ``"jump"``
            (the next scale lands more than :data:`GAP_DEG` away: another body lands first).
    """

    k0: int
    k1: int
    low: str
    high: str


#: Largest change between neighbouring tabulated scales that one piece of a curve spans [deg].
GAP_DEG = 2.0


def curve_pieces(
    change: FloatArray, feasible: FloatArray, gap: float = GAP_DEG
) -> list[CurvePiece]:
    """The landing curve split at its jumps and where it leaves the limits (:class:`CurvePiece`).

    Args:
        change: Tabulated change of the landing direction at each scale, shape (S,) [deg].
        feasible: 1 where the scale lands within the limits, shape (S,).
        gap: Largest change between neighbouring scales of one piece [deg].
    """
    ch, ok, n = np.asarray(change, float), np.asarray(feasible) > 0, len(change)

    def cause(k: int) -> str:
        return "extreme" if not 0 <= k < n else "limits" if not ok[k] else "jump"

    out, k = [], 0
    while k < n:
        k0 = k
        while ok[k] and k + 1 < n and ok[k + 1] and abs(ch[k + 1] - ch[k]) <= gap:
            k += 1
        if k > k0:
            out.append(CurvePiece(k0, k, cause(k0 - 1), cause(k + 1)))
        k += 1
    return out


def _arc(ch: FloatArray, p: CurvePiece) -> FloatArray:
    """Distance along piece p's curve from its start, in degrees of change, at k0 … k1."""
    return np.concatenate([[0.0], np.cumsum(np.abs(np.diff(ch[p.k0 : p.k1 + 1])))])


def pair_table(scales: FloatArray, change: FloatArray, pieces: list[CurvePiece]) -> FloatArray:
    """The neighbouring tabulated scales of the pieces, one row each, for :func:`crossings_in`.

    Columns: s₀, s₁, Δψ₀, Δψ₁, the way along the piece to Δψ₀, the piece's whole way [deg],
    whether its low end and its high end are jumps, whether the row is the piece's last.
    """
    rows = []
    ch, sc = np.asarray(change, float), np.asarray(scales, float)
    for p in pieces:
        arc = _arc(ch, p)
        j = np.arange(p.k0, p.k1)
        rows.append(np.column_stack([
            sc[j], sc[j + 1], ch[j], ch[j + 1], arc[:-1], np.full(len(j), arc[-1]),
            np.full(len(j), p.low == "jump"), np.full(len(j), p.high == "jump"), j + 1 == p.k1,
        ]))  # fmt: skip
    return np.vstack(rows) if rows else np.zeros((0, 9))


def crossings_in(table: FloatArray, target: float) -> tuple[FloatArray, FloatArray]:
    """Every crossing of a change by the pieces of a :func:`pair_table`: (scales, margins [deg]).

    Linear between tabulated scales; a tabulated change is one crossing (counted on the row it
    starts). The margin of a crossing is the way the landing has to go along its piece, in
    degrees of change, to the nearer end of the piece that is a jump (∞ if neither is): how
    much the landing may shift before another body lands first.
    """
    s0, s1, c0, c1, a0, way, low, high, last = table.T
    hit = (np.minimum(c0, c1) <= target) & (target <= np.maximum(c0, c1))
    hit &= ~((target == c1) & (c1 != c0) & (last == 0))
    s0, s1, c0, c1, a0, way, low, high = (x[hit] for x in (s0, s1, c0, c1, a0, way, low, high))
    flat = c1 == c0
    w = np.where(flat, 0.5, (target - c0) / np.where(flat, 1.0, c1 - c0))
    a = a0 + np.abs(target - c0)
    margin = np.minimum(np.where(low > 0, a, np.inf), np.where(high > 0, way - a, np.inf))
    return s0 + w * (s1 - s0), margin


def crossings(
    scales: FloatArray, change: FloatArray, p: CurvePiece, target: float
) -> list[tuple[float, float]]:
    """Where piece p reaches a change [deg], its margin to the nearer jump (:func:`crossings_in`).

    Returns:
        (scale, margin [deg]) of every crossing of ``target``.
    """
    s, m = crossings_in(pair_table(scales, change, [p]), target)
    return [(float(x), float(y)) for x, y in zip(s, m, strict=True)]


def piece_reach(change: FloatArray, p: CurvePiece, margin: float) -> tuple[float, float] | None:
    """The changes piece p reaches at scales at least ``margin`` [deg] from its jumps (or None)."""
    ch = np.asarray(change, float)
    arc = _arc(ch, p)
    a0 = margin if p.low == "jump" else 0.0
    a1 = arc[-1] - (margin if p.high == "jump" else 0.0)
    if a0 > a1:
        return None
    seg = ch[p.k0 : p.k1 + 1]
    inner = seg[(arc > a0) & (arc < a1)]
    ends = np.interp([a0, a1], arc, seg)
    vals = np.concatenate([ends, inner])
    return float(vals.min()), float(vals.max())


def union(intervals: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """The union of closed intervals as disjoint sorted intervals."""
    out: list[list[float]] = []
    for lo, hi in sorted(intervals):
        if out and lo <= out[-1][1]:
            out[-1][1] = max(out[-1][1], hi)
        else:
            out.append([lo, hi])
    return [(a, b) for a, b in out]
