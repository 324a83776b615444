"""Scenario runners for Chapter 8 (Example 8.2.1, Table 8.1, Eqs. (8.50)–(8.56)).

Over 400 lines: one runner per Chapter 8 simulation with their parameter declarations; they
share the example plant and its tracking set-up.

Every runner takes ``(params, scenario)`` and returns a :class:`~impctl.runners.scenario.RunResult`
whose metrics are computed here; the seed's values live only in the scenario files.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from impctl.errors import ScenarioError
from impctl.iot._validate import ComplexArray, FloatArray, as_siso_state_space, tf_to_state_space
from impctl.iot.compare import compare_zoh_de
from impctl.iot.discrete_equivalent import discrete_equivalent, discrete_equivalent_tf
from impctl.iot.reference import make_reference
from impctl.iot.search import search_switching_parameters
from impctl.iot.stabilise import pole_placement_gain
from impctl.iot.switched_input import piecewise_constant_response
from impctl.iot.tracking import IOTSimulation, design_iot, interval_map, simulate_iot
from impctl.iot.zero_shift import de_transfer_function_repeated
from impctl.runners.params import ParamValues
from impctl.runners.scenario import RunResult, Scenario

__all__ = ["run_example_8_2_1", "run_table_8_1", "run_iot"]


def _get(params: Mapping[str, Any], key: str) -> Any:
    if key not in params:
        raise ScenarioError(f"[params] needs key {key!r}; it has: {', '.join(sorted(params))}")
    return params[key]


def _complex_list(pairs: Any) -> ComplexArray:
    """``[[re, im], ...]`` or ``[re, ...]`` → complex array."""
    out = []
    for v in pairs:
        if isinstance(v, (list, tuple)):
            out.append(complex(float(v[0]), float(v[1]) if len(v) > 1 else 0.0))
        else:
            out.append(complex(float(v)))
    return np.asarray(out, dtype=complex)


def _poly(roots: ComplexArray) -> FloatArray:
    return np.asarray(np.real_if_close(np.poly(roots), tol=1e6).real, dtype=float)


def _re(z: ComplexArray) -> list[float]:
    return [round(float(v.real), 12) for v in z]


def _im(z: ComplexArray) -> list[float]:
    return [round(float(v.imag), 12) for v in z]


def _factors(z: ComplexArray) -> tuple[list[float], list[float]]:
    """Real zeros and quadratic factors ``s² + a s + b`` (flattened ``[a, b, ...]``)."""
    real = sorted(float(v.real) for v in z if abs(v.imag) < 1e-9)
    quad: list[float] = []
    for v in sorted((v for v in z if v.imag > 1e-9), key=lambda v: v.real):
        quad += [float(-2.0 * v.real), float(abs(v) ** 2)]
    return real, quad


# --------------------------------------------------------------------------- Example 8.2.1


def run_example_8_2_1(params: Mapping[str, Any], scenario: Scenario) -> RunResult:
    """Example 8.2.1: B̄ of Eq. (8.11), the DE zero of Eq. (8.12) and the state match of Fig. 8.2.

    Params: ``A``, ``B``, ``C`` (Eq. (8.9) as printed), ``num``/``den`` (Eq. (8.8)), ``M``,
    ``delta``, ``p`` (Eq. (8.10)), ``x0``, ``periods``, ``samples_per_segment``.
    """
    a, b, c = as_siso_state_space(_get(params, "A"), _get(params, "B"), _get(params, "C"))
    delta, p, amp = float(params["delta"]), float(params["p"]), float(params["M"])
    de = discrete_equivalent(a, b, c, delta, p)
    de_tf = discrete_equivalent_tf(_get(params, "num"), _get(params, "den"), delta, p)
    # the common factor (s+1) of Eq. (8.8) stays a DE zero at -1 (zero residue); report the other
    moved = [z for z in de_tf.zeros if abs(z + 1.0) > 1e-6]
    pv = ParamValues(params, SCENARIO_PARAMS["run_example_8_2_1"])
    periods = pv.integer("periods")
    sps = pv.integer("samples_per_segment")
    x0 = np.asarray(pv.value("x0") if pv.given("x0") else np.zeros(a.shape[0]), dtype=float)
    breaks = np.sort(
        np.concatenate([np.arange(periods + 1) * delta, np.arange(periods) * delta + p * delta])
    )
    vals = np.tile([amp, 0.0], periods)
    sw = piecewise_constant_response(a, b, x0, breaks, vals, sps)
    dee = piecewise_constant_response(a, de.B_bar, x0, breaks, np.full(vals.size, amp), sps)
    idx = np.searchsorted(sw.t, np.arange(periods + 1) * delta - 1e-12)
    match = float(np.max(np.linalg.norm(sw.x[idx] - dee.x[idx], axis=1)))
    mid = idx[:-1] + sps  # samples at (j-1+p)δ: the states differ in between
    between = float(np.max(np.linalg.norm(sw.x[mid] - dee.x[mid], axis=1)))
    zoh = compare_zoh_de(a, b, c, delta, p)
    metrics: dict[str, Any] = {
        "B_bar": de.B_bar.ravel().tolist(),
        "de_zero": float(moved[0].real) if moved else float("nan"),
        "de_zeros_exact_tf": [[float(z.real), float(z.imag)] for z in de_tf.zeros],
        "de_zeros_printed_realisation": [[float(z.real), float(z.imag)] for z in de.zeros],
        "de_minimum_phase": de_tf.minimum_phase,
        "state_match_max_err": match,
        "state_mismatch_between_samples": between,
        "zoh": zoh.as_dict(),
        "zoh_minimum_phase": zoh.zoh_minimum_phase,
    }

    def plot(png: Path) -> None:
        from matplotlib.figure import Figure

        n = a.shape[0]
        fig = Figure(figsize=(7, 2.0 * (n + 1)))
        axes = fig.subplots(n + 1, 1, sharex=True)
        for i in range(n):
            axes[i].plot(sw.t, sw.x[:, i], "-", label="switched input")
            axes[i].plot(dee.t, dee.x[:, i], "--", label="DE")
            axes[i].set_ylabel(f"$x_{i + 1}$")
        axes[n].step(sw.t, sw.u, where="post", label="u (switched)")
        axes[n].step(dee.t, dee.u, "--", where="post", label="ū (DE)")
        axes[n].set_ylabel("input")
        axes[n].set_xlabel("t [s]")
        for ax in axes:
            for k in range(periods + 1):
                ax.axvline(k * delta, color="0.8", lw=0.5, ls=":")
        axes[0].legend(loc="best", fontsize=8)
        fig.suptitle("Example 8.2.1 (Fig. 8.2): states match at t = jδ")
        fig.tight_layout()
        fig.savefig(png, dpi=110)

    notes = [
        f"(8.9) is a rounded realisation (2.45 ≈ √6); its DE zeros are "
        f"{np.round(de.zeros.real, 4).tolist()}; the exact TF (8.8) gives "
        f"{np.round(de_tf.zeros.real, 4).tolist()}."
    ]
    return RunResult(metrics=metrics, plot=plot, notes=notes)


# --------------------------------------------------------------------------- Table 8.1


def run_table_8_1(params: Mapping[str, Any], scenario: Scenario) -> RunResult:
    """Table 8.1: DE zeros of NMP systems with repeated poles (Sec. 8.3.3), vs ZOH zeros.

    Params: ``rows`` (array of tables with ``zeros`` and ``poles`` as ``[re, im]`` pairs,
    ``delta``, ``p``); ``row3_printed_poles`` (the printed, erroneous poles of row 3).
    """
    rows = _get(params, "rows")
    metrics: dict[str, Any] = {}
    results = []
    for k, row in enumerate(rows, start=1):
        zeros = _complex_list(row["zeros"])
        poles = _complex_list(row["poles"])
        num, den = _poly(zeros), _poly(poles)
        de = discrete_equivalent_tf(num, den, float(row["delta"]), float(row["p"]))
        b_j, _ = de_transfer_function_repeated(num, den, float(row["delta"]), float(row["p"]))
        z_j = np.sort_complex(np.roots(b_j))
        a, b, c = tf_to_state_space(num, den)
        zoh = compare_zoh_de(a, b, c, float(row["delta"]), float(row["p"]))
        metrics[f"row{k}_de_zeros_re"] = _re(de.zeros)
        metrics[f"row{k}_de_zeros_im"] = _im(de.zeros)
        metrics[f"row{k}_de_minimum_phase"] = de.minimum_phase
        metrics[f"row{k}_jordan_formula_max_diff"] = float(
            np.max(np.abs(np.sort_complex(de.zeros) - z_j))
        )
        metrics[f"row{k}_relative_degree"] = de.den.size - num.size
        metrics[f"row{k}_zoh_zeros_abs"] = [float(abs(v)) for v in zoh.zoh_zeros]
        metrics[f"row{k}_zoh_minimum_phase"] = zoh.zoh_minimum_phase
        results.append((zeros, poles, de))
    if "row3_printed_poles" in params and len(rows) >= 3:
        r3 = rows[2]
        num = _poly(_complex_list(r3["zeros"]))
        den = _poly(_complex_list(params["row3_printed_poles"]))
        de_p = discrete_equivalent_tf(num, den, float(r3["delta"]), float(r3["p"]))
        metrics["row3_printed_poles_de_zeros_re"] = _re(de_p.zeros)
        metrics["row3_printed_poles_de_zeros_im"] = _im(de_p.zeros)

    def plot(png: Path) -> None:
        from matplotlib.figure import Figure

        fig = Figure(figsize=(4 * len(results), 3.6))
        axes = fig.subplots(1, len(results))
        for ax, (k, (z, pl, de)) in zip(np.atleast_1d(axes), enumerate(results, start=1)):
            ax.plot(pl.real, pl.imag, "kx", ms=8, label="poles")
            ax.plot(z.real, z.imag, "ro", mfc="none", label="plant zeros")
            ax.plot(de.zeros.real, de.zeros.imag, "bs", mfc="none", label="DE zeros")
            ax.axvline(0.0, color="0.5", lw=0.8)
            ax.set_xscale("symlog", linthresh=1.0)
            ax.set_title(f"row {k}: δ={de.delta:g}, p={de.p:g}")
            ax.set_xlabel("Re")
        np.atleast_1d(axes)[0].set_ylabel("Im")
        np.atleast_1d(axes)[0].legend(fontsize=7)
        fig.suptitle("Table 8.1: zero shift of NMP systems with repeated poles")
        fig.tight_layout()
        fig.savefig(png, dpi=110)

    return RunResult(
        metrics=metrics,
        plot=plot,
        notes=[
            "row 3 uses pole -10 (erratum); the printed +10 is reported as row3_printed_poles_*"
        ],
    )


# --------------------------------------------------------------------------- Sec. 8.5


def _iot_plot(sim: IOTSimulation, title: str) -> Any:
    def plot(png: Path) -> None:
        from matplotlib.figure import Figure

        fig = Figure(figsize=(7, 7.5))
        axes = fig.subplots(3, 1, sharex=True)
        axes[0].plot(sim.t, sim.y, "-", label="y(t)")
        axes[0].plot(sim.t, sim.r, "--", label="r(t)")
        axes[0].plot(sim.t_switch, sim.y_switch, "k.", ms=4, label="y(jδ)")
        axes[0].set_ylabel("output")
        axes[0].legend(fontsize=8)
        for i in range(sim.eta.shape[1]):
            axes[1].plot(sim.t, sim.eta[:, i], label=f"η{i + 1}")
        axes[1].set_ylabel("internal states")
        axes[1].legend(fontsize=8)
        axes[2].plot(sim.t, sim.u, "-", lw=0.9, label="u (plant)")
        axes[2].plot(sim.t, sim.u_bar, "--", lw=0.9, label="ū (MP tracking, 8.32)")
        axes[2].set_ylabel("input")
        axes[2].set_xlabel("t [s]")
        axes[2].legend(fontsize=8)
        for ax in axes:
            for ts in sim.t_switch:
                ax.axvline(ts, color="0.8", lw=0.5, ls="--")
        fig.suptitle(title)
        fig.tight_layout()
        fig.savefig(png, dpi=110)

    return plot


def run_iot(params: Mapping[str, Any], scenario: Scenario) -> RunResult:
    """IOT of Sec. 8.5: DEMP system, switching search and the closed-loop simulation.

    Params: ``num``, ``den`` (plant), ``delta``, ``p``, ``stabilise`` (bool),
    ``stabilising_poles`` (``[re, im]`` pairs, optional), ``tracking_poles``, ``t_final``,
    ``t_transient``, ``reference`` (table, see :func:`~impctl.iot.reference.make_reference`),
    ``search`` (table with ``delta_min``, ``delta_max``, ``delta_n``, ``p_min``, ``p_max``,
    ``p_n``), ``title``.
    """
    a, b, c = tf_to_state_space(_get(params, "num"), _get(params, "den"))
    delta, p = float(_get(params, "delta")), float(_get(params, "p"))
    k = None
    notes: list[str] = []
    pv = ParamValues(params, SCENARIO_PARAMS["run_iot"])
    if pv.flag("stabilise"):
        sp = pv.value("stabilising_poles")
        k = pole_placement_gain(a, b, None if sp is None else _complex_list(sp))
    design = design_iot(a, b, c, delta, p, _complex_list(_get(params, "tracking_poles")), K=k)
    de = design.de
    real, quad = _factors(de.zeros)
    reference = make_reference(dict(_get(params, "reference")))
    sim = simulate_iot(design, reference, float(_get(params, "t_final")))
    t_tr = pv.number("t_transient")
    sel = sim.t_switch >= t_tr - 1e-12
    err = np.abs(sim.switch_error[sel])
    eta_norm = np.linalg.norm(sim.eta, axis=1)
    half = sim.t >= 0.5 * sim.t[-1]
    rho_psi = float(np.max(np.abs(np.linalg.eigvals(interval_map(design)))))
    identity = np.abs(sim.switch_error[1:] - (sim.e_mp - sim.e_avg))
    srch = pv.table("search")
    search = search_switching_parameters(
        a,
        b,
        c,
        deltas=np.linspace(
            srch.number("delta_min"),
            srch.number("delta_max"),
            srch.integer("delta_n"),
        ),
        ps=np.linspace(srch.number("p_min"), srch.number("p_max"), srch.integer("p_n")),
        K=design.K,
    )
    zoh = compare_zoh_de(a - b @ design.K, b, c, delta, p)
    metrics: dict[str, Any] = {
        "de_gain": de.gain,
        "de_zeros": [[float(z.real), float(z.imag)] for z in de.zeros],
        "de_real_zeros": real,
        "de_quadratic_factors": quad,
        "de_minimum_phase": de.minimum_phase,
        "closed_loop_poles": [[float(v.real), float(v.imag)] for v in de.poles],
        "K": design.K.ravel().tolist(),
        "tracking_gain": design.k_bar.ravel().tolist(),
        "relative_degree": design.nf.rho,
        "preview_s": sim.preview,
        "max_tracking_error_after_transient": float(err.max()),
        "final_tracking_error": float(abs(sim.switch_error[-1])),
        "relative_tracking_error_after_transient": float(err.max() / np.max(np.abs(sim.r))),
        "max_deviation_between_samples": float(np.max(np.abs(sim.y - sim.r))),
        "max_internal_state_norm": float(eta_norm.max()),
        "max_state_norm": float(np.max(np.linalg.norm(sim.x, axis=1))),
        "interval_map_spectral_radius": rho_psi,
        "internal_states_bounded": bool(np.all(np.isfinite(sim.x)) and rho_psi < 1.0),
        "eta_norm_second_half_over_first_half": float(
            eta_norm[half].max() / max(eta_norm[~half].max(), 1e-300)
        ),
        "max_abs_input": float(np.max(np.abs(sim.u))),
        "theorem_8_4_1_identity_max_err": float(identity.max()),
        "seed_point_feasible": search.is_feasible(delta, p, a, b, c),
        "search_n_feasible": int(search.feasible.sum()),
        "search_n_regions": len(search.regions),
        "search_regions": [r.__dict__ for r in search.regions],
        "search_recommended": search.recommended().__dict__,
        "zoh": zoh.as_dict(),
        "zoh_minimum_phase": zoh.zoh_minimum_phase,
    }
    notes.append("Theorem 8.4.1(b) holds as e_o = ē_o − ē_ya with ē_ya = ȳ − ȳ_a of Lemma 8.4.1")
    title = str(pv.text("title") if pv.given("title") else scenario.title)
    return RunResult(metrics=metrics, plot=_iot_plot(sim, title), notes=notes + search.notes)


# ------------------------------------------------------------------ declared [params]
#: Longest polynomial (degree + 1) accepted by the Chapter 8 runners.
MAX_POLY_LENGTH = 13


def _declared() -> dict[str, tuple[Any, ...]]:
    from impctl.runners.params import Param, duration_param

    pos: dict[str, Any] = {"lo": 0.0, "lo_open": True}
    poly: dict[str, Any] = {"length": (1, MAX_POLY_LENGTH), "lo": -1e6, "hi": 1e6, "required": True}
    cplx: dict[str, Any] = {"length": (1, MAX_POLY_LENGTH - 1), "lo": -1e4, "hi": 1e4}
    delta = Param(
        "delta", "float", unit="s", **pos, hi=100.0, required=True, doc="switching period δ"
    )
    p = Param("p", "float", **pos, hi=1.0, hi_open=True, required=True, doc="duty fraction p")
    return {
        "run_example_8_2_1": (
            Param(
                "A",
                "matrix",
                length=(1, MAX_POLY_LENGTH - 1),
                lo=-1e6,
                hi=1e6,
                required=True,
                doc="state matrix (Eq. 8.9)",
            ),
            Param(
                "B",
                "floats",
                length=(1, MAX_POLY_LENGTH - 1),
                lo=-1e6,
                hi=1e6,
                required=True,
                doc="input vector (Eq. 8.9)",
            ),
            Param(
                "C",
                "floats",
                length=(1, MAX_POLY_LENGTH - 1),
                lo=-1e6,
                hi=1e6,
                required=True,
                doc="output vector (Eq. 8.9)",
            ),
            Param("num", "floats", **poly, doc="numerator of G(s), highest power first"),
            Param("den", "floats", **poly, doc="denominator of G(s), highest power first"),
            Param("M", "float", **pos, hi=1e6, required=True, doc="input amplitude (Eq. 8.10)"),
            delta,
            p,
            Param(
                "x0",
                "floats",
                length=(1, MAX_POLY_LENGTH - 1),
                lo=-1e6,
                hi=1e6,
                doc="initial state (default rest)",
            ),
            Param("periods", "int", lo=1, hi=10_000, default=10, doc="periods simulated"),
            Param(
                "samples_per_segment",
                "int",
                lo=2,
                hi=10_000,
                default=20,
                doc="samples per constant-input segment",
            ),
        ),
        "run_table_8_1": (
            Param(
                "rows",
                "tables",
                length=(1, 20),
                required=True,
                doc="the rows of Table 8.1",
                fields=(
                    Param("zeros", "complex", **cplx, required=True, doc="[re, im] pairs"),
                    Param("poles", "complex", **cplx, required=True, doc="[re, im] pairs"),
                    delta,
                    p,
                ),
            ),
            Param(
                "row3_printed_poles",
                "complex",
                **cplx,
                doc="the printed (erroneous) poles of row 3",
            ),
        ),
        "run_iot": (
            Param("num", "floats", **poly, doc="plant numerator, highest power first"),
            Param("den", "floats", **poly, doc="plant denominator, highest power first"),
            delta,
            p,
            Param("stabilise", "bool", default=False, doc="pre-stabilise (Remark 8.4.2)"),
            Param("stabilising_poles", "complex", **cplx, doc="poles of the pre-stabiliser"),
            Param(
                "tracking_poles",
                "complex",
                **cplx,
                required=True,
                doc="poles of A_c - B_c K (Eq. 8.32)",
            ),
            duration_param("t_final", doc="simulated time", required=True),
            Param(
                "t_transient",
                "float",
                unit="s",
                lo=0.0,
                hi=1000.0,
                default=0.0,
                doc="time excluded from the tracking-error metrics",
            ),
            Param(
                "reference",
                "table",
                required=True,
                doc="reference r(t) (Eqs. 8.51, 8.55)",
                fields=(
                    Param("kind", "str", choices=("saturated_exp", "arctan"), required=True),
                    Param("t_sat", "float", unit="s", **pos, hi=1000.0, default=3.0),
                    Param("amplitude", "float", lo=-1e6, hi=1e6, default=5.0),
                ),
            ),
            Param(
                "search",
                "table",
                doc="grid of the (δ, p) search (Sec. 8.3)",
                fields=(
                    Param("delta_min", "float", unit="s", **pos, hi=100.0, default=0.05),
                    Param("delta_max", "float", unit="s", **pos, hi=100.0, default=2.0),
                    Param("delta_n", "int", lo=1, hi=500, default=40),
                    Param("p_min", "float", **pos, hi=1.0, hi_open=True, default=0.05),
                    Param("p_max", "float", **pos, hi=1.0, hi_open=True, default=0.95),
                    Param("p_n", "int", lo=1, hi=500, default=19),
                ),
            ),
            Param("title", "str", doc="figure title"),
        ),
    }


#: Declared ``[params]`` of the runners of this module (see :mod:`impctl.runners.params`).
SCENARIO_PARAMS = _declared()
