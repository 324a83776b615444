"""The two flows of the safe-fall algorithm, integrated to a lean angle φ (Sec. 5.4).

* free fall: all torques zero (B → C, and the backward step A.3);
* locked: the active joints held fixed (v_a ≡ 0) by whatever torque that takes, so only the
  passive coordinates move: M̂₁ v̇_p = −h_p(q, v) with v_a = 0 (D → E, and step A.1).

Both run forward or backward in time until φ(q) = φ_target (Eq. 5.4), using DOP853 with the
crossing located by :func:`impctl.events.locate_crossing` on the cubic Hermite interpolant of
q over the last step; the state there is obtained by one re-integration (so it lies on the
trajectory) and polished by one Newton step in time. A branch whose φ exceeds ``phi_abort``
(through the floor) is abandoned, and so is one that turns back (|φ − φ_target| grows 5°
above its smallest value). These are the hot loops of the library build, so they call
Pinocchio directly on the robot's model.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray
from scipy.integrate import ode

from impctl.events import crossed, locate_crossing

if TYPE_CHECKING:
    from impctl.robot import Robot

__all__ = ["FallFlow", "FlowResult"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class FlowResult:
    """End of a flow: time taken (signed) and the state where φ reached its target."""

    dt: float
    q: FloatArray
    v: FloatArray


class FallFlow:
    """Free and locked fall of a fixed-contact robot, stopped at a lean angle.

    Args:
        robot: A :class:`~impctl.robot.model.Robot` with a contact frame and nq == nv, no mimic
        joints.
        rtol: Relative tolerance of DOP853 (absolute tolerance equal).
        max_step: Largest step [s] (guards are checked once per step).
    """

    def __init__(
        self, robot: Robot, rtol: float = 1e-9, max_step: float = 0.02, phi_abort_deg: float = 100.0
    ) -> None:
        self.robot = robot
        self.model = robot.model
        self.data = robot.model.createData()
        self.n = robot.nv
        self.p = np.asarray(robot.passive_idx)
        self.a = np.asarray(robot.active_idx)
        self.rtol = rtol
        self.max_step = max_step
        self.phi_abort = math.radians(phi_abort_deg)
        self.turn_back = math.radians(5.0)
        self._zero = np.zeros(self.n)
        self._c0 = robot.contact_point(robot.neutral())
        assert robot.contact_frame is not None  # contact_point() above raised otherwise
        fid = robot.frame_id(robot.contact_frame)
        self._contact_fixed = robot.model.frames[fid].parentJoint == 0
        self._active_joint_ids = [
            int(robot.model.getJointId(robot.coordinate_names[i])) for i in self.a
        ]

    # ---------------------------------------------------------------- kinematics
    def phi(self, q: FloatArray) -> float:
        """Lean angle φ from the vertical, Eq. (5.4) [rad]."""
        com = pin.centerOfMass(self.model, self.data, q)
        c0 = self._c0 if self._contact_fixed else self.robot.contact_point(q)
        r = com - c0
        return math.atan2(math.hypot(r[0], r[1]), r[2])

    def psi(self, q: FloatArray) -> float:
        """Fall direction ψ, Eq. (5.4) [rad]."""
        com = pin.centerOfMass(self.model, self.data, q)
        c0 = self._c0 if self._contact_fixed else self.robot.contact_point(q)
        r = com - c0
        return math.atan2(r[1], r[0])

    # ---------------------------------------------------------------- right-hand sides
    def rhs_free(self, t: float, y: FloatArray) -> FloatArray:
        """ẏ of the free fall (zero torque)."""
        n = self.n
        out = np.empty(2 * n)
        out[:n] = y[n:]
        out[n:] = pin.aba(self.model, self.data, y[:n], y[n:], self._zero)
        return out

    def rhs_locked(self, t: float, y: FloatArray) -> FloatArray:
        """ẏ with the active joints locked (v_a = 0, v̇_a = 0)."""
        n, p = self.n, self.p
        q, v = y[:n], y[n:]
        M = pin.crba(self.model, self.data, q)
        h = pin.nonLinearEffects(self.model, self.data, q, v)
        Mpp = M[np.ix_(p, p)]
        Mpp = np.triu(Mpp) + np.triu(Mpp, 1).T
        acc = np.zeros(n)
        acc[p] = np.linalg.solve(Mpp, -h[p])
        return np.concatenate([v, acc])

    def holding_torque(self, q: FloatArray, v: FloatArray) -> FloatArray:
        """Active torques that keep v_a = 0 while locked [N·m], shape (n_a,)."""
        y = np.concatenate([q, v])
        acc = self.rhs_locked(0.0, y)[self.n :]
        M = self.robot.mass_matrix(q)
        h = self.robot.bias(q, v)
        return (M @ acc + h)[self.a]

    # ---------------------------------------------------------------- integration
    def to_phi(
        self,
        q: FloatArray,
        v: FloatArray,
        phi_target: float,
        *,
        locked: bool = False,
        backward: bool = False,
        t_max: float = 3.0,
    ) -> FlowResult | None:
        """Integrate until φ(q) = ``phi_target`` (the first crossing), or None within t_max.

        Args:
            q: Start configuration, shape (n,).
            v: Start velocity (for ``locked``, its active part should be zero).
            phi_target: Lean angle to stop at [rad].
            locked: Locked flow instead of free fall.
            backward: Integrate backward in time.
            t_max: Longest time to try [s].
        """
        if locked:
            return self._to_phi_locked(q, v, phi_target, backward=backward, t_max=t_max)
        return self._integrate(self.rhs_free, self.phi, q, v, phi_target, backward, t_max)

    def _to_phi_locked(self, q, v, phi_target, *, backward, t_max) -> FlowResult | None:
        """Locked flow on the reduced model (active joints frozen at their values in q)."""
        red = pin.buildReducedModel(self.model, self._active_joint_ids, np.asarray(q, float))
        rdata = red.createData()
        p = self.p
        zero = np.zeros(len(p))
        c0 = self._c0

        m = len(p)

        def rhs(t: float, y: FloatArray) -> FloatArray:
            out = np.empty(2 * m)
            out[:m] = y[m:]
            out[m:] = pin.aba(red, rdata, y[:m], y[m:], zero)
            return out

        def phi_red(qr: FloatArray) -> float:
            com = pin.centerOfMass(red, rdata, qr)
            r = com - c0
            return math.atan2(math.hypot(r[0], r[1]), r[2])

        if not self._contact_fixed:
            raise NotImplementedError("locked flow needs a contact frame fixed to the world")
        res = self._integrate(rhs, phi_red, q[p], v[p], phi_target, backward, t_max)
        if res is None:
            return None
        qf = np.array(q, dtype=float)
        vf = np.zeros(self.n)
        qf[p] = res.q
        vf[p] = res.v
        return FlowResult(res.dt, qf, vf)

    def _integrate(self, f, phi, q, v, phi_target, backward, t_max) -> FlowResult | None:
        n = len(q)
        y0 = np.concatenate([q, v]).astype(float)
        sgn = -1.0 if backward else 1.0
        g0 = phi(q) - phi_target
        if g0 == 0.0:
            return FlowResult(0.0, y0[:n].copy(), y0[n:].copy())
        phi_abort = self.phi_abort
        last = {"t": 0.0, "y": y0.copy(), "g": g0, "best": abs(g0)}
        hit: dict = {}
        turn_back = self.turn_back

        def solout(ts: float, ys: FloatArray) -> int:
            if ts == last["t"]:
                return 0
            ph = phi(ys[:n])
            gv = ph - phi_target
            if crossed(last["g"], gv):
                hit.update(t0=last["t"], y0=last["y"], g0=last["g"])
                hit.update(t1=ts, y1=np.array(ys), g1=gv)
                return -1
            if ph > phi_abort:  # through the floor: this branch is not a fall
                return -1
            if abs(gv) > last["best"] + turn_back:  # turned back: it will not get there
                return -1
            last["best"] = min(last["best"], abs(gv))
            last.update(t=ts, y=np.array(ys), g=gv)
            return 0

        r = ode(f).set_integrator(
            "dop853", rtol=self.rtol, atol=self.rtol, nsteps=100000, max_step=self.max_step
        )
        r.set_solout(solout)
        r.set_initial_value(y0, 0.0)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            r.integrate(sgn * t_max)
        if not hit:
            return None
        t_ev = self._crossing_time(phi, phi_target, hit, n)
        r2 = ode(f).set_integrator("dop853", rtol=self.rtol, atol=self.rtol, nsteps=100000)
        r2.set_initial_value(hit["y0"], hit["t0"])
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            y_ev = np.array(r2.integrate(t_ev)) if t_ev != hit["t0"] else np.array(hit["y0"])
            # one Newton step in time polishes the interpolant's root: |φ − φ*| ~ 1e-12
            g = phi(y_ev[:n]) - phi_target
            eps = 1e-7
            dphi = (phi(y_ev[:n] + eps * y_ev[n:]) - phi(y_ev[:n])) / eps
            if dphi != 0.0 and g != 0.0:
                dt = -g / dphi
                if abs(dt) < abs(hit["t1"] - hit["t0"]):
                    r2.set_initial_value(y_ev, t_ev)
                    y_ev = np.array(r2.integrate(t_ev + dt))
                    t_ev += dt
        return FlowResult(float(t_ev), y_ev[:n].copy(), y_ev[n:].copy())

    @staticmethod
    def _crossing_time(phi, phi_target: float, hit, n: int) -> float:
        """Time where φ = φ_target on the cubic Hermite interpolant of q over the last step.

        Args:
            phi: Lean angle φ(q) [rad].
            phi_target: Target lean angle [rad].
            hit: Mapping with ``t0, y0`` (last step before the crossing) and ``t1, y1``.
            n: Number of coordinates.

        Returns:
            The located time [s], within 1e-13 s past the interpolant's root (or on it).
        """
        t0, t1 = float(hit["t0"]), float(hit["t1"])
        y0, y1 = hit["y0"], hit["y1"]
        q0, q1, v0, v1 = y0[:n], y1[:n], y0[n:], y1[n:]
        h = t1 - t0

        def qh(t: float) -> FloatArray:
            s = (t - t0) / h
            h00 = 2 * s**3 - 3 * s**2 + 1
            h10 = s**3 - 2 * s**2 + s
            h01 = -2 * s**3 + 3 * s**2
            h11 = s**3 - s**2
            return h00 * q0 + h10 * h * v0 + h01 * q1 + h11 * h * v1

        def g(t: float, q: FloatArray) -> float:
            return phi(q) - phi_target

        c = locate_crossing(
            g, qh, t0, t1, state_before=q0, state_after=q1, g_before=hit.get("g0"),
            g_after=hit.get("g1"), tol=1e-13,
        )  # fmt: skip
        return c.t
