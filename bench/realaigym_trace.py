"""One run of RealAIGym's model-parameter criterion, traced: phases, energy, apexes.

The plant of one grid value of ``bench/realaigym_robustness.py``'s model criterion (the
benchmarker's own variation of design C.1, model 1.1: the parameter set to the value, the
rest as there), simulated by RealAIGym's ``Simulator`` (RK4, 2 ms, 10 s from hanging) with an
impctl controller of that script; success is the benchmarker's final-state check. Prints the
phase changes with the plant's mechanical energy E (of its own link parameters) against its
upright energy, the passive link's apexes in the hold, linear and regulation-hold phases, and
the energy after each brake::

    /work/venv-rag/bin/python bench/realaigym_trace.py pendubot impctl_p2_onset b2 13 \\
        --rag /path/to/double_pendulum [--set friction='"identify"'] [--quiet]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import realaigym_robustness as rr  # noqa: E402

PARAMS = ("Ir", "m1r1", "I1", "b1", "cf1", "m2r2", "m2", "I2", "b2", "cf2")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("robot", choices=("acrobot", "pendubot"))
    ap.add_argument("controller")
    ap.add_argument("param", choices=PARAMS)
    ap.add_argument("index", type=int, help=f"grid index, 0 … {rr.N_VAR - 1}")
    ap.add_argument("--rag", type=Path, required=True)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=JSON")
    ap.add_argument("--quiet", action="store_true", help="only the verdict line")
    a = ap.parse_args(argv)
    if a.controller not in rr.IMPCTL or rr.IMPCTL[a.controller][0] != a.robot:
        ap.error(f"controller {a.controller!r} is not an impctl controller for the {a.robot}")
    if not 0 <= a.index < rr.N_VAR:
        ap.error(f"index must be in 0 … {rr.N_VAR - 1}, got {a.index}")
    from double_pendulum.model.plant import DoublePendulumPlant
    from double_pendulum.simulation.simulation import Simulator
    from double_pendulum.utils.wrap_angles import wrap_angles_top

    from impctl.robot.double_pendulum import double_pendulum_robot

    mpar = rr._mpar(a.rag, a.robot)
    val = rr._grids(mpar, 1)["modelpar_var_lists"][a.param][a.index]
    m, r, I_ = list(mpar.m), list(mpar.r), list(mpar.I)
    b, cf, ir = [0.0, 0.0], [0.0, 0.0], 0.0
    j = 0 if a.param.endswith("1") else 1
    if a.param == "Ir":
        ir = val
    elif a.param.startswith("b"):
        b[j] = val
    elif a.param.startswith("cf"):
        cf[j] = val
    elif a.param.endswith("r1") or a.param.endswith("r2"):
        r[j] = val / m[j]
    elif a.param.startswith("I"):
        I_[j] = val
    else:
        m[j] = val
    plant = DoublePendulumPlant(
        mass=m,
        length=list(mpar.l),
        com=r,
        damping=b,
        gravity=mpar.g,
        coulomb_fric=cf,
        inertia=I_,
        motor_inertia=ir,
        torque_limit=mpar.tl,
    )
    ov = {k: json.loads(v) for k, v in (s.split("=", 1) for s in a.set)}
    ctrl = rr._controller(a.controller, a.robot, a.rag, ov)
    p = dict(m1=m[0], m2=m[1], l1=mpar.l[0], l2=mpar.l[1], r1=r[0], r2=r[1], I1=I_[0], I2=I_[1])
    true = double_pendulum_robot(
        {**p, "g": mpar.g}, "elbow" if a.robot == "acrobot" else "shoulder", torque_limit=6.0
    )
    log: list[tuple[float, np.ndarray, str]] = []
    inner = ctrl.get_control_output

    def recorded(x, t=None):
        u = inner(x, t)
        log.append((float(t), np.array(x, float), str(ctrl.pol.phase)))
        return u

    ctrl.get_control_output = recorded
    ctrl.reset()
    ctrl.init()
    t0 = time.process_time()
    _, X, _ = Simulator(plant=plant).simulate(
        t0=0.0, x0=[0.0] * 4, tf=10.0, dt=0.002, controller=ctrl, integrator="runge_kutta"
    )
    xf = np.asarray(X)[-1]
    err = np.abs(np.asarray(wrap_angles_top(xf)) - [np.pi, 0.0, 0.0, 0.0])
    ok = bool(np.all(err < [0.35, 0.35, 1.0, 1.0]))

    def energy(x: np.ndarray) -> float:  # RealAIGym's θ1 is from hanging
        return float(true.energy(np.array([x[0] - np.pi / 2, x[1]]), np.array(x[2:4])))

    e_up = float(true.energy(np.array([np.pi / 2, 0.0]), np.zeros(2)))
    print(
        f"{a.robot} {a.controller} {a.param}[{a.index}] = {val:.6g}: success={ok} "
        f"E_up={e_up:.3f} J cpu={time.process_time() - t0:.1f} s final={np.round(xf, 2)}"
    )
    if a.quiet:
        return 0
    quiet = ("impulse", "pumping", "rest_to_rest", "pump")
    prev, vp_prev, after = "", None, []
    k = 1 if a.robot == "pendubot" else 0
    for (t, x, ph), nxt in zip(log, [*log[1:], None]):
        if ph != prev and ph.split(":")[0] not in quiet:
            print(f"  t={t:6.3f} {ph:24s} E-E_up={energy(x) - e_up:+.3f} x={np.round(x, 2)}")
        if ph == "impulse" and nxt is not None and nxt[2] != "impulse":
            after.append(energy(nxt[1]) - e_up)
        vp = x[2 + k]
        if (
            vp_prev is not None
            and vp_prev * vp < 0
            and (ph in ("hold", "linear") or ph.endswith(":hold"))
        ):
            print(f"    apex t={t:6.3f} {ph:18s} E-E_up={energy(x) - e_up:+.3f}")
        prev, vp_prev = ph, vp
    print(f"  after the brakes, E-E_up: n={len(after)} last 8 {np.round(after[-8:], 2)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
