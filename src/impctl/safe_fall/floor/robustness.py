"""Held-out falls of the floor planner, re-simulated under contact-model variants.

A claim of accuracy is a distribution over falls the library never saw and over engine settings
it was not planned with. :func:`evaluate_floor_library` samples held-out detection states (the
library's box, another seed), draws a request per state — from what the floor promises from
that state (:meth:`~.floor_library.FloorLibrary.promised`, the measure of the accuracy claims)
and, as the old measure beside it, uniformly in the library's whole measured range (counting
the share the promise refuses) — decides (the look-up and, optionally, the look-up refined by
rollouts from the actual state on the nominal model), and rolls the plans out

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
from impctl.errors import LibraryError, UnreachableTargetError
from impctl.safe_fall.floor.floor_library import NOT_LANDED_DEG, FloorLibrary, sample_states
from impctl.safe_fall.floor.landing import landing_of
from impctl.safe_fall.floor.mujoco_model import ContactModel
from impctl.safe_fall.floor.profiles import FloorRollouts

__all__ = [
    "ENSEMBLE",
    "NOISE",
    "SELECTIONS",
    "VARIANTS",
    "draw_from",
    "ensemble_draws",
    "evaluate_floor_library",
    "variant_model",
]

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


#: Contact-model draws the robust selection scores plans on, and their seed (not the held-out
#: falls' nor the library's).
ENSEMBLE = (8, 7)
#: How :func:`evaluate_floor_library` and the CLI refine a decision: ``robust``
#: (:meth:`~.floor_library.FloorLibrary.robust_refine`) or ``nominal``
#: (:meth:`~.floor_library.FloorLibrary.refine` alone, the old rule).
SELECTIONS = ("robust", "nominal")


def ensemble_draws(cm: ContactModel, n: int = ENSEMBLE[0], rng_seed: int = ENSEMBLE[1]
                   ) -> list[tuple[ContactModel, FloatArray, FloatArray]]:  # fmt: skip
    """Seeded contact-model draws for the robust selection, independent of :data:`VARIANTS`.

    Each draw changes every setting at once: solref time constant × 2^U(−1, 1), solimp d₀
    U(0.9, 0.99), μ × U(0.75, 1.25), and a start offset U(±:data:`NOISE`) on each passive
    angle and rate. Returns (model, Δq, Δv) per draw.
    """
    rng = np.random.default_rng(rng_seed)
    r, out = cm.robot, []
    for _ in range(n):
        m = copy.copy(cm.model)
        m.geom_solref[:, 0] = cm.model.geom_solref[:, 0] * 2.0 ** rng.uniform(-1.0, 1.0)
        m.geom_solimp[:, 0] = rng.uniform(0.9, 0.99)
        m.geom_friction[:, 0] = cm.model.geom_friction[:, 0] * rng.uniform(0.75, 1.25)
        dq, dv = np.zeros(cm.robot.nq), np.zeros(cm.robot.nv)
        dq[r.passive_idx] = rng.uniform(-NOISE[0], NOISE[0], len(r.passive_idx))
        dv[r.passive_idx] = rng.uniform(-NOISE[1], NOISE[1], len(r.passive_idx))
        out.append((dataclasses.replace(cm, model=m), dq, dv))
    return out


def _wrap_deg(x: float) -> float:
    return math.degrees(float(wrap_angle(math.radians(x))))


def draw_from(intervals: list[tuple[float, float]], rng: np.random.Generator) -> float:
    """A change drawn uniformly from a union of disjoint intervals [deg] (points: uniformly)."""
    widths = np.array([b - a for a, b in intervals], float)
    if widths.sum() <= 0.0:
        return float(intervals[int(rng.integers(len(intervals)))][0])
    u = float(rng.uniform(0.0, widths.sum()))
    k = int(np.searchsorted(np.cumsum(widths), u, side="right").clip(0, len(widths) - 1))
    return float(intervals[k][0] + u - (np.cumsum(widths)[k] - widths[k]))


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
    measures: tuple[str, ...] = ("promised", "range"),
    selection: str = "robust",
) -> dict[str, Any]:
    """Errors of held-out falls, nominal and under variants (see the module docstring).

    Each held-out detection state gets one request per measure: ``"promised"``, drawn
    uniformly from what the floor promises from that state (:meth:`FloorLibrary.promised`; a
    state promised nothing is counted and has no request); ``"range"``, the old measure, drawn
    uniformly in the library's measured range (a request in a hole of every curve redrawn and
    counted), decided with the promise if it is promised and else by the old look-up
    (``promise=False``), the share it would have refused counted.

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
        measures: Which requests to draw per state (see above).
        selection: How to refine (:data:`SELECTIONS`): ``robust``
            (:meth:`FloorLibrary.robust_refine` on :func:`ensemble_draws`) or ``nominal``
            (:meth:`FloorLibrary.refine`).

    Returns:
        JSON-ready record: ``falls`` (per state, per measure the request, the plans' errors and
        the landing record of the final plan; the default fall's landing), ``summary`` (the
        first measure's) and ``summaries`` (per measure: |error| distributions per plan, the
        shares within 1° nominal and 3° under the variants, impact measures, refusals).
    """
    r = cm.robot
    rng = np.random.default_rng(rng_seed)
    Q, V = sample_states(q0, v0, r.passive_idx, falls + 1, rng_seed)
    lo, hi = lib.range_deg
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise UnreachableTargetError("the floor library serves no measured range of changes")
    models = {name: variant_model(cm, name) for name in variants if name != "state noise"}
    if selection not in SELECTIONS:
        raise LibraryError(
            f"the floor library's refinement {selection!r} is not one of {', '.join(SELECTIONS)}"
        )
    draws = ensemble_draws(cm) if selection == "robust" else []
    rows = []
    unserved, unpromised = 0, 0
    for i in range(1, falls + 1):
        q, v = Q[i], V[i]
        fr = FloorRollouts(cm, q, v, knots=int(lib.arrays["u_plus"].shape[2]))
        promise = lib.promised(q, v)
        row: dict[str, Any] = {
            "promised_deg": promise,
            "default": fr.landing(None, phi_E).to_dict(),
        }
        plans: dict[tuple[str, str], FloatArray] = {}
        for measure in measures:
            if measure == "promised":
                if not promise:
                    unpromised += 1
                    continue
                change = draw_from(promise, rng)
            else:
                change = float(rng.uniform(lo, hi))
                while not lib.served(change):  # a hole of every curve: redrawn, counted
                    unserved += 1
                    change = float(rng.uniform(lo, hi))
            inside = any(a <= change <= b for a, b in promise)
            lookup = lib.decide(q, v, change, promise=inside)
            dec, t_ref, n_ref = lookup, 0.0, 0
            if refine:
                t0 = time.perf_counter()
                dec, _, n_ref = (lib.robust_refine(fr, lookup, change, draws) if draws
                                 else lib.refine(fr, lookup, change))  # fmt: skip
                t_ref = time.perf_counter() - t0
            row[measure] = {"change_deg": change, "promised": inside, "decide_s": lookup.decide_s,
                            "refine_s": t_ref, "refine_rollouts": n_ref,
                            "margin_deg": dec.margin_deg, "index": dec.index,
                            "scale": dec.scale, "knots": dec.knots.tolist(),
                            "plans": {}}  # fmt: skip
            plans[(measure, "lookup")] = lookup.knots
            if refine:
                plans[(measure, "refined")] = dec.knots
        qn, vn = q.copy(), v.copy()  # the noisy state, one draw per fall for every plan
        qn[r.passive_idx] += rng.uniform(-NOISE[0], NOISE[0], len(r.passive_idx))
        vn[r.passive_idx] += rng.uniform(-NOISE[1], NOISE[1], len(r.passive_idx))
        if plans:
            _replay(fr, plans, row, models, variants, (qn, vn), phi_E)
        rows.append(row)
    summaries = {m: summarise([r_[m] | {"default": r_["default"]} for r_ in rows if m in r_],
                              variants) for m in measures}  # fmt: skip
    if "range" in summaries:
        ranged = [r_["range"] for r_ in rows if "range" in r_]
        summaries["range"]["requests_in_holes_refused"] = unserved
        summaries["range"]["share_not_promised"] = float(
            np.mean([not x["promised"] for x in ranged])
        )
    if "promised" in summaries:
        summaries["promised"]["states_promised_nothing"] = unpromised
    return {"range_deg": [lo, hi], "falls": rows, "summary": summaries[measures[0]],
            "summaries": summaries}  # fmt: skip


def _replay(
    fr: FloorRollouts,
    plans: dict[tuple[str, str], FloatArray],
    row: dict[str, Any],
    models: dict[str, ContactModel],
    variants: tuple[str, ...],
    noisy: tuple[FloatArray, FloatArray],
    phi_E: float,
) -> None:
    """Every plan's landing on the nominal model and its errors under every variant [deg].

    The plans of one fall share each variant's model and start, so they are rolled out in one
    batch per variant; the errors and records are written into ``row[measure]``.
    """
    brake = 1.0
    keys = list(plans)
    X = np.array([plans[k] for k in keys])
    nominal = fr.run(X, brake)
    for j, (measure, which) in enumerate(keys):
        target = math.degrees(fr.psi_reference) + row[measure]["change_deg"]
        rec = {"error_deg": _wrap_deg(math.degrees(float(nominal.psi[j])) - target),
               "feasible": bool(nominal.violation[j] == 0), "variants": {}}  # fmt: skip
        row[measure]["plans"][which] = rec
        final = which == "refined" or "refined" not in {w for m, w in keys if m == measure}
        if final:
            land = landing_of(fr.cm, fr.start, nominal.states[j], nominal.sensordata[j], phi_E)
            row[measure].update(error_deg=rec["error_deg"], feasible=rec["feasible"],
                                landing=land.to_dict())  # fmt: skip
    for name in variants:
        # the plans' torques, timing and horizon, not rescaled to the variant's default fall
        fv = fr.moved(q0=noisy[0], v0=noisy[1]) if name == "state noise" else fr.moved(models[name])
        psi = fv.run(X, brake).psi
        for j, (measure, which) in enumerate(keys):
            target = math.degrees(fr.psi_reference) + row[measure]["change_deg"]
            err = _wrap_deg(math.degrees(float(psi[j])) - target)
            row[measure]["plans"][which]["variants"][name] = err
    for measure in {m for m, _ in keys}:
        plans_m = row[measure]["plans"]
        row[measure]["variants"] = plans_m["refined" if "refined" in plans_m else "lookup"][
            "variants"
        ]


def _distribution(err: FloatArray, within: float) -> dict[str, float]:
    """Median, p90 and max of |error| [deg] and the share within ``within`` [deg]."""
    if err.size == 0:
        return {}
    err = np.minimum(err, NOT_LANDED_DEG)  # a fall that does not land: a miss of 180°
    return {
        "median": float(np.median(err)),
        "p90": float(np.percentile(err, 90)),
        "max": float(err.max()),
        f"within_{within:g}deg": float(np.mean(err <= within)),
    }


def summarise(rows: list[dict[str, Any]], variants: tuple[str, ...]) -> dict[str, Any]:
    """Shares within 1° (nominal) and 3° (every variant), per plan, and the impact measures."""
    if not rows:
        return {"falls": 0}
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
    out["impact"] = impact_measures(rows)
    for key in ("peak_force", "normal_speed", "t_impact"):
        for name in ("planned", "default"):
            out[f"{key}_{name}_median"] = out["impact"][key][name].get("median")
    return out


def impact_measures(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Peak impact force [N], impact speed [m/s], time [s]: planned and default falls.

    p10, median and p90 over the falls that land, and the median of the per-fall ratio.
    """
    out: dict[str, Any] = {}
    both = [r for r in rows if r["landing"]["landed"] and r["default"]["landed"]]
    for key in ("peak_force", "normal_speed", "t_impact"):
        out[key] = {}
        for which, name in (("landing", "planned"), ("default", "default")):
            vals = np.array([r[which][key] for r in rows if r[which]["landed"]], float)
            out[key][name] = (
                dict(zip(("p10", "median", "p90"), map(float, np.percentile(vals, [10, 50, 90])),
                         strict=True)) if vals.size else {}
            )  # fmt: skip
        ratio = [r["landing"][key] / r["default"][key] for r in both if r["default"][key] > 0]
        out[key]["median_ratio_planned_to_default"] = float(np.median(ratio)) if ratio else None
    return out
