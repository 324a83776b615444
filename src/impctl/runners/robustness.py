"""Robustness of the swing-ups outside impctl's simulator: model error, noise, sampled control.

Each run drives a swing-up :class:`~impctl.policies.Policy` (designed on the nominal robot)
in the fixed-step loop :func:`impctl.loop.run_loop` on a *perturbed* plant:

* link parameters: every link's mass, centre-of-mass offset, rotational inertia and every joint
  offset (link length) scaled by its own factor drawn uniformly from [0.95, 1.05];
* measured angles with Gaussian noise σ = 0.002 rad (velocities exact);
* control period 1, 2 or 5 ms, torque held over the period (zero-order hold), plant integrated
  by RK4 with steps ≤ 1 ms;
* impulses as torque pulses of gain k = 1e4 s⁻¹ (k_eff = min(k, 1/Δt)), every torque saturated
  at the effort limit: ten times the maximum continuous torque the seed reports for the
  scenario (Sec. 2.3: the peak torque of a motor is two to ten times its continuous torque);
  where the seed reports none (Pendubot P-2, Acrobot A) see :data:`CASES`;
* the robust hand-over of :mod:`impctl.swingup.handover` (``handover="roa"``) or the seed's;
* the seed's energy laws (``adapt="none"``) or their adaptation to the plant
  (:mod:`impctl.swingup.adapt`: ``"identify"``, ``"apex"``, ``"identify+apex"``).

A run succeeds when the true state stays within 0.05 rad (angles wrapped) and 0.5 rad/s of
upright for 1 s under the linear controller before the scenario's ``t_end``. Reported per
(scenario, period): success rate, median and maximum swing-up time (last switch into the
linear controller, successful runs) and the median and maximum peak |τ|.
"""

from __future__ import annotations

import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from impctl.angles import wrap_angle
from impctl.errors import RobotDescriptionError, RobustnessError, StudyInterrupted
from impctl.robustness_cases import CASES, Case

if TYPE_CHECKING:
    from impctl.robot.model import Robot

__all__ = [
    "Case",
    "CASES",
    "perturbed_urdf",
    "robustness_run",
    "robustness_table",
    "format_table",
]

FloatArray = NDArray[np.float64]
Q_UP = np.array([np.pi / 2, 0.0])


PERIODS_S: tuple[float, ...] = (1e-3, 2e-3, 5e-3)
REL_PARAM = 0.05  # ±5 % link parameters
ANGLE_NOISE = 0.002  # [rad]
IMPULSE_GAIN = 1e4  # [1/s]
#: Phase changes kept per run (the end of its story).
PHASE_TAIL = 12


def perturbed_urdf(text: str, rng: np.random.Generator, rel: float = REL_PARAM) -> str:
    """The URDF with every mass, COM offset, inertia and joint offset scaled by 1 ± rel.

    Each quantity gets its own factor U(1 − rel, 1 + rel) (one per link's mass, one per COM
    vector, one per inertia tensor, one per joint origin).

    Raises:
        RobustnessError: Unparsable URDF or rel not in [0, 1).
    """
    if not 0.0 <= rel < 1.0:
        raise RobustnessError(f"relative perturbation must be in [0, 1), got {rel}")
    from impctl.robot.urdf_xml import parse_urdf  # (impctl.robot loads Pinocchio)

    try:
        root = parse_urdf(text, "URDF to perturb")  # DOCTYPEs and entities refused
    except RobotDescriptionError as exc:
        raise RobustnessError(str(exc)) from exc

    def f() -> float:
        return float(rng.uniform(1.0 - rel, 1.0 + rel))

    def scale_xyz(el: ET.Element | None, s: float) -> None:
        if el is not None and el.get("xyz"):
            xyz = [float(x) * s for x in str(el.get("xyz")).split()]
            el.set("xyz", " ".join(repr(x) for x in xyz))

    for link in root.iter("link"):
        inertial = link.find("inertial")
        if inertial is None:
            continue
        mass = inertial.find("mass")
        if mass is not None:
            mass.set("value", repr(float(str(mass.get("value"))) * f()))
        scale_xyz(inertial.find("origin"), f())
        inertia = inertial.find("inertia")
        if inertia is not None:
            s = f()
            for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"):
                if inertia.get(k) is not None:
                    inertia.set(k, repr(float(str(inertia.get(k))) * s))
    for joint in root.iter("joint"):
        scale_xyz(joint.find("origin"), f())
    return ET.tostring(root, encoding="unicode")


def _plant(robot: Robot, rng: np.random.Generator, tmp: Path, rel: float) -> Robot:
    from impctl.robot.loading import load_robot

    text = perturbed_urdf(robot.urdf_text, rng, rel)
    path = tmp / f"{robot.name}.urdf"
    path.write_text(text, encoding="utf-8")
    side = Path(robot.urdf_path).with_suffix(".toml")
    return load_robot(path, sidecar=side if side.is_file() else None)


def robustness_run(
    scenario: str,
    period: float,
    rng_seed: int,
    *,
    handover: str = "roa",
    adapt: str = "none",
    rel: float = REL_PARAM,
    angle_noise: float = ANGLE_NOISE,
    gain: float = IMPULSE_GAIN,
    torque_limit: float | None = None,
    t_end: float | None = None,
    options: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """One perturbed run (module docstring); JSON-able result.

    ``options``: further scenario parameters or policy options for :func:`impctl.policy`
    (e.g. the levers of ``docs/policies.md``: ``{"stroke": "deficit", "hold": "feedback"}``).

    Returns:
        ``{"scenario", "period_s", "rng_seed", "success", "swingup_time_s", "peak_torque_Nm",
        "n_impulses", "status", "phase", "phases"}``; ``phases`` is the last
        :data:`PHASE_TAIL` ``[time, phase entered]`` of the swing-up (where a failed run ended).

    Raises:
        RobustnessError: Unknown scenario or bad option.
    """
    from impctl.loop import run_loop
    from impctl.runners.params import ParamValues, declaration_for
    from impctl.runners.policy import policy
    from impctl.runners.scenario import load_scenario

    if scenario not in CASES:
        raise RobustnessError(f"unknown case {scenario!r}; cases are: {', '.join(CASES)}")
    if not period > 0:
        raise RobustnessError(f"control period must be > 0 s, got {period}")
    case = CASES[scenario]
    limit = case.torque_limit if torque_limit is None else float(torque_limit)
    rng = np.random.default_rng(rng_seed)
    extra = dict(options or {})
    for key in ("handover", "adapt", "torque_limit", "impulse_gain"):
        if key in extra:
            raise RobustnessError(f"option {key!r} has its own argument; do not pass it in options")
    pol = policy(
        scenario,
        handover=handover,
        adapt=adapt,
        torque_limit=limit,
        impulse_gain=gain,
        **extra,
    )
    params = pol.params
    pv = ParamValues(params, declaration_for(load_scenario(scenario).runner) or ())
    t0 = pv.number("t0")
    t_stop = pv.number("t_end") if t_end is None else float(t_end)
    with tempfile.TemporaryDirectory(prefix="impctl-robust-") as tmp:
        plant = _plant(pol.robot, rng, Path(tmp), rel)
    ok_since: list[float | None] = [None]

    def settled(t: float, q: FloatArray, v: FloatArray) -> bool:
        dq = wrap_angle(q - Q_UP)
        near = pol.phase == "linear" and np.max(np.abs(dq)) < 0.05 and np.max(np.abs(v)) < 0.5
        if not near:
            ok_since[0] = None
            return False
        since = ok_since[0]
        if since is None:
            ok_since[0] = since = t
        return t - since >= 1.0

    res = run_loop(
        plant,
        pol,
        np.asarray(params["q0"], float),
        np.asarray(params["v0"], float),
        t_stop,
        control_period=period,
        t0=t0,
        angle_noise=angle_noise,
        rng=rng,
        stop=settled,
    )
    ctrl = pol.controller
    t_lin = ctrl.last_time_entered("linear") if hasattr(ctrl, "last_time_entered") else None
    trans = list(getattr(ctrl, "transitions", None) or [])[-PHASE_TAIL:]
    success = res.status == "stopped"
    return {
        "scenario": scenario,
        "period_s": period,
        "rng_seed": rng_seed,
        "success": bool(success),
        "swingup_time_s": float(t_lin) if (success and t_lin is not None) else float("nan"),
        "peak_torque_Nm": float(np.max(np.abs(res.tau))) if len(res.tau) else 0.0,
        "n_impulses": len(pol.impulses),
        "status": res.status,
        "phase": pol.phase,
        "phases": [[round(float(t), 3), str(ph)] for t, ph in trans],
    }


def _runs(
    args: list[tuple[str, float, int, str, str, dict[str, Any] | None]],
) -> list[dict[str, Any]]:
    return [robustness_run(s, p, k, handover=h, adapt=a, options=o) for s, p, k, h, a, o in args]


def robustness_table(
    scenarios: Sequence[str],
    *,
    runs: int = 50,
    periods: Sequence[float] = PERIODS_S,
    handover: str = "roa",
    adapt: str = "none",
    rng_seed: int = 0,
    workers: int = 1,
    scheduler: str | None = None,
    progress: Callable[[int, int], None] | None = None,
    options: Mapping[str, Any] | None = None,
) -> list[dict[str, Any]]:
    """Success rate, swing-up time and peak torque per (scenario, period), over ``runs`` runs.

    Runs go to local processes (``workers`` > 1), the calling process (``workers`` ≤ 1), or
    a Dask scheduler (``scheduler="tcp://host:port"``), in batches of one (scenario, period)
    cell; run k of a cell uses RNG seed ``rng_seed + k`` (the same plants in every cell).

    ``options`` go to every run (:func:`robustness_run`).

    Returns:
        One row per (scenario, period): ``scenario``, ``label``, ``period_ms``, ``runs``,
        ``successes``, ``success_rate``, ``swingup_time_median_s``, ``swingup_time_max_s``,
        ``peak_torque_median_Nm``, ``peak_torque_max_Nm``, ``torque_limit_Nm``, ``handover``,
        ``results`` (every run).

    Raises:
        RobustnessError: Unknown scenario, runs < 1, bad period or scheduler address.
    """
    for s in scenarios:
        if s not in CASES:
            raise RobustnessError(f"unknown case {s!r}; cases are: {', '.join(CASES)}")
    if runs < 1:
        raise RobustnessError(f"runs must be ≥ 1, got {runs}")
    if any(not p > 0 for p in periods):
        raise RobustnessError(f"control periods must be > 0 s, got {list(periods)}")
    cells = [(s, float(p)) for s in scenarios for p in periods]
    opts = dict(options) if options else None
    jobs = [[(s, p, rng_seed + k, handover, adapt, opts) for k in range(runs)] for s, p in cells]
    total = len(cells) * runs
    done = 0
    results: list[list[dict[str, Any]] | None] = [None] * len(cells)
    # batches of at most 10 runs keep the progress bar moving
    batches = [(i, job[j : j + 10]) for i, job in enumerate(jobs) for j in range(0, runs, 10)]
    parts: dict[int, list[dict[str, Any]]] = {i: [] for i in range(len(cells))}

    def collect(i: int, out: list[dict[str, Any]]) -> None:
        nonlocal done
        parts[i].extend(out)
        done += len(out)
        if progress:
            progress(done, total)

    try:
        if scheduler is not None:
            from impctl._parallel import dask_client

            with dask_client(scheduler) as client:  # checked and probed like every --scheduler
                from dask.distributed import as_completed

                futs = client.map(_runs, [b for _, b in batches], pure=False)
                index = {f.key: i for f, (i, _) in zip(futs, batches)}
                for fut in as_completed(futs):
                    collect(index[fut.key], fut.result())
        elif workers <= 1:
            for i, b in batches:
                collect(i, _runs(b))
        else:
            from concurrent.futures import as_completed as cf_completed

            from impctl._parallel import process_pool

            with process_pool(workers) as pool:  # dies with us; a Ctrl-C stops it at once
                futmap = {pool.submit(_runs, b): i for i, b in batches}
                for f in cf_completed(futmap):
                    collect(futmap[f], f.result())
    except KeyboardInterrupt:
        # keep what finished: the rows of the runs done so far
        for i in parts:
            results[i] = sorted(parts[i], key=lambda r: r["rng_seed"])
        rows = [
            _row(s, p, res or [], handover, adapt, opts)
            for (s, p), res in zip(cells, results)
            if res
        ]
        raise StudyInterrupted(rows, done, total) from None
    for i in parts:
        results[i] = sorted(parts[i], key=lambda r: r["rng_seed"])
    rows = []
    for (s, p), res in zip(cells, results):
        rows.append(_row(s, p, res or [], handover, adapt, opts))
    return rows


def _row(
    scenario: str,
    period: float,
    res: list[dict[str, Any]],
    handover: str,
    adapt: str = "none",
    options: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    ok = [r for r in res if r["success"]]
    times = np.array([r["swingup_time_s"] for r in ok], float)
    peaks = np.array([r["peak_torque_Nm"] for r in res], float)

    def stat(a: FloatArray, fn: Callable[[FloatArray], Any]) -> float:
        return float(fn(a)) if a.size else float("nan")

    return {
        "scenario": scenario,
        "label": CASES[scenario].label,
        "period_ms": round(period * 1e3, 6),
        "runs": len(res),
        "successes": len(ok),
        "success_rate": len(ok) / len(res) if res else float("nan"),
        "swingup_time_median_s": stat(times, np.median),
        "swingup_time_max_s": stat(times, np.max),
        "peak_torque_median_Nm": stat(peaks, np.median),
        "peak_torque_max_Nm": stat(peaks, np.max),
        "torque_limit_Nm": CASES[scenario].torque_limit,
        "handover": handover,
        "adapt": adapt,
        "options": dict(options or {}),
        "results": res,
    }


def format_table(rows: Sequence[Mapping[str, Any]]) -> str:
    """A Markdown table of :func:`robustness_table` rows."""
    lines = [
        "| swing-up | period | success | swing-up time median / max [s] | peak torque "
        "median / max [N·m] | limit [N·m] |",
        "|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['label']} | {r['period_ms']:g} ms | {r['successes']}/{r['runs']} "
            f"({100 * r['success_rate']:.0f} %) | {r['swingup_time_median_s']:.2f} / "
            f"{r['swingup_time_max_s']:.2f} | {r['peak_torque_median_Nm']:.1f} / "
            f"{r['peak_torque_max_Nm']:.1f} | {r['torque_limit_Nm']:g} |"
        )
    return "\n".join(lines)
