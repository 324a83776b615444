"""The declared ``[params]`` of the swing-up runners of Chapters 2–3, one table per runner.

Each parameter's type, range, unit and default is stated here once
(:class:`~impctl.runners.params.Param`); :mod:`impctl.runners.swingup` reads every value
through it (:class:`~impctl.runners.params.ParamValues`). The choices of a string parameter are
the library's own tuple where the library checks it (``ADAPT_MODES``, ``MODELS``,
``FRICTION_MODES``, ``STROKES``, ``ROA_METHODS``).
"""

from __future__ import annotations

import math
from typing import Any

from impctl.runners.params import Param, duration_param, gain_param, q0_param, v0_param
from impctl.runners.sweeps import IMPULSE_GAIN, IMPULSE_TIMEOUT_S, IMPULSE_TOL
from impctl.swingup.adapt import ADAPT_MODES, MODELS
from impctl.swingup.energy_pumping import PUMP_SIZES, PUMPING_TORQUES
from impctl.swingup.friction import COAST_LOSSES, FRICTION_MODES
from impctl.swingup.handover import ROA_EXITS, ROA_METHODS
from impctl.swingup.rest_to_rest import STROKES, WRONG_WAY_DOC, WRONG_WAYS

__all__ = [
    "SWINGUP_PARAMS",
    "IMPULSE_MODES",
    "HANDOVERS",
    "HOLDS",
    "LAWS",
    "FINISHES",
]

#: Impulse realisations: ideal jumps, high-gain torques, capped torques inside the controller.
IMPULSE_MODES = ("ideal", "high-gain", "saturated")
#: Switches into the linear controller: the seed's rule, the verified region of attraction.
HANDOVERS = ("seed", "roa")
#: Holds of the active joint: Eq. (3.6) as printed, or with feedback about where it rests.
HOLDS = ("seed", "feedback")
#: The storage-function laws: Eq. (3.38), Eq. (3.69).
LAWS = ("xin_kaneda", "alternate")
#: Ends of the storage-function swing-ups: the seed's capture, or (once the law stalls short of
#: E_des) rest-to-rest regulation with deficit strokes.
FINISHES = ("storage", "rest_to_rest")


def _declared() -> dict[str, tuple[Param, ...]]:
    pos: dict[str, Any] = {"lo": 0.0, "lo_open": True}

    def torque_cap(name: str, doc: str) -> Param:  # [N·m], inf: none
        return Param(
            name, "float", unit="N·m", **pos, hi=1e6, inf_ok=True, default=math.inf, doc=doc
        )

    def choice(name: str, choices: tuple[str, ...], default: str, doc: str) -> Param:
        return Param(name, "str", choices=choices, default=default, doc=doc)

    common = (
        q0_param(length=2, required=True),
        v0_param(length=2, required=True),
        duration_param(required=True),
        Param(
            "t0",
            "float",
            unit="s",
            lo=-1000.0,
            hi=1000.0,
            default=0.0,
            doc="time origin of the run",
        ),
        choice(
            "impulses",
            IMPULSE_MODES,
            "ideal",
            "impulse realisation: ideal jumps, high-gain torques, capped torques",
        ),
        gain_param(default=IMPULSE_GAIN),
        torque_cap("impulse_cap_Nm", "peak-torque cap of impulses = 'saturated' (inf: no cap)"),
        Param(
            "impulse_tol",
            "float",
            unit="rad/s",
            **pos,
            hi=10.0,
            default=IMPULSE_TOL,
            doc="velocity tolerance ending a 'saturated' impulse",
        ),
        Param(
            "impulse_timeout_s",
            "float",
            unit="s",
            **pos,
            hi=10.0,
            default=IMPULSE_TIMEOUT_S,
            doc="longest 'saturated' impulse",
        ),
        choice(
            "handover",
            HANDOVERS,
            "seed",
            "switch to the linear controller by the seed's rule or only inside its "
            "verified region of attraction (Ch. 4)",
        ),
        torque_cap(
            "torque_limit",
            "effort limit used to verify the linear controller's region of attraction",
        ),
        Param(
            "enter_fraction",
            "float",
            **pos,
            hi=1.0,
            default=0.5,
            doc="enter the linear controller when V < enter_fraction·c",
        ),
        choice(
            "roa_method",
            ROA_METHODS,
            "simulation",
            "how the level c of the region of attraction is estimated",
        ),
        Param(
            "rollout",
            "bool",
            default=True,
            doc="also enter when a rollout of the nominal linear loop converges",
        ),
        choice(
            "roa_exit",
            ROA_EXITS,
            "level",
            "leave the linear controller when V rises above max(c, 2 V(entry)) ('level'), "
            "or only if, there, the rollout test fails too ('rollout')",
        ),
        choice(
            "adapt",
            ADAPT_MODES,
            "none",
            "as a policy: correct the energy target at passive apexes ('apex'), after "
            "identifying the energy from the samples ('identify')",
        ),
        choice(
            "rollout_model",
            MODELS,
            "nominal",
            "with adapt = 'identify...': run the hand-over's rollout test on the nominal "
            "or the identified model",
        ),
        choice(
            "linear_model",
            MODELS,
            "nominal",
            "with adapt = 'identify...': the linear controller's LQR gain (Q = I, R = 1) "
            "designed on the nominal or the identified model",
        ),
        Param(
            "apex_gain",
            "float",
            **pos,
            hi=1.99,
            default=1.0,
            doc="fraction of the apex energy deficit added to the target per apex",
        ),
    )
    regulation = (
        choice(
            "hold",
            HOLDS,
            "seed",
            "hold the active joint by Eq. (3.6) as printed, or by Eq. (3.6) plus feedback "
            "about where it rests (k_p = 400, k_d = 40), which holds it on a plant that "
            "differs from the model",
        ),
        choice(
            "stroke",
            STROKES,
            "fixed",
            "rest-to-rest maneuvers to the far bound (seed), or started where the torque "
            "moves the joint now and ended where the predicted energy meets the target",
        ),
        choice("wrong_way", WRONG_WAYS, "start", WRONG_WAY_DOC),
        choice(
            "friction",
            FRICTION_MODES,
            "none",
            "joint friction in the laws: none (seed), the URDF's <dynamics damping "
            "friction> (active joint compensated, passive dissipation in the predictions), or "
            "identified online from the samples with the URDF's as the prior (a policy)",
        ),
        choice(
            "coast_loss", COAST_LOSSES, "none", "target + the passive friction's loss on the coast"
        ),
    )
    ratios = regulation + (
        Param(
            "k2_ratio_up",
            "float",
            default=2.0,
            **pos,
            hi=100.0,
            doc="k2 = ratio·max m when adding energy (Eqs. 3.30-3.31)",
        ),
        Param(
            "k2_ratio_down",
            "float",
            default=0.5,
            **pos,
            hi=100.0,
            doc="k2 = ratio·min m when removing energy (Eqs. 3.30-3.31)",
        ),
    )
    delta = Param(
        "delta",
        "float",
        unit="J",
        **pos,
        hi=100.0,
        required=True,
        doc="energy band of the rest-to-rest maneuvers (Sec. 3.3.2)",
    )

    def v_first(**kw: Any) -> Param:  # the active velocity after the first impulse
        return Param("v_first", "float", unit="rad/s", lo=-100.0, hi=100.0, **kw)

    def alpha(section: str) -> Param:
        doc = f"half-width of the rest-to-rest range (Sec. {section})"
        return Param("alpha", "float", unit="rad", **pos, hi=1.5, required=True, doc=doc)

    alpha_max = Param(
        "alpha_max",
        "float",
        unit="rad",
        **pos,
        hi=1.5,
        doc="stroke = 'deficit': half-width of the range the maneuvers may use (default alpha)",
    )
    storage = (
        Param("kp", "float", **pos, hi=1e4, required=True, doc="k_p of Eq. (3.38)"),
        Param("kd", "float", **pos, hi=1e4, required=True, doc="k_d of Eq. (3.38)"),
        Param("ke", "float", **pos, hi=1e4, required=True, doc="k_e of Eq. (3.38)"),
        Param("kc", "float", lo=0.0, hi=1e4, required=True, doc="k_c of Eq. (3.38)"),
        Param(
            "kc_V", "float", lo=0.0, hi=1e4, default=0.0, doc="k_c = kc/(1 + kc_V V(x)) (Eq. 3.65)"
        ),
        Param("law", "str", choices=LAWS, required=True, doc="Eq. (3.38) or Eq. (3.69)"),
        Param("impulsive", "bool", required=True, doc="add impulsive braking (Sec. 3.4)"),
        Param("theorem_check", "bool", default=False, doc="evaluate Theorem 3.4.1's sets"),
        choice(
            "finish",
            FINISHES,
            "storage",
            "end by the storage law's capture (seed), or, once the law stalls short of "
            "E_des, by rest-to-rest regulation with deficit strokes and a held joint",
        ),
        Param(
            "finish_alpha_deg",
            "float",
            unit="deg",
            **pos,
            hi=90.0,
            default=5.0,
            doc="finish = 'rest_to_rest': alpha of the regulation (Eq. 3.34)",
        ),
        Param(
            "finish_alpha_max_deg",
            "float",
            unit="deg",
            **pos,
            hi=90.0,
            default=30.0,
            doc="finish = 'rest_to_rest': largest half-width of the deficit strokes",
        ),
        Param(
            "finish_band",
            "float",
            **pos,
            hi=1.0,
            default=0.2,
            doc="finish = 'rest_to_rest': hand over once the storage law stalls with "
            "|E_des - E| below this fraction of E_des",
        ),
        Param(
            "finish_delta",
            "float",
            unit="J",
            **pos,
            hi=100.0,
            default=0.1,
            doc="finish = 'rest_to_rest': energy band of the regulation (Eq. 3.34)",
        ),
        Param(
            "capture_eps",
            "float",
            **pos,
            hi=10.0,
            required=True,
            doc="switch to LQR below this distance from upright",
        ),
    )
    kick = (  # at rest near hanging: an equilibrium of A's and the storage-function laws
        choice(
            "first_kick",
            ("none", "slow"),
            "none",
            "at rest within 0.05 rad of hanging (where the law gives τ = 0), first an "
            "impulse to v_a = v_first ('slow'), or the law as printed ('none')",
        ),
        v_first(default=3.0, doc="first_kick = 'slow': active velocity after the kick"),
    )
    return {
        "run_pendubot_p2": common
        + ratios
        + (
            alpha("2.3"),
            delta,
            alpha_max,
            Param(
                "transfer_duration",
                "float",
                unit="s",
                **pos,
                hi=100.0,
                required=True,
                doc="duration of step 2, link 1 to upright (Sec. 2.2)",
            ),
            Param(
                "held_target",
                "bool",
                default=True,
                doc="regulate E to the highest potential reachable with link 1 held",
            ),
        ),
        "run_acrobot_rest_to_rest": common
        + ratios
        + (
            alpha("3.3.2.2"),
            alpha_max,
            delta,
        )
        + kick,
        "run_acrobot_impulsive": common
        + ratios
        + (
            Param("lam", "float", **pos, hi=100.0, required=True, doc="λ of Eq. (3.34)"),
            delta,
            Param(
                "gamma_deg",
                "float",
                unit="deg",
                **pos,
                hi=180.0,
                required=True,
                doc="γ of Eq. (3.34)",
            ),
            Param(
                "alpha_deg",
                "float",
                unit="deg",
                **pos,
                hi=90.0,
                required=True,
                doc="α of Eq. (3.34)",
            ),
            Param(
                "alpha_max_deg",
                "float",
                unit="deg",
                **pos,
                hi=90.0,
                doc="stroke = 'deficit': half-width of the range the maneuvers may use "
                "(default alpha_deg)",
            ),
            v_first(required=True, doc="elbow velocity after the first impulse (Sec. 3.3.3.2)"),
            choice(
                "pumping_torque",
                PUMPING_TORQUES,
                "hold",
                "torque between pumping impulses: v̇_a = 0 by the model ('hold'), none "
                "('zero'), or v̇_a = -40 (v_a - v_a+) about the velocity the impulse set "
                "('feedback': reaches the bound on a plant with friction on the active joint)",
            ),
            choice(
                "pump_size",
                PUMP_SIZES,
                "lambda",
                "pumping impulses v_a+ = -lam v_a- (seed), or never past E_des ('deficit': "
                "the last impulse ends at the target energy by Eq. 3.23)",
            ),
            choice(
                "first_kick",
                ("rest", "slow"),
                "rest",
                "first impulse when the elbow starts exactly at rest (seed) or slower than "
                "v_first (noise-proof in a sampled loop)",
            ),
        ),
        "run_storage_function": common + storage + kick,
    }


#: Declared ``[params]`` of each swing-up runner (runner function name → declaration).
SWINGUP_PARAMS: dict[str, tuple[Param, ...]] = _declared()
