"""Beyond the seed: realisable impulses under a peak-torque cap, and tuning of Sec. 3.3.3.

Over 400 lines: the sweep runners share their grid and cap handling.

* :class:`SaturatedImpulses` — wraps any :mod:`impctl.hybrid` controller and realises each
  impulse it requests (:class:`~impctl.hybrid.ActiveVelocityTarget`,
  :class:`~impctl.hybrid.PassiveVelocityTarget`) *inside the controller* as a phase
  ``"impulse"`` of the high-gain law of Eqs. (3.11), (3.12), (4.3)–(4.5) (v̇_a = −k(v_a −
  v_a,des), passive rows free) **saturated at a peak-torque cap**:
  τ = clip(τ_hg, −cap, cap), until |v_a − v_a,des| < ``tol`` or ``timeout``. The simulator
  integrates the true dynamics under this torque; no reset is applied, so the cap is held
  exactly (the earlier gain-scaling attempt did not hold it). The wrapped controller sees the
  end of the phase as the end of its impulse (``on_reset_done`` is deferred until then).
* :func:`peak_torque_sweep` — every swing-up scenario (Chs. 2–3) with ideal impulses, with the
  simulator's high-gain realisation, and with :class:`SaturatedImpulses` for caps from
  unlimited down to 10× the maximum continuous torque of the ideal run (Chapter 2's
  peak-torque argument); reports swing-up time, success and the realised peak torque.
* :func:`tune_impulsive_pumping` — seeded random search over λ, γ, α and the first impulse of
  Sec. 3.3.3 for the shortest Acrobot swing-up with max continuous torque ≤ 12.5 N·m (the
  seed's 5.35 s), in parallel processes, bounded by ``n_trials``.
"""

from __future__ import annotations

import copy
import math
import time
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import as_completed
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from impctl.errors import SweepError
from impctl.hybrid import ActiveVelocityTarget, Guard, PassiveVelocityTarget, Reset
from impctl.torque_pulse import TorquePulse
from impctl.trajectory import RealisedImpulse

if TYPE_CHECKING:
    from impctl.robot.model import Robot

__all__ = [
    "RealisedImpulse",
    "SaturatedImpulses",
    "SWINGUP_SCENARIOS",
    "peak_torque_sweep",
    "format_cap_table",
    "tune_impulsive_pumping",
]

FloatArray = NDArray[np.float64]

#: Defaults of the saturated realisation, here and in the swing-up runners' ``[params]``
#: (``gain``, ``impulse_tol``, ``impulse_timeout_s``): k [1/s] of Eqs. (3.11)/(4.3), the
#: velocity tolerance ending an impulse [rad/s], and the longest impulse [s].
IMPULSE_GAIN = 1e4
IMPULSE_TOL = 1e-3
IMPULSE_TIMEOUT_S = 1.0

SWINGUP_SCENARIOS: tuple[str, ...] = (
    "pendubot_p2_swingup",
    "acrobot_swingup_rest_to_rest",
    "acrobot_swingup_impulsive",
    "acrobot_xin_kaneda",
    "acrobot_xin_kaneda_impulsive",
    "acrobot_alternate_impulsive",
)


class SaturatedImpulses:
    """A controller wrapper realising impulses by a saturated high-gain torque (module doc).

    Args:
        robot: The :class:`~impctl.robot.model.Robot`.
        inner: The wrapped :mod:`impctl.hybrid` controller.
        cap: Peak-torque cap per actuator [N·m] (``math.inf``: the unsaturated high-gain law).
        gain: k of v̇_a = −k (v_a − v_a,des) [1/s] (Eqs. 3.11, 4.3).
        tol: End of the impulse when max |v_a − v_a,des| < tol [rad/s].
        timeout: Longest impulse phase [s].

    Raises:
        SweepError: cap, gain, tol or timeout not positive.
    """

    def __init__(
        self,
        robot: Robot,
        inner: Any,
        *,
        cap: float = math.inf,
        gain: float = IMPULSE_GAIN,
        tol: float = IMPULSE_TOL,
        timeout: float = IMPULSE_TIMEOUT_S,
    ) -> None:
        if not (cap > 0 and gain > 0 and tol > 0 and timeout > 0):
            raise SweepError(
                f"saturated impulses need cap, gain, tol, timeout > 0; got cap={cap}, "
                f"gain={gain}, tol={tol}, timeout={timeout}"
            )
        self.robot = robot
        self.inner = inner
        self.cap, self.gain, self.tol, self.timeout = (
            float(cap),
            float(gain),
            float(tol),
            float(timeout),
        )
        self.records: list[RealisedImpulse] = []
        self._pulse: TorquePulse | None = None
        self._defer = False
        self._queued: list[Reset] = []

    # ---------------------------------------------------------------- protocol
    @property
    def phase(self) -> str:
        """``"impulse"`` while an impulse is being realised, else the wrapped phase."""
        return "impulse" if self._pulse is not None else str(self.inner.phase)

    def _error(self, v: FloatArray) -> float:
        return 0.0 if self._pulse is None else self._pulse.error(v)

    def torque(self, t: float, q: FloatArray, v: FloatArray) -> FloatArray:
        """clip(high-gain torque (3.11)/(4.3), ±cap) in the impulse phase, else the inner one."""
        if self._pulse is None:
            return self.inner.torque(t, q, v)
        return self._pulse.torque(q, v, self.gain, self.cap)[0]

    def guards(self) -> Sequence[Guard]:
        """Impulse phase: error below tol, or timeout; otherwise the inner guards."""
        if self._pulse is None:
            return self.inner.guards()
        tol, ts, to = self.tol, self._pulse.t_start, self.timeout
        return [
            Guard("impulse_done", lambda t, q, v: self._error(v) - tol, -1),
            Guard("impulse_timeout", lambda t, q, v: t - (ts + to), +1),
        ]

    def on_guard(self, name: str, t: float, q: FloatArray, v: FloatArray) -> Sequence[Reset]:
        """End a running impulse, or start one for the inner controller's velocity target."""
        if self._pulse is not None:
            self.records.append(self._pulse.record(t, v, name == "impulse_timeout"))
            self._pulse = None
            queued, self._queued = self._queued, []
            return self._pass(queued, t, q, v)
        return self._pass(list(self.inner.on_guard(name, t, q, v)), t, q, v)

    def _pass(self, resets: list[Reset], t: float, q: FloatArray, v: FloatArray) -> list[Reset]:
        """Pass resets through up to the first velocity target, which starts an impulse."""
        out: list[Reset] = []
        for i, r in enumerate(resets):
            if isinstance(r, (ActiveVelocityTarget, PassiveVelocityTarget)):
                pulse = TorquePulse.start(self.robot, r, t, q, v)
                if pulse.error(v) < self.tol:
                    continue  # already there: nothing to realise
                self._pulse = pulse
                self._queued = resets[i + 1 :]
                self._defer = True
                return out
            out.append(r)
        return out

    def on_reset_done(self, t: float, q: FloatArray, v: FloatArray) -> None:
        """Forward to the inner controller, except right after an impulse phase started."""
        if self._defer:
            self._defer = False
            return
        if self._pulse is None and hasattr(self.inner, "on_reset_done"):
            self.inner.on_reset_done(t, q, v)


# ----------------------------------------------------------------------------- runs
def _run(name: str, update: Mapping[str, Any]) -> dict[str, Any]:
    """Run scenario ``name`` with ``update`` merged into its [params]; metrics or an error."""
    from impctl.runners.scenario import load_scenario, run_scenario

    sc = copy.deepcopy(load_scenario(name))
    sc.params.update(dict(update))
    t0 = time.perf_counter()
    try:
        res, _ = run_scenario(sc)
    except Exception as exc:  # noqa: BLE001 - a failed run is a data point of the sweep
        return {"error": f"{type(exc).__name__}: {exc}", "wall_s": time.perf_counter() - t0}
    return {**res.metrics, "wall_s": time.perf_counter() - t0}


_KEYS = (
    "swingup_time_s",
    "stabilized",
    "max_impulse_peak_torque_Nm",
    "max_continuous_torque_Nm",
    "n_impulses",
    "n_impulse_timeouts",
    "max_impulse_duration_s",
    "energy_at_switch_J",
    "E_des_J",
    "status",
    "error",
    "wall_s",
)


def _pick(m: Mapping[str, Any]) -> dict[str, Any]:
    return {k: m[k] for k in _KEYS if k in m}


def _cap_job(job: tuple[str, str, float | None, dict[str, Any]]) -> dict[str, Any]:
    name, mode, factor, upd = job
    return {
        "scenario": name,
        "mode": mode,
        "factor": factor,
        "cap_Nm": upd.get("impulse_cap_Nm"),
        **_pick(_run(name, upd)),
    }


def _pool_map(
    fn: Callable[[Any], dict[str, Any]],
    jobs: list[Any],
    workers: int,
    progress: Callable[[int, int], None] | None,
) -> list[dict[str, Any]]:
    out: list[dict[str, Any] | None] = [None] * len(jobs)
    if workers <= 1:
        for i, j in enumerate(jobs):
            out[i] = fn(j)
            if progress:
                progress(i + 1, len(jobs))
        return [o for o in out if o is not None]
    from impctl._parallel import process_pool, resolve_workers

    with process_pool(resolve_workers(workers)[0]) as ex:  # at most the cores; die with us
        futs = {ex.submit(fn, j): i for i, j in enumerate(jobs)}
        for n_done, fut in enumerate(as_completed(futs), 1):
            out[futs[fut]] = fut.result()
            if progress:
                progress(n_done, len(jobs))
    return [o for o in out if o is not None]


def peak_torque_sweep(
    names: Sequence[str] = SWINGUP_SCENARIOS,
    factors: Sequence[float] = (1000.0, 100.0, 30.0, 10.0),
    *,
    gain: float = IMPULSE_GAIN,
    tol: float = IMPULSE_TOL,
    timeout: float = IMPULSE_TIMEOUT_S,
    workers: int = 2,
    progress: Callable[[int, int], None] | None = None,
) -> list[dict[str, Any]]:
    """Swing-up time and success as the impulse peak-torque cap falls (Chapter 2's argument).

    For each scenario: the ideal run (which fixes τ_c = its max continuous torque), the
    simulator's unsaturated high-gain realisation (k = ``gain``), :class:`SaturatedImpulses`
    with cap = ∞, and with cap = f·τ_c for every f in ``factors``.

    Returns:
        Rows {scenario, mode ("ideal" | "high-gain" | "saturated"), factor, cap_Nm,
        swingup_time_s, stabilized, max_impulse_peak_torque_Nm, max_continuous_torque_Nm,
        n_impulses, n_impulse_timeouts, max_impulse_duration_s, wall_s}.

    Raises:
        SweepError: A factor ≤ 0.
    """
    if any(not f > 0 for f in factors):
        raise SweepError(f"cap factors must be > 0 (multiples of τ_c), got {list(factors)}")
    ideal = _pool_map(
        _cap_job, [(n, "ideal", None, {"impulses": "ideal"}) for n in names], workers, None
    )
    jobs: list[tuple[str, str, float | None, dict[str, Any]]] = []
    sat = {"impulses": "saturated", "gain": gain, "impulse_tol": tol, "impulse_timeout_s": timeout}
    for row in ideal:
        n = row["scenario"]
        tau_c = float(row.get("max_continuous_torque_Nm", math.nan))
        jobs.append((n, "high-gain", None, {"impulses": "high-gain", "gain": gain}))
        jobs.append((n, "saturated", math.inf, {**sat, "impulse_cap_Nm": math.inf}))
        if math.isfinite(tau_c) and tau_c > 0:
            for f in factors:
                jobs.append((n, "saturated", float(f), {**sat, "impulse_cap_Nm": f * tau_c}))
    rows = _pool_map(_cap_job, jobs, workers, progress)
    out = []
    for row in ideal:
        out.append(row)
        out.extend(r for r in rows if r["scenario"] == row["scenario"])
    return out


def format_cap_table(rows: Sequence[Mapping[str, Any]]) -> str:
    """Markdown table of :func:`peak_torque_sweep` rows."""
    lines = [
        "| scenario | impulses | cap | swing-up time [s] | stabilised | peak τ [N·m] | "
        "max continuous τ [N·m] | E at switch − E_des [J] | timeouts |",
        "|---|---|---|---|---|---|---|---|---|",
    ]

    def f(x: Any, fmt: str = "{:.3f}") -> str:
        if x is None or (isinstance(x, float) and math.isnan(x)):  # e.g. never swung up
            return "—"
        if isinstance(x, float) and math.isinf(x):
            return "∞"
        return fmt.format(x) if isinstance(x, (int, float)) else str(x)

    for r in rows:
        e, ed = r.get("energy_at_switch_J"), r.get("E_des_J")
        de = f"{e - ed:+.4f}" if isinstance(e, float) and isinstance(ed, float) else "—"
        cap = (
            "—"
            if r["mode"] != "saturated"
            else (
                "∞" if r["factor"] == math.inf else f"{r['factor']:g}×τ_c = {r['cap_Nm']:.1f} N·m"
            )
        )
        lines.append(
            f"| {r['scenario']} | {r['mode']} | {cap} | {f(r.get('swingup_time_s'))} | "
            f"{r.get('stabilized', _short(r.get('error', '—')))} | "
            f"{f(r.get('max_impulse_peak_torque_Nm'), '{:.1f}')} | "
            f"{f(r.get('max_continuous_torque_Nm'), '{:.2f}')} | {de} | "
            f"{f(r.get('n_impulse_timeouts'), '{:d}')} |"
        )
    return "\n".join(lines)


def _short(err: str) -> str:
    return "error: " + err.split(":")[0] + (" (integration failed)" if "failed" in err else "")


# ----------------------------------------------------------------------------- tuning
SEED_TIME_S = 5.35
TORQUE_LIMIT_NM = 12.5


def _trial(x: tuple[float, float, float, float]) -> dict[str, Any]:
    lam, gamma, alpha, v1 = x
    m = _run(
        "acrobot_swingup_impulsive",
        {"lam": lam, "gamma_deg": gamma, "alpha_deg": alpha, "v_first": v1},
    )
    return {"lam": lam, "gamma_deg": gamma, "alpha_deg": alpha, "v_first": v1, **_pick(m)}


def tune_impulsive_pumping(
    n_trials: int = 256,
    rng_seed: int = 0,
    workers: int = 2,
    *,
    n_refine: int = 96,
    bounds: Mapping[str, tuple[float, float]] | None = None,
    include_seed_point: bool = True,
    progress: Callable[[int, int], None] | None = None,
) -> dict[str, Any]:
    """Seeded random search of (λ, γ, α, first impulse) for the fastest swing-up, τ_c ≤ 12.5 N·m.

    Runs ``acrobot_swingup_impulsive`` (ideal impulses) at each point. Admissible trials:
    stabilised and max continuous torque ≤ 12.5 N·m (Sec. 3.3.3.2).

    Args:
        n_trials: Random trials, uniform in ``bounds`` (plus the seed's point (2.5, 60°, 5°,
            3 rad/s) if ``include_seed_point``).
        n_refine: Second-stage trials, in two rounds: Gaussian perturbations (σ = 10 % of each
            range) of the best admissible trial so far (while there is none, of the
            stabilised trial with the least continuous torque).
        rng_seed: Seed of :func:`numpy.random.default_rng`.
        workers: Processes.
        bounds: Ranges of ``lam``, ``gamma_deg``, ``alpha_deg``, ``v_first``.
        include_seed_point: Also evaluate Eq. (3.34)'s parameters.
        progress: Callback (done, total).

    Returns:
        {"best": trial or None, "seed_point": trial or None, "trials": [...],
        "n_admissible": int, "seed_time_s": 5.35, "torque_limit_Nm": 12.5, "wall_s": float}.

    Raises:
        SweepError: n_trials < 1 or an empty range.
    """
    b = {
        "lam": (1.2, 4.0),
        "gamma_deg": (20.0, 90.0),
        "alpha_deg": (2.0, 12.0),
        "v_first": (1.0, 8.0),
        **(bounds or {}),
    }
    if n_trials < 1 or any(not hi > lo for lo, hi in b.values()):
        raise SweepError(f"tuning needs n_trials >= 1 and ranges lo < hi; got {n_trials}, {b}")
    rng = np.random.default_rng(rng_seed)
    keys = ("lam", "gamma_deg", "alpha_deg", "v_first")
    xs = [tuple(round(float(rng.uniform(*b[k])), 3) for k in keys) for _ in range(n_trials)]
    if include_seed_point:
        xs.insert(0, (2.5, 60.0, 5.0, 3.0))
    t0 = time.perf_counter()
    trials = _pool_map(_trial, xs, workers, progress)

    def admissible(ts: list[dict[str, Any]]) -> list[dict[str, Any]]:
        return [
            t
            for t in ts
            if t.get("stabilized")
            and t.get("max_continuous_torque_Nm", math.inf) <= TORQUE_LIMIT_NM
        ]

    def centre(ts: list[dict[str, Any]]) -> dict[str, Any] | None:
        ok_ = admissible(ts)
        if ok_:
            return min(ok_, key=lambda t: t["swingup_time_s"])
        st = [t for t in ts if t.get("stabilized")]  # none admissible: least torque excess
        return min(st, key=lambda t: t["max_continuous_torque_Nm"]) if st else None

    # stage 2: two rounds of Gaussian perturbations (σ = 10 % of each range) of the current
    # best admissible trial (or, while there is none, of the stabilised one of least torque)
    for rnd in range(2 if n_refine > 0 else 0):
        b0 = centre(trials)
        if b0 is None:
            break
        xr = [
            tuple(
                round(float(np.clip(b0[k] + 0.1 * (b[k][1] - b[k][0]) * rng.normal(), *b[k])), 3)
                for k in keys
            )
            for _ in range(n_refine // 2 + (n_refine % 2 if rnd == 0 else 0))
        ]
        refined = _pool_map(_trial, xr, workers, progress)
        for t in refined:
            t["stage"] = f"refine{rnd + 1}"
        trials += refined
    ok = admissible(trials)
    best = min(ok, key=lambda t: t["swingup_time_s"]) if ok else None
    return {
        "best": best,
        "seed_point": trials[0] if include_seed_point else None,
        "trials": trials,
        "n_admissible": len(ok),
        "seed_time_s": SEED_TIME_S,
        "torque_limit_Nm": TORQUE_LIMIT_NM,
        "wall_s": time.perf_counter() - t0,
    }
