"""Held-out falls of the floor planner, re-simulated under contact-model variants.

A claim of accuracy is a distribution over falls the library never saw and over engine settings
it was not planned with. :func:`evaluate_floor_library` samples held-out detection states (the
library's box, another seed), requests changes uniformly inside the library's measured range,
decides (the look-up and, optionally, the look-up refined by rollouts from the actual state on
the nominal model; a request no library state serves is refused, counted and redrawn), and
rolls both plans out

* on the nominal model (the one the library was built on), with the landing record of the
  planned and of the default fall (impact time, body, normal speed, peak force);
* under each of :data:`VARIANTS`: the pyramidal friction cone, the time step halved, a softer and
  a stiffer contact (solref time constant ×2, ×½), a harder impedance (solimp d₀ 0.9 → 0.99),
  μ − 20 % and μ + 20 %, and initial-state noise (the plan made for the measured state, the fall
  from a state off by up to :data:`NOISE` on every passive coordinate).

The error of a fall is the achieved landing direction minus the requested one (the lean
direction ψ₀ at the measured detection state plus the change), wrapped [deg].
"""

from __future__ import annotations

import copy
import dataclasses
import math
import time
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from impctl.angles import wrap_angle
from impctl.errors import UnreachableTargetError
from impctl.safe_fall.floor.floor_library import FloorLibrary, sample_states
from impctl.safe_fall.floor.mujoco_model import ContactModel
from impctl.safe_fall.floor.profiles import FloorRollouts

__all__ = ["NOISE", "VARIANTS", "evaluate_floor_library", "variant_model"]

FloatArray = NDArray[np.float64]

#: Contact-model variants of the robustness check.
VARIANTS = ("pyramidal", "half step", "soft contact", "stiff contact", "solimp", "mu -20%",
            "mu +20%", "state noise")  # fmt: skip
#: Initial-state noise of the ``state noise`` variant: angle [rad], rate [rad/s] half-widths.
NOISE = (math.radians(0.5), math.radians(2.0))


def variant_model(cm: ContactModel, name: str) -> ContactModel:
    """A copy of the contact model with one engine setting changed (``state noise``: none)."""
    m = copy.copy(cm.model)
    if name == "pyramidal":
        m.opt.cone = mujoco.mjtCone.mjCONE_PYRAMIDAL
    elif name == "half step":
        m.opt.timestep = cm.model.opt.timestep / 2
    elif name == "soft contact":
        m.geom_solref[:, 0] = cm.model.geom_solref[:, 0] * 2
    elif name == "stiff contact":
        m.geom_solref[:, 0] = cm.model.geom_solref[:, 0] / 2
    elif name == "solimp":
        m.geom_solimp[:, 0] = 0.99
    elif name.startswith("mu"):
        m.geom_friction[:, 0] = cm.model.geom_friction[:, 0] * (0.8 if "-" in name else 1.2)
    return dataclasses.replace(cm, model=m)


def _wrap_deg(x: float) -> float:
    return math.degrees(float(wrap_angle(math.radians(x))))


def evaluate_floor_library(
    lib: FloorLibrary,
    cm: ContactModel,
    q0: FloatArray,
    v0: FloatArray,
    *,
    falls: int = 20,
    refine: bool = True,
    variants: tuple[str, ...] = VARIANTS,
    rng_seed: int = 1000,
    phi_E: float = math.radians(90.0),
) -> dict[str, Any]:
    """Errors of held-out falls, nominal and under variants (see the module docstring).

    Args:
        lib: The floor library.
        cm: Its nominal contact model.
        q0: Centre of the held-out states (the library's), configuration [rad].
        v0: Its velocity [rad/s].
        falls: Held-out falls.
        refine: Also refine each decision by rollouts from the actual state (nominal model)
            and replay both plans.
        variants: Variants to re-simulate each plan under.
        rng_seed: Seed of the held-out states, requests and noise (not the library's).
        phi_E: The seed's end angle, for ψ(φ̄_E) in the landing records [rad].

    Returns:
        JSON-ready record: per fall the request, errors and landing records (of the refined
        plan if ``refine``, else of the look-up's) and both plans' errors (``plans``);
        summaries, per plan the distributions of |error| (median, p90, max, share within).
    """
    r = cm.robot
    rng = np.random.default_rng(rng_seed)
    Q, V = sample_states(q0, v0, r.passive_idx, falls + 1, rng_seed)
    lo, hi = lib.range_deg
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise UnreachableTargetError("the floor library serves no measured range of changes")
    models = {name: variant_model(cm, name) for name in variants if name != "state noise"}
    rows = []
    unserved = 0
    for i in range(1, falls + 1):
        q, v = Q[i], V[i]
        change = float(rng.uniform(lo, hi))
        while not lib.served(change):  # a hole of every curve: refused, counted
            unserved += 1
            change = float(rng.uniform(lo, hi))
        fr = FloorRollouts(cm, q, v, knots=int(lib.arrays["u_plus"].shape[2]))
        lookup = lib.decide(q, v, change)
        dec, t_ref, n_ref = lookup, 0.0, 0
        if refine:
            t0 = time.perf_counter()
            dec, _, n_ref = lib.refine(fr, lookup, change)
            t_ref = time.perf_counter() - t0
        target = math.degrees(fr.psi_reference) + change
        qn, vn = q.copy(), v.copy()  # the noisy state, one draw per fall for both plans
        qn[r.passive_idx] += rng.uniform(-NOISE[0], NOISE[0], len(r.passive_idx))
        vn[r.passive_idx] += rng.uniform(-NOISE[1], NOISE[1], len(r.passive_idx))
        plans = {"lookup": lookup, "refined": dec} if refine else {"lookup": lookup}
        per_plan = {
            which: _replayed(fr, d.knots, target, models, variants, (qn, vn), phi_E)
            for which, d in plans.items()
        }
        final = per_plan["refined" if refine else "lookup"]
        rows.append(
            {
                "change_deg": change,
                "error_deg": final["error_deg"],
                "decide_s": lookup.decide_s,
                "refine_s": t_ref,
                "refine_rollouts": n_ref,
                "feasible": final["feasible"],
                "landing": final["landing"],
                "default": fr.landing(None, phi_E).to_dict(),
                "variants": final["variants"],
                "plans": {
                    k: {kk: vv for kk, vv in p.items() if kk != "landing"}
                    for k, p in per_plan.items()
                },  # fmt: skip
            }
        )
    summary = summarise(rows, variants)
    summary["requests_in_holes_refused"] = unserved
    return {"range_deg": [lo, hi], "falls": rows, "summary": summary}


def _replayed(
    fr: FloorRollouts,
    knots: FloatArray,
    target: float,
    models: dict[str, ContactModel],
    variants: tuple[str, ...],
    noisy: tuple[FloatArray, FloatArray],
    phi_E: float,
) -> dict[str, Any]:
    """One plan's landing on the nominal model and its errors under every variant [deg]."""
    brake = 1.0
    land = fr.landing(knots, phi_E, brake)
    out: dict[str, Any] = {
        "error_deg": _wrap_deg(land.com_azimuth_deg - target),
        "feasible": bool(fr.run(knots[None], brake).violation[0] == 0),
        "landing": land.to_dict(),
        "variants": {},
    }
    for name in variants:
        if name == "state noise":
            fv = FloorRollouts(fr.cm, *noisy, knots=fr.knots, duration=fr.duration)
        else:
            fv = FloorRollouts(models[name], fr.q0, fr.v0, knots=fr.knots, duration=fr.duration)
        fv.torque_scale = fr.torque_scale  # the plan's torques, not rescaled
        psi = float(fv.run(knots[None], brake).psi[0])
        out["variants"][name] = _wrap_deg(math.degrees(psi) - target)
    return out


def _distribution(err: FloatArray, within: float) -> dict[str, float]:
    """Median, p90 and max of |error| [deg] and the share within ``within`` [deg]."""
    if err.size == 0:
        return {}
    return {
        "median": float(np.median(err)),
        "p90": float(np.percentile(err, 90)),
        "max": float(err.max()),
        f"within_{within:g}deg": float(np.mean(err <= within)),
    }


def summarise(rows: list[dict[str, Any]], variants: tuple[str, ...]) -> dict[str, Any]:
    """Shares within 1° (nominal) and 3° (every variant), per plan, and the impact measures."""
    # a fall that does not land within the horizon (NaN) counts as a miss
    nominal = np.nan_to_num(np.array([abs(r["error_deg"]) for r in rows]), nan=np.inf)
    var = np.array([[abs(r["variants"][v]) for v in variants] for r in rows]).reshape(len(rows), -1)
    var = np.nan_to_num(var, nan=np.inf)
    refine_s = np.array([r["refine_s"] for r in rows])
    out: dict[str, Any] = {
        "falls": len(rows),
        "within_1deg_nominal": float(np.mean(nominal <= 1.0)),
        "nominal_abs_error_deg": {"median": float(np.median(nominal)), "max": float(nominal.max())},
        "within_3deg_under_variants": float(np.mean(var <= 3.0)) if var.size else None,
        "per_variant_within_3deg": {
            v: float(np.mean(var[:, j] <= 3.0)) for j, v in enumerate(variants)
        },
        "per_variant_median_abs_error_deg": {
            v: float(np.median(var[:, j])) for j, v in enumerate(variants)
        },
        "decide_s": [r["decide_s"] for r in rows],
        "refine_s_median": float(np.median(refine_s)),
        "refine_s_p99": float(np.percentile(refine_s, 99)),
        "refine_rollouts": {
            "median": float(np.median([r["refine_rollouts"] for r in rows])),
            "max": int(max(r["refine_rollouts"] for r in rows)),
        },
        "plans": {},
    }
    for which in rows[0].get("plans", {}):
        e = np.array([abs(r["plans"][which]["error_deg"]) for r in rows])
        ev = np.array([[abs(r["plans"][which]["variants"][v]) for v in variants] for r in rows])
        out["plans"][which] = {
            "nominal_abs_error_deg": _distribution(np.nan_to_num(e, nan=np.inf), 1.0),
            "variants_abs_error_deg": _distribution(np.nan_to_num(ev, nan=np.inf).ravel(), 3.0),
            "per_variant_within_3deg": {
                v: float(np.mean(np.nan_to_num(ev[:, j], nan=np.inf) <= 3.0))
                for j, v in enumerate(variants)
            },
        }
    out["not_landed_nominal"] = int(sum(not r["landing"]["landed"] for r in rows))
    for key in ("peak_force", "normal_speed", "t_impact"):
        for which in ("landing", "default"):
            vals = [r[which][key] for r in rows if r[which]["landed"]]
            name = "planned" if which == "landing" else "default"
            out[f"{key}_{name}_median"] = float(np.median(vals)) if vals else None
    return out
