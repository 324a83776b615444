"""Benchmark: closed-loop Acrobot, 10 s simulated, impctl vs SciPy vs MuJoCo.

Run on demand (not a test)::

    PYTHONPATH=src python bench/bench_acrobot.py [--repeats 7] [--profile]

The system is ``urdf/acrobot.urdf`` (Eq. 3.32) under a PD law on the elbow,
τ = −kp (θ2 − θ2*) − kd θ̇2, computed at every right-hand-side evaluation (MuJoCo: once per 1 ms
step, zero-order hold). Every integrator runs the same right-hand side (Pinocchio's ABA through
``Robot.forward_dynamics``) except MuJoCo, whose model is compiled from the same URDF (visual
blocks removed); the mass matrices are compared at one state before timing. Reported: median
wall time of ``--repeats`` runs, the ratio to MuJoCo, and the error of the final state against a
very tight reference (DOP853, rtol = atol = 1e-13; for MuJoCo, also against a Python RK4 with the
same ZOH, which isolates the model/integrator agreement from the ZOH effect). See README.md.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import math
import pstats
import re
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
from scipy.integrate import odeint, solve_ivp

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from impctl.robot import Robot, load_robot  # noqa: E402
from impctl.simulate import simulate  # noqa: E402

T_END = 10.0
KP, KD, TH2_REF = 20.0, 4.0, 0.5  # PD gains [N m/rad, N m s/rad], elbow set-point [rad]
Q0 = np.array([-math.pi / 2 + 0.6, 0.0])  # released 0.6 rad from hanging, elbow straight
V0 = np.array([0.0, 0.0])
DT_MJ = 1e-3  # MuJoCo RK4 step (1 kHz)


def pd_torque(q: np.ndarray, v: np.ndarray) -> float:
    """τ2 = −kp (θ2 − θ2*) − kd θ̇2 [N m]."""
    return -KP * (q[1] - TH2_REF) - KD * v[1]


class PDController:
    """The PD law as an impctl controller (no guards)."""

    phase = "pd"

    def __init__(self) -> None:
        self._tau = np.zeros(1)

    def torque(self, t, q, v):
        self._tau[0] = pd_torque(q, v)
        return self._tau

    def guards(self):
        return ()

    def on_guard(self, name, t, q, v):
        return ()


def make_rhs(robot: Robot) -> Callable[[float, np.ndarray], np.ndarray]:
    """ẏ = (v, M⁻¹(S τ − h)) with the PD torque, for SciPy."""
    gen = np.zeros(2)
    fd = robot.forward_dynamics

    def f(t, y):
        q, v = y[:2], y[2:]
        gen[1] = pd_torque(q, v)
        return np.concatenate([v, fd(q, v, gen)])

    return f


# ---------------------------------------------------------------------------------- runners
def run_impctl(robot: Robot, rtol: float, atol: float | None = None) -> np.ndarray:
    traj = simulate(
        robot,
        PDController(),
        Q0,
        V0,
        T_END,
        rtol=rtol,
        atol=rtol if atol is None else atol,
        max_step=T_END,
    )
    return np.r_[traj.q[-1], traj.v[-1]]


def run_solve_ivp(robot: Robot, method="RK45", rtol=1e-8, atol=1e-10) -> np.ndarray:
    sol = solve_ivp(
        make_rhs(robot), (0.0, T_END), np.r_[Q0, V0], method=method, rtol=rtol, atol=atol
    )
    return sol.y[:, -1]


def run_odeint(robot: Robot, rtol=1e-8, atol=1e-10) -> np.ndarray:
    y = odeint(
        make_rhs(robot),
        np.r_[Q0, V0],
        [0.0, T_END],
        tfirst=True,
        rtol=rtol,
        atol=atol,
        mxstep=1_000_000,
    )
    return y[-1]


def run_python_rk4_zoh(robot: Robot) -> np.ndarray:
    """RK4 at 1 kHz with the torque held over each step (what MuJoCo does), in Python."""
    fd = robot.forward_dynamics
    q, v = Q0.copy(), V0.copy()
    gen = np.zeros(2)
    h = DT_MJ
    for _ in range(round(T_END / h)):
        gen[1] = pd_torque(q, v)
        a1 = fd(q, v, gen)
        q2, v2 = q + 0.5 * h * v, v + 0.5 * h * a1
        a2 = fd(q2, v2, gen)
        q3, v3 = q + 0.5 * h * v2, v + 0.5 * h * a2
        a3 = fd(q3, v3, gen)
        q4, v4 = q + h * v3, v + h * a3
        a4 = fd(q4, v4, gen)
        q = q + h / 6 * (v + 2 * v2 + 2 * v3 + v4)
        v = v + h / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
    return np.r_[q, v]


def run_exact_zoh(robot: Robot) -> np.ndarray:
    """The exact solution with the torque held over each 1 ms step (DOP853, tol 1e-13 per step).

    MuJoCo's error against this is its RK4 truncation error alone, without the ZOH effect.
    """
    from scipy.integrate import ode

    gen = np.zeros(2)
    fd = robot.forward_dynamics

    def f(t, y):
        return np.concatenate([y[2:], fd(y[:2], y[2:], gen)])

    r = ode(f).set_integrator("dop853", rtol=1e-13, atol=1e-13, nsteps=100_000)
    y = np.r_[Q0, V0]
    for i in range(round(T_END / DT_MJ)):
        gen[1] = pd_torque(y[:2], y[2:])
        r.set_initial_value(y, i * DT_MJ)
        y = np.array(r.integrate((i + 1) * DT_MJ))
    return y


def mujoco_model(urdf: Path):
    """Compile the URDF with MuJoCo (visual/collision blocks removed), RK4 at 1 kHz."""
    import mujoco

    txt = urdf.read_text(encoding="utf-8")
    txt = re.sub(r"<visual>.*?</visual>", "", txt, flags=re.S)
    txt = re.sub(r"<collision>.*?</collision>", "", txt, flags=re.S)
    model = mujoco.MjSpec.from_string(txt).compile()
    model.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    model.opt.timestep = DT_MJ
    return model


def run_mujoco(model) -> np.ndarray:
    import mujoco

    data = mujoco.MjData(model)
    data.qpos[:] = Q0
    data.qvel[:] = V0
    qpos, qvel, qfrc = data.qpos, data.qvel, data.qfrc_applied
    step = mujoco.mj_step
    for _ in range(round(T_END / DT_MJ)):
        qfrc[1] = -KP * (qpos[1] - TH2_REF) - KD * qvel[1]
        step(model, data)
    return np.r_[data.qpos, data.qvel]


def check_models(robot: Robot, model) -> float:
    """max |M_mujoco − M_pinocchio| and |bias difference| at one state; prints them."""
    import mujoco

    data = mujoco.MjData(model)
    q, v = np.array([0.3, -0.7]), np.array([0.4, -1.0])
    data.qpos[:], data.qvel[:] = q, v
    mujoco.mj_forward(model, data)
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, M)
    dM = float(np.abs(M - robot.mass_matrix(q)).max())
    dh = float(np.abs(data.qfrc_bias - robot.bias(q, v)).max())
    print(
        f"model check at q = {q}, v = {v}: max|M_mj - M_pin| = {dM:.1e}, "
        f"max|h_mj - h_pin| = {dh:.1e}, gravity {model.opt.gravity}"
    )
    return max(dM, dh)


def timed(fn: Callable[[], np.ndarray], repeats: int) -> tuple[float, np.ndarray]:
    """Median wall time [s] over ``repeats`` runs (after one warm-up) and the last result."""
    out = fn()
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts), out


def timed_interleaved(
    fns: list[Callable[[], np.ndarray]], repeats: int
) -> list[tuple[float, np.ndarray]]:
    """Median wall times with the runs interleaved round-robin (fair ratios under varying load)."""
    outs = [fn() for fn in fns]  # warm-up
    ts: list[list[float]] = [[] for _ in fns]
    for _ in range(repeats):
        for i, fn in enumerate(fns):
            t0 = time.perf_counter()
            outs[i] = fn()
            ts[i].append(time.perf_counter() - t0)
    return [(statistics.median(t), o) for t, o in zip(ts, outs)]


def profile_impctl(robot: Robot, rtol: float) -> str:
    pr = cProfile.Profile()
    pr.enable()
    run_impctl(robot, rtol)
    pr.disable()
    s = io.StringIO()
    pstats.Stats(pr, stream=s).sort_stats("tottime").print_stats(14)
    return s.getvalue()


def count_rhs(robot: Robot, rtol: float) -> tuple[int, int]:
    """(RHS evaluations, recorded samples) of one impctl run."""
    n = [0]
    fd = robot.forward_dynamics

    def counting(q, v, tau):
        n[0] += 1
        return fd(q, v, tau)

    robot.forward_dynamics = counting  # type: ignore[method-assign]
    try:
        traj = simulate(robot, PDController(), Q0, V0, T_END, rtol=rtol, atol=rtol, max_step=T_END)
    finally:
        del robot.forward_dynamics
    return n[0], len(traj.t)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--profile", action="store_true", help="cProfile impctl's simulate")
    args = ap.parse_args(argv)
    robot = load_robot("acrobot")
    print(
        f"closed-loop Acrobot, {T_END:g} s, PD on the elbow (kp {KP}, kd {KD}, "
        f"θ2* {TH2_REF}), x0 = {np.r_[Q0, V0].round(4).tolist()}, median of {args.repeats}"
    )

    f = make_rhs(robot)
    ref = solve_ivp(f, (0, T_END), np.r_[Q0, V0], method="DOP853", rtol=1e-13, atol=1e-13).y[:, -1]
    print(f"reference final state (DOP853, tol 1e-13): {ref.round(10).tolist()}")

    try:
        model = mujoco_model(robot.urdf_path)
    except ImportError:
        model = None
        print("mujoco is not installed (pip install '.[bench]'): MuJoCo rows skipped")
    if model is not None:
        check_models(robot, model)
        ref_rk4 = run_python_rk4_zoh(robot)
        ref_zoh = run_exact_zoh(robot)

    IMPCTL_RTOL = 1e-7  # reaches < 1e-9 at 10 s on this problem (see the trade-off table)
    cases: list[tuple[str, Callable[[], np.ndarray]]] = [
        (f"impctl simulate (DOP853, rtol {IMPCTL_RTOL:g})", lambda: run_impctl(robot, IMPCTL_RTOL)),
        ("impctl simulate (DOP853, rtol 1e-10)", lambda: run_impctl(robot, 1e-10)),
        ("solve_ivp RK45 (rtol 1e-8, atol 1e-10)", lambda: run_solve_ivp(robot)),
        (
            "solve_ivp DOP853 (rtol 1e-10, atol 1e-10)",
            lambda: run_solve_ivp(robot, "DOP853", 1e-10, 1e-10),
        ),
        ("odeint LSODA (rtol 1e-8, atol 1e-10)", lambda: run_odeint(robot)),
        ("python RK4 1 kHz, ZOH", lambda: run_python_rk4_zoh(robot)),
    ]
    if model is not None:
        cases.append(("MuJoCo RK4 1 kHz, PD in Python, ZOH", lambda: run_mujoco(model)))
    times = timed_interleaved([fn for _, fn in cases], args.repeats)
    rows = [(name, t, y) for (name, _), (t, y) in zip(cases, times)]
    t_mj = rows[-1][1] if model is not None else None
    y_mj = rows[-1][2] if model is not None else None

    print()
    print(f"{'integrator':44} {'median ms':>10} {'vs MuJoCo':>10} {'|y - y_ref|':>12}")
    for name, t, y in rows:
        ratio = f"{t / t_mj:10.2f}" if t_mj else f"{'-':>10}"
        print(f"{name:44} {1e3 * t:10.2f} {ratio} {np.linalg.norm(y - ref):12.2e}")
    if model is not None:
        print(
            f"MuJoCo vs Python RK4 with the same ZOH: {np.linalg.norm(y_mj - ref_rk4):.2e} "
            "(same model, same algorithm)"
        )
        print(
            f"MuJoCo vs the exact ZOH solution: {np.linalg.norm(y_mj - ref_zoh):.2e} "
            "(its RK4 truncation error at 1 kHz)"
        )
        print(
            f"the ZOH itself moves the final state by {np.linalg.norm(ref_zoh - ref):.2e} "
            "(exact ZOH vs exact continuous PD)"
        )

    print("\nimpctl accuracy/speed trade-off (atol = rtol, max_step = 10 s):")
    print(
        f"{'rtol':>8} {'median ms':>10} {'vs MuJoCo':>10} {'|y - y_ref|':>12} {'RHS evals':>10}"
        f" {'samples':>8}"
    )
    for rtol in (1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-11, 1e-12):
        t, y = timed(lambda rtol=rtol: run_impctl(robot, rtol), max(3, args.repeats // 2))
        nf, ns = count_rhs(robot, rtol)
        ratio = f"{t / t_mj:10.2f}" if t_mj else f"{'-':>10}"
        print(
            f"{rtol:8.0e} {1e3 * t:10.2f} {ratio} {np.linalg.norm(y - ref):12.2e} {nf:10d} {ns:8d}"
        )

    if args.profile:
        print(f"\ncProfile of one impctl run (rtol {IMPCTL_RTOL:g}), by own time:")
        print(profile_impctl(robot, IMPCTL_RTOL))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
