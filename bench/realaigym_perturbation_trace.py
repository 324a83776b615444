"""Why perturbed runs of RealAIGym's robustness benchmark fail: impctl's stage history per run.

Runs the perturbation criterion exactly as :mod:`realaigym_robustness` does (the same
benchmarker, settings and ``np.random.seed(rng_seed)``, so the draws are those of a
``--criteria perturbation`` run with the same seed) and records, per run, the Gaussian torque
pulses (centre, σ, amplitude per joint), the policy's stage transitions and events, and the
state at the end. Each run is classified by what the controller was doing:

* ``ok``: success (final state within (0.35, 0.35, 1, 1) of the upright);
* ``never_linear``: the swing-up never reached the linear controller;
* ``left_late``: the linear controller was left after a pulse and the re-entered swing-up had
  not reached it again by 10 s (``t_left`` and the time left after the last pulse say why);
* ``terminated``: the policy stopped (the linear stage diverged without the hand-over);
* ``linear_end``: in the linear controller at the end but outside the success box;
* ``other``: none of these.

    /work/venv-rag/bin/python bench/realaigym_perturbation_trace.py acrobot --rag /work/rag \\
        --controller impctl_b_onset --rng-seed 0 --out /tmp/trace.json
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import realaigym_robustness as rr  # noqa: E402


class _Recorder:
    """The benchmarker's controller: records each run's stage history before a reset."""

    def __init__(self, ctrl: Any) -> None:
        self.ctrl = ctrl
        self.runs: list[dict[str, Any]] = []
        self._x: Any = None
        self._t = 0.0
        self._used = False
        self._trace: list[list[Any]] = []
        self._n = 0

    def _save(self) -> None:
        if not self._used:
            return
        pol = self.ctrl.pol
        c = pol.controller
        self.runs.append(
            {
                "transitions": [[round(t, 3), p] for t, p in getattr(c, "transitions", [])],
                "events": [[round(t, 3), g, p] for t, g, p in pol.events],
                "terminated": bool(pol.terminated),
                "phase_end": pol.phase,
                "x_end": [round(float(v), 3) for v in self._x],
                "t_end": self._t,
                "trace": self._trace,
            }
        )
        self._used = False
        self._trace, self._n = [], 0

    def init(self) -> None:
        self.ctrl.init()

    def reset(self) -> None:
        self._save()
        self.ctrl.reset()

    def get_control_output(self, x: Any, t: float | None = None) -> Any:
        self._used, self._x, self._t = True, np.asarray(x, float).copy(), float(t or 0.0)
        tau = self.ctrl.get_control_output(x, t)
        if self._n % 25 == 0:  # every 50 ms: t, energy of the model, phase, x
            pol = self.ctrl.pol
            q = self._x[:2] + pol._offset
            e = float(pol.robot.energy(q, self._x[2:]))
            self._trace.append([round(self._t, 3), round(e, 3), pol.phase, *self._x.round(3)])
        self._n += 1
        return tau


def _pulses(mu: Any, sigma: Any, amp: Any) -> list[list[float]]:
    """(t, joint, σ, amplitude) of every pulse, in time order."""
    out = [
        [round(float(mu[j][i]), 3), j, round(float(sigma[j][i]), 3), round(float(amp[j][i]), 2)]
        for j in range(2)
        for i in range(len(mu[j]))
    ]
    return sorted(out)


def _phase_at(trans: list[list[Any]], t: float) -> str:
    ph = ""
    for tt, p in trans:
        if tt <= t:
            ph = p
    return ph


def classify(run: dict[str, Any]) -> str:
    """The failure class of one traced run (module docstring)."""
    if run["success"]:
        return "ok"
    trans = run["transitions"]
    lin = [t for t, p in trans if p == "linear"]
    if run["terminated"]:
        return "terminated"
    if not lin:
        return "never_linear"
    if run["phase_end"] == "linear":
        return "linear_end"
    return "left_late"


def cause(run: dict[str, Any], e_des: float, active: int) -> str:
    """Why a run failed, from its stage history and its 50 ms samples (``trace``).

    ``caught_late``: in the linear controller at 10 s, outside the success box.
    ``left_at_entry``: the linear controller was left within 0.1 s of entering it.
    ``runaway``: in the rest-to-rest regulation (its ``:hold``/``:maneuver`` sub-phases) the
    active joint ran faster than 30 rad/s (the regulation's own strokes stay below ≈ 20).
    ``knocked_down``: never caught, energy over the last 2 s more than 30 % of E_des short.
    ``regulating``: never caught otherwise. ``left_late``: caught once, left, not caught again.
    """
    if run["success"]:
        return "ok"
    if run["terminated"]:
        return "terminated"
    trans = run["transitions"]
    stays = [
        t1 - t0 for (t0, p), (t1, _) in zip(trans[:-1], trans[1:], strict=False) if p == "linear"
    ]
    if run["phase_end"] == "linear":
        return "caught_late"
    if any(d <= 0.1 for d in stays):
        return "left_at_entry"
    tr = run.get("trace") or []
    reg = [abs(row[5 + active]) for row in tr if ":" in row[2]]
    if reg and max(reg) > 30.0:
        return "runaway"
    if not any(p == "linear" for _, p in trans):
        late = [row[1] for row in tr if row[0] > 8.0]
        if late and float(np.mean(late)) < 0.7 * e_des:
            return "knocked_down"
        return "regulating"
    return "left_late"


def summarize(run: dict[str, Any]) -> dict[str, Any]:
    """Per-run facts used by the classification."""
    trans = run["transitions"]
    lin = [t for t, p in trans if p == "linear"]
    left = [t for (t, p), (_, p0) in zip(trans[1:], trans[:-1], strict=False) if p0 == "linear"]
    pulses = run["pulses"]
    return {
        "class": classify(run),
        "t_first_linear": lin[0] if lin else None,
        "t_left": left,
        "n_linear_entries": len(lin),
        "phase_at_pulses": [_phase_at(trans, p[0]) for p in pulses],
        "t_last_pulse": pulses[-1][0],
        "big_pulses_in_linear": [
            p for p in pulses if abs(p[3]) >= 2.0 and _phase_at(trans, p[0]) == "linear"
        ],
        "phase_end": run["phase_end"],
        "x_end": run["x_end"],
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("robot", choices=("acrobot", "pendubot"))
    ap.add_argument("--rag", type=Path, required=True)
    ap.add_argument("--controller", required=True)
    ap.add_argument("--perturbations", type=int, default=50)
    ap.add_argument("--rng-seed", type=int, default=0)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=JSON")
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument(
        "--reclassify", action="store_true", help="only re-read --out and count the causes"
    )
    a = ap.parse_args(argv)
    if a.reclassify:
        d = json.loads(a.out.read_text())
        return _report(d["runs"], float(d["score"]), a, d["e_des"], d["active"])
    if a.controller not in rr.IMPCTL or rr.IMPCTL[a.controller][0] != a.robot:
        ap.error(f"controller {a.controller!r} is not an impctl controller for the {a.robot}")
    ov = {k: json.loads(v) for k, v in (s.split("=", 1) for s in a.set)}
    np.random.seed(a.rng_seed)
    mpar = rr._mpar(a.rag, a.robot)
    rec = _Recorder(rr._impctl(a.controller, a.robot, mpar, ov))
    ben = rr.leaderboard_benchmarker(rec, mpar)
    res = ben.check_perturbation_robustness(
        repetitions=a.perturbations,
        n_pert_per_joint=3,
        min_t_dist=1.0,
        sigma_minmax=[0.05, 0.1],
        amplitude_min_max=[0.5, 5.0],
    )
    rec._save()
    runs = rec.runs
    for i, run in enumerate(runs):
        run["success"] = bool(res["successes"][i])
        run["pulses"] = _pulses(res["mu_list"][i], res["sigma_list"][i], res["amplitudes_list"][i])
        run["summary"] = summarize(run)
    pol = rec.ctrl.pol
    e_des = float(pol.robot.energy(np.array([np.pi / 2, 0.0]), np.zeros(2)))
    active = int(pol.robot.active_idx[0])
    score = float(np.mean(res["successes"]))
    a.out.write_text(
        json.dumps({"score": score, "e_des": e_des, "active": active, "runs": runs}, indent=1)
    )
    return _report(runs, score, a, e_des, active)


def _report(
    runs: list[dict[str, Any]], score: float, a: argparse.Namespace, e_des: float, active: int
) -> int:
    counts = Counter(r["summary"]["class"] for r in runs)
    causes = Counter(cause(r, e_des, active) for r in runs)
    print(f"{a.controller} seed {a.rng_seed}: {100 * score:.0f} %  {dict(counts)}")
    print(f"causes: {dict(causes)}")
    for i, r in enumerate(runs):
        s = r["summary"]
        if s["class"] != "ok":
            print(
                f"run {i}: {cause(r, e_des, active)} ({s['class']}) first_linear "
                f"{s['t_first_linear']} left {s['t_left']} last_pulse {s['t_last_pulse']} "
                f"end {s['phase_end']} x {s['x_end']}"
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
