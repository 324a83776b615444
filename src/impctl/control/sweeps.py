"""Beyond the seed: realisable impulses under a peak-torque cap, and tuning of Sec. 3.3.3.

* :func:`peak_torque_sweep` — every swing-up scenario with ideal impulses and with the
  simulator's high-gain realisation (Eqs. 3.11, 4.3–4.5) whose gain k is scaled so that the
  largest impulse peak torque equals a cap, for caps from unlimited down to 10× the maximum
  continuous torque (Chapter 2's peak-torque argument). The peak of a high-gain impulse is
  ≈ k·m·|Δv_a| (m the effective inertia), so k ← k·cap/peak is iterated twice.
* :func:`tune_impulsive_pumping` — random search over λ, γ, α and the first impulse of
  Sec. 3.3.3 for the shortest Acrobot swing-up with max continuous torque ≤ 12.5 N·m (the
  seed's 5.35 s), in parallel processes, bounded by ``n_trials``.
"""

from __future__ import annotations

import math
from concurrent.futures import ProcessPoolExecutor
from typing import Any

import numpy as np

from impctl.scenario import apply_overrides, load_scenario, run_scenario

__all__ = ["peak_torque_sweep", "tune_impulsive_pumping"]


def _run(name: str, overrides: list[str]) -> dict[str, Any]:
    sc = apply_overrides(load_scenario(name), overrides)
    try:
        res, _ = run_scenario(sc)
    except Exception as exc:  # noqa: BLE001 - a failed run is a data point of the sweep
        return {"error": f"{type(exc).__name__}: {exc}"}
    return res.metrics


def peak_torque_sweep(
    name: str = "acrobot_swingup_impulsive", factors: tuple[float, ...] = (1000, 100, 30, 10)
) -> list[dict[str, Any]]:
    """Swing-up time and success as the impulse peak-torque cap falls (factors × max continuous).

    Returns:
        Rows {cap_Nm, gain, swingup_time_s, stabilized, max_impulse_peak_torque_Nm}; the first
        row is the ideal (unlimited) case.
    """
    ideal = _run(name, [])
    tau_c = float(ideal.get("max_continuous_torque_Nm", float("nan")))
    rows = [{"cap_Nm": math.inf, "gain": math.inf, **_pick(ideal)}]
    gain = 1e4
    for f in factors:
        cap = f * tau_c
        m: dict[str, Any] = {}
        for _ in range(3):
            m = _run(name, ['impulses="high-gain"', f"gain={gain}"])
            peak = float(m.get("max_impulse_peak_torque_Nm", 0.0) or 0.0)
            if "error" in m or peak <= 0.0 or abs(peak - cap) < 0.02 * cap:
                break
            gain *= cap / peak
        rows.append({"cap_Nm": cap, "gain": gain, **_pick(m)})
    return rows


def _pick(m: dict[str, Any]) -> dict[str, Any]:
    keys = ("swingup_time_s", "stabilized", "max_impulse_peak_torque_Nm",
            "max_continuous_torque_Nm", "error")
    return {k: m[k] for k in keys if k in m}


def _trial(x: tuple[float, float, float, float]) -> dict[str, Any]:
    lam, gamma, alpha, v1 = x
    m = _run("acrobot_swingup_impulsive", [f"lam={lam}", f"gamma_deg={gamma}",
                                           f"alpha_deg={alpha}", f"v_first={v1}"])
    return {"lam": lam, "gamma_deg": gamma, "alpha_deg": alpha, "v_first": v1, **_pick(m)}


def tune_impulsive_pumping(n_trials: int = 24, seed: int = 0, workers: int = 2) -> dict[str, Any]:
    """Random search of (λ, γ, α, first impulse) for the fastest swing-up, τ_c ≤ 12.5 N·m.

    Returns:
        {"best": trial or None, "trials": [...], "seed_time_s": 5.35}.
    """
    rng = np.random.default_rng(seed)
    xs = [(round(float(rng.uniform(1.2, 3.0)), 3), round(float(rng.uniform(20, 90)), 2),
           round(float(rng.uniform(2, 10)), 2), round(float(rng.uniform(1, 6)), 2))
          for _ in range(n_trials)]
    with ProcessPoolExecutor(max_workers=workers) as ex:
        trials = list(ex.map(_trial, xs))
    ok = [t for t in trials if t.get("stabilized") and
          t.get("max_continuous_torque_Nm", math.inf) <= 12.5]
    best = min(ok, key=lambda t: t["swingup_time_s"]) if ok else None
    return {"best": best, "trials": trials, "seed_time_s": 5.35}
