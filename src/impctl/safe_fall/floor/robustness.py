"""Held-out falls of the floor planner, re-simulated under contact-model variants.

A claim of accuracy is a distribution over falls the library never saw and over engine settings
it was not planned with. :func:`evaluate_floor_library` samples held-out detection states (the
library's box, another seed), requests changes uniformly inside the library's measured range,
decides (look-up, optionally refined; a request no library state serves is refused, counted
and redrawn), and rolls the plan out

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
        refine: Refine each decision by secant rollouts from the actual state.
        variants: Variants to re-simulate each plan under.
        rng_seed: Seed of the held-out states, requests and noise (not the library's).
        phi_E: The seed's end angle, for ψ(φ̄_E) in the landing records [rad].

    Returns:
        JSON-ready record: per fall the request, errors and landing records; summaries.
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
        dec = lib.decide(q, v, change)
        t0 = time.perf_counter()
        n_ref = 0
        if refine:
            dec, _, n_ref = lib.refine(fr, dec, change)
        t_ref = time.perf_counter() - t0
        target = math.degrees(fr.psi_reference) + change
        brake = 1.0
        land = fr.landing(dec.knots, phi_E, brake)
        default = fr.landing(None, phi_E)
        row: dict[str, Any] = {
            "change_deg": change,
            "error_deg": _wrap_deg(land.com_azimuth_deg - target),
            "decide_s": dec.decide_s,
            "refine_s": t_ref,
            "refine_rollouts": n_ref,
            "feasible": bool(fr.run(dec.knots[None], brake).violation[0] == 0),
            "landing": land.to_dict(),
            "default": default.to_dict(),
            "variants": {},
        }
        for name in variants:
            if name == "state noise":
                qn, vn = q.copy(), v.copy()
                qn[r.passive_idx] += rng.uniform(-NOISE[0], NOISE[0], len(r.passive_idx))
                vn[r.passive_idx] += rng.uniform(-NOISE[1], NOISE[1], len(r.passive_idx))
                fv = FloorRollouts(cm, qn, vn, knots=fr.knots, duration=fr.duration)
            else:
                fv = FloorRollouts(models[name], q, v, knots=fr.knots, duration=fr.duration)
            fv.torque_scale = fr.torque_scale  # the plan's torques, not rescaled
            psi = float(fv.run(dec.knots[None], brake).psi[0])
            row["variants"][name] = _wrap_deg(math.degrees(psi) - target)
        rows.append(row)
    summary = summarise(rows, variants)
    summary["requests_in_holes_refused"] = unserved
    return {"range_deg": [lo, hi], "falls": rows, "summary": summary}


def summarise(rows: list[dict[str, Any]], variants: tuple[str, ...]) -> dict[str, Any]:
    """Shares within 1° (nominal) and 3° (every variant), and the impact measures."""
    # a fall that does not land within the horizon (NaN) counts as a miss
    nominal = np.nan_to_num(np.array([abs(r["error_deg"]) for r in rows]), nan=np.inf)
    var = np.array([[abs(r["variants"][v]) for v in variants] for r in rows]).reshape(len(rows), -1)
    var = np.nan_to_num(var, nan=np.inf)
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
        "refine_s_median": float(np.median([r["refine_s"] for r in rows])),
    }
    out["not_landed_nominal"] = int(sum(not r["landing"]["landed"] for r in rows))
    for key in ("peak_force", "normal_speed", "t_impact"):
        for which in ("landing", "default"):
            vals = [r[which][key] for r in rows if r[which]["landed"]]
            name = "planned" if which == "landing" else "default"
            out[f"{key}_{name}_median"] = float(np.median(vals)) if vals else None
    return out
