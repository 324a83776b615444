"""The swing-ups of the robustness study and their effort limits.

No numerical imports: the command line lists them in its help.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Case:
    """One swing-up of the table.

    Attributes:
        label: Row label.
        scenario: Scenario name.
        torque_limit: Effort limit [N·m].
        limit_source: Where the limit comes from.
    """

    label: str
    scenario: str
    torque_limit: float
    limit_source: str


#: The swing-ups of Chs. 2–3 with their effort limits (10 × the seed's continuous torque).
CASES: dict[str, Case] = {
    "pendubot_p2_swingup": Case(
        "Pendubot P-2 (Sec. 2.2)",
        "pendubot_p2_swingup",
        30.0,
        "the seed prints no torque for the P-2: 10 × impctl's ideal-run maximum continuous "
        "torque (3.06 N·m)",
    ),
    "acrobot_swingup_rest_to_rest": Case(
        "Acrobot A rest-to-rest (3.3.2)",
        "acrobot_swingup_rest_to_rest",
        125.0,
        "seed prints no torque for A; that of B (same robot and rest-to-rest law): 10 × 12.5",
    ),
    "acrobot_swingup_impulsive": Case(
        "Acrobot B impulsive pumping (3.3.3)",
        "acrobot_swingup_impulsive",
        125.0,
        "10 × 12.5 N·m (Sec. 3.3.3.2)",
    ),
    "acrobot_xin_kaneda": Case(
        "Acrobot C Xin–Kaneda (baseline)", "acrobot_xin_kaneda", 200.0, "10 × 20 N·m (Sec. 3.3.3.2)"
    ),
    "acrobot_xin_kaneda_impulsive": Case(
        "Acrobot D Xin–Kaneda + braking (3.4.2)",
        "acrobot_xin_kaneda_impulsive",
        200.0,
        "10 × 20 N·m, the continuous law of C",
    ),
    "acrobot_alternate_impulsive": Case(
        "Acrobot E alternate law + braking (3.4.3)",
        "acrobot_alternate_impulsive",
        150.0,
        "10 × 15 N·m (Sec. 3.4.3.2)",
    ),
}


#: The levers of the storage-function swing-ups (C, D, E): the stall exit to rest-to-rest
#: regulation, pulses ended at their floor and the hand-over options of ``docs/policies.md``.
_STORAGE_LEVERS: dict[str, object] = {
    "finish": "rest_to_rest",
    "impulse_end": "settled",
    "roa_exit": "rollout",
    "rollout_model": "identified",
    "linear_model": "identified",
}

#: The best measured option set per swing-up in the robustness table (``docs/policies.md``,
#: "Levers"): ``(adapt, options)``, as ``impctl robustness CASE --adapt ADAPT --set K=V …``.
#: The scenarios' defaults stay the seed's laws; these are options.
LEVER_SETS: dict[str, tuple[str, dict[str, object]]] = {
    "pendubot_p2_swingup": (
        "identify+apex",
        {"hold": "feedback", "impulse_end": "settled", "stroke": "deficit", "alpha_max": 0.35},
    ),
    "acrobot_swingup_rest_to_rest": ("identify+apex", {}),
    "acrobot_swingup_impulsive": (
        "identify+apex",
        {
            "hold": "feedback",
            "stroke": "deficit",
            "alpha_max_deg": 30.0,
            "impulse_end": "settled",
            "rollout_model": "identified",
        },
    ),
    "acrobot_xin_kaneda": ("identify", dict(_STORAGE_LEVERS)),
    # D and E share C's storage function and its stall: C's levers (docs/policies.md, "D and E
    # with the storage-function levers")
    "acrobot_xin_kaneda_impulsive": ("identify", dict(_STORAGE_LEVERS)),
    "acrobot_alternate_impulsive": ("identify", dict(_STORAGE_LEVERS)),
}
