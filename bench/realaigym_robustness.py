"""impctl's swing-ups through RealAIGym's robustness benchmark, beside the peer's TVLQR.

Runs in the bench venv (``bench/README.md``: RealAIGym's ``src/python`` and impctl installed
side by side; impctl never depends on RealAIGym). Uses that project's own ``benchmarker``
(``double_pendulum.analysis.benchmark``) and score code (``benchmark_scores.get_*_score``) with
the robustness leaderboard's settings (``leaderboard/{acrobot,pendubot}/robustness_v2``):
design C.1, model 1.0 with damping, Coulomb friction and motor inertia set to zero ("model
1.1"), 6 N·m on the active joint, RK4, dt = 2 ms, 10 s from hanging, success = final state
within (0.35, 0.35, 1.0, 1.0) of the upright, and the leaderboard's criteria and grids (21
values per criterion, 10 noise repetitions, 50 perturbation runs). ``--stride K`` keeps every
K-th grid value and ``--reps``/``--perturbations`` fewer repetitions (a subsampled grid);
criteria run in parallel processes (``--workers``).

The peer's TVLQR (iLQR trajectory + TVLQR + LQR, the leaderboard's ``con_ilqr_tvlqr*.py``) runs
in the same invocation on the same grid (``--controllers tvlqr,...``) as the calibration.

impctl's controllers are designed on the same robot built from the same
``model_parameters.yml`` (:func:`impctl.robot.double_pendulum.double_pendulum_robot`) and passed
to the benchmarker as they are: a :class:`impctl.policies.Policy` with
``convention="realaigym"`` has ``init``, ``reset`` and ``get_control_output(x, t)``.

    /work/venv-rag/bin/python bench/realaigym_robustness.py acrobot --rag /work/rag \\
        --controllers tvlqr,impctl_b --stride 3 --reps 2 --perturbations 10 --workers 2
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

#: Published robustness scores (leaderboards' READMEs / RealAIGym web page), best entries.
PUBLISHED = {
    "acrobot": {"TVLQR": 0.607, "History SAC (best)": 0.751},
    "pendubot": {"TVLQR": 0.767, "AR-EAPO (best)": 0.913},
}
CRITERIA = ("model", "meas_noise", "u_noise", "u_responsiveness", "delay", "perturbation")
N_VAR = 21

#: impctl swing-ups on design C.1: the scenario and its parameters for this robot. The
#: energies scale with E_des (7.65 J here against 49.05 J for Eq. 3.32: δ 0.1 → 0.015 J).
IMPCTL = {
    "impctl_b": (
        "acrobot",
        "acrobot_swingup_impulsive",
        {
            "delta": 0.015,
            "hold": "feedback",
            "stroke": "deficit",
            "alpha_max_deg": 30.0,
            "impulse_end": "settled",
            "deadbeat_fraction": 0.5,
        },
    ),
    "impctl_c": (
        "acrobot",
        "acrobot_xin_kaneda",
        {"impulse_end": "settled", "deadbeat_fraction": 0.5},
    ),
    "impctl_p2": (
        "pendubot",
        "pendubot_p2_swingup",
        {
            "hold": "feedback",
            "stroke": "deficit",
            "alpha_max": 0.35,
            "impulse_end": "settled",
            "deadbeat_fraction": 0.5,
        },
    ),
}
#: The same swing-ups acting on the model-based state estimate (``observer="model"``,
#: :mod:`impctl.state_observer`, default noise levels: nothing fitted to the benchmark), and
#: with the measurement delay identified from the response onset (``delay="onset"``: the
#: controller is one for every grid value, so the delay cannot be given).
for _name in ("impctl_b", "impctl_p2"):
    _robot, _scenario, _opts = IMPCTL[_name]
    IMPCTL[_name + "_obs"] = (_robot, _scenario, {**_opts, "observer": "model"})
    IMPCTL[_name + "_onset"] = (
        _robot,
        _scenario,
        {**_opts, "observer": "model", "delay": "onset"},
    )
#: The perturbed-run study's options (bench/README.md, "Perturbed runs traced"): each won the
#: perturbation criterion on held-out draws and lost none of the other criteria measured.
IMPCTL["impctl_b_onset"][2]["wrong_way"] = "wait"
IMPCTL["impctl_p2_onset"][2].update(roa_exit="rollout", wrong_way="wait")


def _mpar(rag: Path, robot: str) -> Any:
    from double_pendulum.model.model_parameters import model_parameters

    path = rag / "data/system_identification/identified_parameters/design_C.1/model_1.0"
    mpar = model_parameters(filepath=str(path / "model_parameters.yml"))
    mpar.set_torque_limit([0.0, 6.0] if robot == "acrobot" else [6.0, 0.0])
    mpar.set_motor_inertia(0.0)
    mpar.set_damping([0.0, 0.0])
    mpar.set_cfric([0.0, 0.0])
    return mpar


def _tvlqr(rag: Path, robot: str, mpar: Any) -> Any:
    """The leaderboard's con_ilqr_tvlqr(.py | _lqr.py), verbatim settings."""
    from double_pendulum.controller.combined_controller import CombinedController
    from double_pendulum.controller.lqr.lqr_controller import LQRController
    from double_pendulum.controller.tvlqr.tvlqr_controller import TVLQRController
    from double_pendulum.utils.wrap_angles import wrap_angles_top

    csv = rag / "data/trajectories/design_C.1/model_1.1" / robot / "ilqr_1/trajectory.csv"
    goal = [np.pi, 0.0, 0.0, 0.0]
    eps = [0.1, 0.1, 0.5, 0.5] if robot == "acrobot" else [0.05, 0.05, 0.1, 0.1]

    def condition1(t: float, x: Any) -> bool:
        return False

    def condition2(t: float, x: Any) -> bool:
        y = wrap_angles_top(x)
        return bool(np.max(np.abs(np.subtract(y, goal)) - eps) <= 0.0)

    Q = np.diag([0.64, 0.56, 0.13, 0.037])
    R = np.eye(2) * 0.82
    c2 = LQRController(model_pars=mpar)
    c2.set_goal(goal)
    c2.set_cost_matrices(Q=np.diag((0.97, 0.93, 0.39, 0.26)), R=np.diag((0.11, 0.11)))
    c2.set_parameters(failure_value=0.0, cost_to_go_cut=1000)
    if robot == "acrobot":
        Qf = 100 * Q
    else:
        c2.init()
        Qf = c2.S
    c1 = TVLQRController(model_pars=mpar, csv_path=str(csv), torque_limit=mpar.tl)
    c1.set_cost_parameters(Q=Q, R=R, Qf=Qf)
    ctrl = CombinedController(
        controller1=c1, controller2=c2, condition1=condition1, condition2=condition2
    )
    ctrl.init()
    return ctrl


class _Output:
    """A Policy whose output has RealAIGym's shape (the plant's two motors)."""

    def __init__(self, pol: Any) -> None:
        self.pol = pol

    def init(self) -> None:
        self.pol.init()

    def reset(self) -> None:
        self.pol.reset()

    def get_control_output(self, x: Any, t: float | None = None) -> Any:
        return self.pol.get_control_output(x, t)


def _impctl(name: str, robot: str, mpar: Any, overrides: dict[str, Any] | None = None) -> Any:
    import impctl
    from impctl.robot.double_pendulum import double_pendulum_robot

    _, scenario, opts = IMPCTL[name]
    p = {
        "m1": mpar.m[0],
        "m2": mpar.m[1],
        "l1": mpar.l[0],
        "l2": mpar.l[1],
        "r1": mpar.r[0],
        "r2": mpar.r[1],
        "I1": mpar.I[0],
        "I2": mpar.I[1],
        "g": mpar.g,
    }
    rob = double_pendulum_robot(p, "elbow" if robot == "acrobot" else "shoulder", torque_limit=6.0)
    pol = impctl.policy(
        scenario, robot=rob, convention="realaigym", **{**opts, **(overrides or {})}
    )
    return _Output(pol)


def _controller(name: str, robot: str, rag: Path, overrides: dict[str, Any] | None) -> Any:
    mpar = _mpar(rag, robot)
    if name == "tvlqr":
        return _tvlqr(rag, robot, mpar)
    return _impctl(name, robot, mpar, overrides)


def _grids(mpar: Any, stride: int, offset: int = 0) -> dict[str, Any]:
    from double_pendulum.analysis.utils import get_par_list

    def sub(x: Any) -> list[float]:
        return [float(v) for v in np.asarray(x)[offset::stride]]

    n = N_VAR
    return {
        "modelpar_var_lists": {
            "Ir": sub(np.linspace(0.0, 1e-4, n)),
            "m1r1": sub(get_par_list(mpar.m[0] * mpar.r[0], 0.75, 1.25, n)),
            "I1": sub(get_par_list(mpar.I[0], 0.75, 1.25, n)),
            "b1": sub(np.linspace(-0.1, 0.1, n)),
            "cf1": sub(np.linspace(-0.2, 0.2, n)),
            "m2r2": sub(get_par_list(mpar.m[1] * mpar.r[1], 0.75, 1.25, n)),
            "m2": sub(get_par_list(mpar.m[1], 0.75, 1.25, n)),
            "I2": sub(get_par_list(mpar.I[1], 0.75, 1.25, n)),
            "b2": sub(np.linspace(-0.1, 0.1, n)),
            "cf2": sub(np.linspace(-0.2, 0.2, n)),
        },
        "meas_noise_sigma_list": sub(np.linspace(0.0, 0.5, n)),
        "u_noise_sigma_list": sub(np.linspace(0.0, 1.1, n)),
        "u_responses": sub(np.linspace(0.1, 2.0, n)),
        "delays": sub(np.linspace(0.0, 0.04, n)),
    }


def leaderboard_benchmarker(controller: Any, mpar: Any) -> Any:
    """RealAIGym's benchmarker with the leaderboard's settings: from hanging, RK4 at 2 ms for
    10 s, judged on the final state only, within (0.35, 0.35, 1, 1) of the upright."""
    from double_pendulum.analysis.benchmark import benchmarker

    ben = benchmarker(
        controller=controller,
        x0=[0.0, 0.0, 0.0, 0.0],
        dt=0.002,
        t_final=10.0,
        goal=[np.pi, 0.0, 0.0, 0.0],
        epsilon=[0.35, 0.35, 1.0, 1.0],
        check_only_final_state=True,
        integrator="runge_kutta",
    )
    ben.set_model_parameter(model_pars=mpar)
    return ben


def _criterion(
    job: tuple[str, str, str, str, tuple[int, int], int, int, int, str, str],
) -> dict[str, Any]:
    """One criterion of one controller (a process of its own), saved to ``cache`` as JSON."""
    name, robot, crit, rag_s, (stride, offset), reps, n_pert, rng_seed, ov, cache = job
    path = Path(cache) / f"{robot}-{name}-{crit}.json"
    if path.is_file():
        return dict(json.loads(path.read_text()))
    np.random.seed(rng_seed)  # the benchmarker's noise and perturbations use NumPy's global RNG
    rag = Path(rag_s)
    mpar = _mpar(rag, robot)
    ctrl = _controller(name, robot, rag, json.loads(ov))
    g = _grids(mpar, stride, offset)
    ben = leaderboard_benchmarker(ctrl, mpar)
    flags = {
        f"compute_{k}_robustness": False
        for k in ("model", "noise", "unoise", "uresponsiveness", "delay", "perturbation")
    }
    key = {
        "model": "model",
        "meas_noise": "noise",
        "u_noise": "unoise",
        "u_responsiveness": "uresponsiveness",
        "delay": "delay",
        "perturbation": "perturbation",
    }[crit]
    flags[f"compute_{key}_robustness"] = True
    t0 = time.process_time()
    res = ben.benchmark(
        **flags,
        mpar_vars=list(g["modelpar_var_lists"]),
        modelpar_var_lists=g["modelpar_var_lists"],
        repetitions=reps,
        meas_noise_mode="vel",
        meas_noise_sigma_list=g["meas_noise_sigma_list"],
        u_noise_sigma_list=g["u_noise_sigma_list"],
        u_responses=g["u_responses"],
        delay_mode="posvel",
        delays=g["delays"],
        perturbation_repetitions=n_pert,
        perturbations_per_joint=3,
        perturbation_min_t_dist=1.0,
        perturbation_sigma_minmax=[0.05, 0.1],
        perturbation_amp_minmax=[0.5, 5.0],
    )
    out = {
        "name": name,
        "criterion": crit,
        "score": _score(crit, res),
        "detail": _detail(crit, res),
        "cpu_s": round(time.process_time() - t0, 1),
    }
    path.write_text(json.dumps(out))
    print(f"done {name} {crit}: {out['score']:.3f}", flush=True)
    return out


def _score(crit: str, res: dict[str, Any]) -> float:
    from double_pendulum.analysis import benchmark_scores as bs

    fn = {
        "model": bs.get_model_score,
        "meas_noise": bs.get_measurement_noise_score,
        "u_noise": bs.get_unoise_score,
        "u_responsiveness": bs.get_uresponsiveness_score,
        "delay": bs.get_delay_score,
        "perturbation": bs.get_perturbation_score,
    }[crit]
    return float(fn(res))


def _detail(crit: str, res: dict[str, Any]) -> Any:
    """Successes per grid value (what limits a criterion)."""
    if crit == "model":
        return {k: [bool(s) for s in v["successes"]] for k, v in res["model_robustness"].items()}
    key = {
        "meas_noise": "meas_noise_robustness",
        "u_noise": "u_noise_robustness",
        "u_responsiveness": "u_responsiveness_robustness",
        "delay": "delay_robustness",
        "perturbation": "perturbation_robustness",
    }[crit]
    r = res[key]
    if crit == "meas_noise":
        r = next(iter(r.values()))
    s = np.asarray(r["successes"], float)
    return (s.mean(axis=1) if s.ndim == 2 else s).round(2).tolist()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("robot", choices=("acrobot", "pendubot"))
    ap.add_argument("--rag", type=Path, required=True, help="RealAIGym checkout (data/)")
    ap.add_argument(
        "--controllers",
        default="tvlqr,impctl",
        help="tvlqr, impctl_b, impctl_c, impctl_p2 (+ _obs: with the state observer; + _onset: "
        "and the delay identified); 'impctl' = the robot's impctl swing-ups",
    )
    ap.add_argument("--criteria", default=",".join(CRITERIA))
    ap.add_argument("--stride", type=int, default=1, help="keep every K-th grid value (1: full)")
    ap.add_argument("--offset", type=int, default=0, help="first grid index kept (with --stride)")
    ap.add_argument("--reps", type=int, default=10, help="noise repetitions (full: 10)")
    ap.add_argument("--perturbations", type=int, default=50, help="perturbed runs (full: 50)")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--rng-seed", type=int, default=0)
    ap.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=JSON",
        help="extra impctl policy option / scenario parameter",
    )
    ap.add_argument("--out", type=Path, default=None, help="write the scores as JSON here")
    ap.add_argument(
        "--cache",
        type=Path,
        default=Path("realaigym_runs"),
        help="directory of finished criteria (a rerun skips them; one per grid)",
    )
    a = ap.parse_args(argv)
    names = []
    for n in a.controllers.split(","):
        if n == "impctl":
            names += [k for k, v in IMPCTL.items() if v[0] == a.robot]
        elif n == "tvlqr" or (n in IMPCTL and IMPCTL[n][0] == a.robot):
            names.append(n)
        else:
            ap.error(f"controller {n!r} is not one for the {a.robot}")
    crits = a.criteria.split(",")
    ov = json.dumps({k: json.loads(v) for k, v in (s.split("=", 1) for s in a.set)})
    a.cache.mkdir(parents=True, exist_ok=True)
    jobs = [
        (
            n,
            a.robot,
            c,
            str(a.rag),
            (a.stride, a.offset),
            a.reps,
            a.perturbations,
            a.rng_seed,
            ov,
            str(a.cache),
        )
        for c in sorted(crits, key=lambda c: c == "model")  # the model grid (10 parameters) last
        for n in names
    ]
    t0 = time.time()
    with ProcessPoolExecutor(max_workers=a.workers) as ex:
        done = list(ex.map(_criterion, jobs))
    table: dict[str, dict[str, Any]] = {n: {} for n in names}
    for d in done:
        table[d["name"]][d["criterion"]] = {k: d[k] for k in ("score", "detail", "cpu_s")}
    print(
        f"# RealAIGym robustness, {a.robot}, stride {a.stride} offset {a.offset}, reps {a.reps}, "
        f"perturbations {a.perturbations}; wall {time.time() - t0:.0f} s"
    )
    print("| controller | " + " | ".join(crits) + " | overall |")
    print("|---" * (len(crits) + 2) + "|")
    for n in names:
        s = [table[n][c]["score"] for c in crits]
        table[n]["overall"] = float(np.mean(s))
        print(f"| {n} | " + " | ".join(f"{100 * x:.1f}" for x in s) + f" | **{np.mean(s):.3f}** |")
    for k, v in PUBLISHED[a.robot].items():
        print(f"| published {k} | " + " | ".join("" for _ in crits) + f" | {v} |")
    for n in names:
        for c in crits:
            print(f"{n} {c}: {table[n][c]['detail']}  (cpu {table[n][c]['cpu_s']} s)")
    if a.out is not None:
        a.out.write_text(
            json.dumps({"args": {k: str(v) for k, v in vars(a).items()}, "scores": table}, indent=1)
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
