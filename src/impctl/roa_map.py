"""Region-of-attraction maps with and without the impulsive supervisor (beyond the seed).

* :func:`velocity_plane` — the picture of Figs. 4.1/4.4: at a fixed configuration q, the curves
  V = V(q, q̇⁻) and V̇ = 0 in the plane of the two velocities, and the impulse line (4.13)
  through q̇⁻ with the chosen q̇⁺.
* :func:`roa_slice` — a 2-D grid of initial states (two state components varied, the others
  fixed): does each converge, with and without the supervisor?
* :func:`roa_volume` — Monte-Carlo estimate of the fraction of a stated box of initial states
  that is stabilised, with Wilson 95 % confidence intervals, and the enlargement factor
  (supervised fraction / baseline fraction).

Runs are parallel: local processes (:class:`concurrent.futures.ProcessPoolExecutor`) by
default; with ``scheduler="tcp://host:port"`` the same batches go through
``dask.distributed.Client(scheduler).map``. Progress goes to stderr (or to ``progress``).

A case is a plain, picklable ``spec`` dict: ``robot``, the stabiliser's ``params`` (as in a
scenario's ``[params]``: ``stabilizer``, ``q_eq``, ``poles``, ``gains``, ``constraints``),
``t_end``, ``divergence_level``, ``stabilized_V_tol`` (a run is stabilised once V ≤ this;
it is then stopped early), optionally ``search`` (:class:`~impctl.control.roa.SearchOptions`)
and ``max_step`` (the integrator's largest step, 0.01 s by default as in
:func:`~impctl.simulate.simulate`).
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from impctl.errors import ImpctlError

__all__ = [
    "VelocityPlane",
    "velocity_plane",
    "plot_velocity_plane",
    "plot_run",
    "RoaSlice",
    "roa_slice",
    "RoaVolume",
    "roa_volume",
    "wilson_interval",
    "enlargement_interval_delta",
    "enlargement_interval_bootstrap",
    "evaluate_states",
    "spec_from_scenario",
    "MapSetup",
    "MAP_SETUPS",
    "map_setup",
    "plot_roa_map",
    "sublevel_check",
]

FloatArray = NDArray[np.float64]


class RoaMapError(ImpctlError, ValueError):
    """Bad arguments to a ROA map (box, grid size, scheduler address)."""


# ----------------------------------------------------------------------------- Fig. 4.4
@dataclass
class VelocityPlane:
    """Grids of V and V̇ over the velocity plane at a fixed q (Fig. 4.4).

    Attributes:
        q: The configuration.
        v1, v2: Grid axes (velocities of coordinates 0 and 1 of the robot) [rad/s].
        V, Vdot: Values on the grid, shape (len(v2), len(v1)).
        v_minus: Pre-impulse velocity (point A).
        v_plus: Post-impulse velocity (point B) or None.
        line: Points of the impulse line, shape (k, 2).
        names: Names of the two velocity coordinates.
        V0: V at point A.
    """

    q: FloatArray
    v1: FloatArray
    v2: FloatArray
    V: FloatArray
    Vdot: FloatArray
    v_minus: FloatArray
    v_plus: FloatArray | None
    line: FloatArray
    names: list[str]
    V0: float = 0.0


def velocity_plane(
    robot: Any,
    stabilizer: Any,
    q: FloatArray,
    v_minus: FloatArray,
    *,
    v_plus: FloatArray | None = None,
    span: float | None = None,
    n: int = 161,
) -> VelocityPlane:
    """V and V̇ on the velocity plane of a 2-dof robot at configuration q (Figs. 4.1, 4.4).

    Raises:
        RoaMapError: The robot does not have exactly two velocities.
    """
    from impctl.impulse import impulse_line, partition

    if robot.nv != 2:
        raise RoaMapError(f"velocity_plane needs a 2-dof robot; {robot.name} has nv={robot.nv}")
    q = np.asarray(q, float)
    vm = np.asarray(v_minus, float)
    pts = [vm] + ([np.asarray(v_plus, float)] if v_plus is not None else [])
    if span is None:
        span = 1.5 * max(2.0, max(float(np.abs(p).max()) for p in pts))
    v1 = np.linspace(-span, span, n)
    v2 = np.linspace(-span, span, n)
    V = np.empty((n, n))
    Vd = np.empty((n, n))
    for i, b in enumerate(v2):
        for j, a in enumerate(v1):
            vv = np.array([a, b])
            V[i, j] = stabilizer.V(q, vv)
            Vd[i, j] = stabilizer.Vdot(q, vv)
    _, D = impulse_line(partition(robot.mass_matrix(q), robot.passive_idx, robot.active_idx), vm)
    s = np.linspace(-4 * span, 4 * span, 401)
    line = vm[None, :] + s[:, None] * D[:, 0][None, :]
    V0 = float(stabilizer.V(q, vm))
    return VelocityPlane(q, v1, v2, V, Vd, vm, v_plus, line, list(robot.coordinate_names), V0)


def plot_velocity_plane(vp: VelocityPlane, path: Path) -> None:
    """Draw Fig. 4.4: V = V0 (solid), V̇ = 0 (dashed), impulse line, A → B."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6, 5))
    ax = fig.subplots()
    V0 = vp.V0
    ax.contour(vp.v1, vp.v2, vp.V, levels=[V0], colors="C0")
    ax.contour(vp.v1, vp.v2, vp.Vdot, levels=[0.0], colors="C3", linestyles="--")
    ax.contourf(
        vp.v1, vp.v2, ((vp.V < V0) & (vp.Vdot < 0)).astype(float), levels=[0.5, 1.5],
        colors=["C2"], alpha=0.25,
    )
    ax.plot(vp.line[:, 0], vp.line[:, 1], "k-", lw=1, label="impulse line (4.13)")
    ax.plot(*vp.v_minus, "ko")
    ax.annotate("A", vp.v_minus, xytext=(5, 5), textcoords="offset points")  # type: ignore[arg-type]
    if vp.v_plus is not None:
        ax.plot(*vp.v_plus, "ks")
        ax.annotate("B", vp.v_plus, xytext=(5, 5), textcoords="offset points")  # type: ignore[arg-type]
    ax.set_xlim(vp.v1[0], vp.v1[-1])
    ax.set_ylim(vp.v2[0], vp.v2[-1])
    ax.set_xlabel(f"d{vp.names[0]}/dt [rad/s]")
    ax.set_ylabel(f"d{vp.names[1]}/dt [rad/s]")
    ax.set_title("V = V0 (solid), dV/dt = 0 (dashed), V<V0 & dV/dt<0 (shaded)")
    ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def plot_run(
    path: Path, robot: Any, st: Any, traj: Any, base: Any, *, title: str = "", constraints=()
) -> None:
    """Figs. 4.3, 4.5–4.7, 4.9–4.12, 4.14–4.15, 4.17–4.18: q, q̇, V, V̇, τ and impulses."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8, 11))
    axs = fig.subplots(5, 1, sharex=True)
    if traj is not None:
        t = traj.t
        for k, name in enumerate(robot.coordinate_names):
            axs[0].plot(t, traj.q[:, k], label=name)
            axs[1].plot(t, traj.v[:, k], label=name)
        Vs = np.array([st.V(q, v) for q, v in zip(traj.q, traj.v)])
        Vds = np.array([st.Vdot(q, v) for q, v in zip(traj.q, traj.v)])
        axs[2].semilogy(t, np.maximum(Vs, 1e-16), label="V (supervised)")
        axs[3].plot(t, Vds, label="dV/dt (supervised)")
        axs[4].plot(t, traj.tau[:, 0], label="continuous τ")
        for e in traj.events:
            for ax in axs:
                ax.axvline(e.t, color="k", lw=0.6, alpha=0.4)
    if base is not None:
        Vb = np.array([st.V(q, v) for q, v in zip(base.q, base.v)])
        axs[2].semilogy(base.t, np.maximum(Vb, 1e-16), "--", label="V (baseline)")
    for ax, lab in zip(axs, ["q [rad, m]", "dq/dt", "V", "dV/dt", "τ [N·m, N]"]):
        ax.set_ylabel(lab)
        ax.legend(fontsize=7, loc="upper right")
        ax.grid(alpha=0.3)
    axs[-1].set_xlabel("t [s] (vertical lines: impulses)")
    axs[0].set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)


# ----------------------------------------------------------------------------- workers
_CACHE: dict[str, Any] = {}


def _case(spec: dict[str, Any]):
    """Robot, stabiliser and constraints of a spec, cached per process."""
    import json

    key = json.dumps(spec, sort_keys=True, default=str)
    if key not in _CACHE:
        from impctl.control.roa_scenarios import build_constraints, build_stabilizer
        from impctl.robot import load_robot

        robot = load_robot(spec["robot"])
        _CACHE[key] = (
            robot,
            build_stabilizer(robot, spec["params"]),
            build_constraints(robot, spec["params"]),
        )
    return _CACHE[key]


class _StopWhenConverged:
    """Delegate to the supervisor; terminate once V ≤ tol (the run is then counted stabilised).

    V ≤ ``stabilized_V_tol`` is the same test :func:`evaluate_states` applies at ``t_end``; the
    small sublevel set lies inside the linear stabiliser's region of attraction (V̇ < 0 there),
    so stopping early does not change the verdict and saves most of the integration time.
    """

    def __init__(self, sup: Any, st: Any, tol: float) -> None:
        self.sup, self.st, self.tol = sup, st, float(tol)

    @property
    def phase(self) -> str:
        return str(self.sup.phase)

    def torque(self, t: float, q: FloatArray, v: FloatArray) -> FloatArray:
        return self.sup.torque(t, q, v)

    def guards(self) -> list[Any]:
        from impctl.hybrid import Guard

        st, tol = self.st, self.tol
        return [*self.sup.guards(), Guard("converged", lambda t, q, v: st.V(q, v) - tol, -1)]

    def on_guard(self, name: str, t: float, q: FloatArray, v: FloatArray) -> list[Any]:
        from impctl.hybrid import Terminate

        if name == "converged":
            return [Terminate("converged")]
        return list(self.sup.on_guard(name, t, q, v))

    def on_reset_done(self, t: float, q: FloatArray, v: FloatArray) -> None:
        if hasattr(self.sup, "on_reset_done"):
            self.sup.on_reset_done(t, q, v)


def evaluate_states(
    spec: dict[str, Any], states: Sequence[Sequence[float]]
) -> list[tuple[bool, bool]]:
    """For each initial state (q, q̇ concatenated): (baseline stabilised, supervised stabilised).

    Picklable top-level function: the unit of work of the process pool and of Dask.
    """
    from impctl.control.roa import RoaSupervisor, SearchOptions
    from impctl.errors import SimulationError
    from impctl.simulate import simulate

    robot, st, cons = _case(spec)
    n = robot.nv
    t_end = float(spec.get("t_end", 10.0))
    tol = float(spec.get("stabilized_V_tol", 1e-6))
    max_step = float(spec.get("max_step", 0.01))
    out = []
    for x_in in states:
        x = np.asarray(x_in, float)
        res = []
        for imp in (False, True):
            sup = RoaSupervisor(
                robot, st, constraints=cons, impulses=imp,
                options=SearchOptions(**spec.get("search", {})),
                divergence_level=float(spec.get("divergence_level", 1e4)),
            )
            ctrl = _StopWhenConverged(sup, st, tol)
            try:
                tr = simulate(robot, ctrl, x[:n], x[n:], t_end, rtol=1e-8, atol=1e-8,
                              max_step=max_step)
            except SimulationError:
                res.append(False)
                continue
            done = tr.status == "finished" or (
                tr.status == "terminated" and bool(tr.log) and tr.log[-1].label == "converged")
            ok = done and st.V(*tr.final_state) <= tol
            if ok and cons:
                ok = max(c.h(q, v) for c in cons for q, v in zip(tr.q, tr.v)) <= 1e-6
            res.append(bool(ok))
        out.append((res[0], res[1]))
    return out


def _stderr_progress(done: int, total: int) -> None:
    sys.stderr.write(f"\rROA map: {done}/{total} states")
    if done == total:
        sys.stderr.write("\n")
    sys.stderr.flush()


def _run_batches(
    spec: dict[str, Any],
    states: FloatArray,
    *,
    workers: int | None,
    scheduler: str | None,
    batch: int,
    progress: Callable[[int, int], None] | None,
) -> list[tuple[bool, bool]]:
    """Evaluate states in batches, locally or on Dask; results in input order."""
    prog = progress or _stderr_progress
    chunks = [states[i : i + batch].tolist() for i in range(0, len(states), batch)]
    results: list[list[tuple[bool, bool]] | None] = [None] * len(chunks)
    total = len(states)
    done = 0
    if scheduler is not None:
        if not str(scheduler).startswith(("tcp://", "inproc://", "tls://")):
            raise RoaMapError(
                f"scheduler must be an address like tcp://host:port, got {scheduler!r}"
            )
        from impctl._parallel import dask_client

        with dask_client(scheduler) as client:
            from dask.distributed import as_completed

            futs = client.map(evaluate_states, [spec] * len(chunks), chunks, pure=False)
            index = {f.key: i for i, f in enumerate(futs)}
            for fut in as_completed(futs):
                i = index[fut.key]
                results[i] = fut.result()
                done += len(chunks[i])
                prog(done, total)
    elif workers == 0:
        for i, ch in enumerate(chunks):
            results[i] = evaluate_states(spec, ch)
            done += len(ch)
            prog(done, total)
    else:
        from concurrent.futures import as_completed as cf_completed

        from impctl._parallel import machine_cores, process_pool, resolve_workers

        n_proc = resolve_workers(workers, default=machine_cores())[0]  # at most the cores
        with process_pool(n_proc) as pool:
            futs = {pool.submit(evaluate_states, spec, ch): i for i, ch in enumerate(chunks)}
            for fut in cf_completed(futs):
                i = futs[fut]
                results[i] = fut.result()
                done += len(chunks[i])
                prog(done, total)
    return [r for ch in results for r in (ch or [])]


# ----------------------------------------------------------------------------- slice, volume
@dataclass
class RoaSlice:
    """A 2-D slice of the ROA: grid axes, base state, and boolean maps (rows: axis b).

    Attributes:
        axes: Indices (into x = (q, q̇)) of the two varied components.
        a, b: Grid values of the two components.
        x_base: The fixed state.
        baseline, supervised: Stabilised maps, shape (len(b), len(a)).
        elapsed_s: Wall time.
    """

    axes: tuple[int, int]
    a: FloatArray
    b: FloatArray
    x_base: FloatArray
    baseline: NDArray[np.bool_]
    supervised: NDArray[np.bool_]
    elapsed_s: float

    def plot(self, path: Path, labels: Sequence[str] = ("x_a", "x_b")) -> None:
        """Draw both maps side by side."""
        from matplotlib.figure import Figure

        fig = Figure(figsize=(10, 4.5))
        axs = fig.subplots(1, 2, sharey=True)
        for ax, m, ttl in zip(axs, (self.baseline, self.supervised), ("baseline", "supervised")):
            ax.pcolormesh(self.a, self.b, m.astype(float), shading="nearest", vmin=0, vmax=1)
            ax.set_title(f"{ttl}: {m.mean():.1%} stabilised")
            ax.set_xlabel(labels[0])
        axs[0].set_ylabel(labels[1])
        fig.tight_layout()
        fig.savefig(path, dpi=100)


def roa_slice(
    spec: dict[str, Any],
    x_base: ArrayLike,
    axes: tuple[int, int],
    a_range: tuple[float, float],
    b_range: tuple[float, float],
    n: tuple[int, int] = (21, 21),
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    batch: int = 8,
    progress: Callable[[int, int], None] | None = None,
) -> RoaSlice:
    """Stabilised or not on a grid over two components of x = (q, q̇), others at ``x_base``.

    Raises:
        RoaMapError: Bad axes or grid size.
    """
    xb = np.asarray(x_base, float)
    if len(set(axes)) != 2 or not all(0 <= i < xb.size for i in axes):
        raise RoaMapError(f"axes must be two distinct indices in 0..{xb.size - 1}, got {axes}")
    if min(n) < 1:
        raise RoaMapError(f"grid size must be ≥ 1, got {n}")
    t0 = time.perf_counter()
    a = np.linspace(*a_range, n[0])
    b = np.linspace(*b_range, n[1])
    states = np.repeat(xb[None, :], n[0] * n[1], axis=0)
    B, A = np.meshgrid(b, a, indexing="ij")
    states[:, axes[0]] = A.ravel()
    states[:, axes[1]] = B.ravel()
    res = _run_batches(
        spec, states, workers=workers, scheduler=scheduler, batch=batch, progress=progress
    )
    base = np.array([r[0] for r in res]).reshape(n[1], n[0])
    sup = np.array([r[1] for r in res]).reshape(n[1], n[0])
    return RoaSlice(tuple(axes), a, b, xb, base, sup, time.perf_counter() - t0)  # type: ignore[arg-type]


def wilson_interval(k: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion k/n (95 % by default)."""
    if n <= 0:
        raise RoaMapError("a confidence interval needs n > 0 samples")
    p = k / n
    den = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return max(0.0, centre - half), min(1.0, centre + half)


def enlargement_interval_delta(
    k_base: int, k_sup: int, k_both: int, n: int, z: float = 1.959963984540054
) -> tuple[float, float]:
    """95 % interval of the enlargement R = p_s / p_b by the delta method on log R (paired).

    Baseline and supervised outcomes are measured on the *same* samples, so the two
    proportions are correlated: Var(log R̂) ≈ (1 − p_s)/(n p_s) + (1 − p_b)/(n p_b)
    − 2 (p_sb − p_s p_b)/(n p_s p_b), with p_sb the fraction stabilised by both.

    Returns:
        (lo, hi); (nan, nan) when a count is zero (the ratio or its log is undefined).
    """
    if n <= 0:
        raise RoaMapError("a confidence interval needs n > 0 samples")
    if k_base == 0 or k_sup == 0:
        return math.nan, math.nan
    pb, ps, pbs = k_base / n, k_sup / n, k_both / n
    var = (1 - ps) / (n * ps) + (1 - pb) / (n * pb) - 2 * (pbs - ps * pb) / (n * ps * pb)
    se = math.sqrt(max(var, 0.0))
    r = ps / pb
    return r * math.exp(-z * se), r * math.exp(z * se)


def enlargement_interval_bootstrap(
    outcomes: NDArray[np.bool_], n_boot: int = 4000, seed: int = 0, level: float = 0.95
) -> tuple[float, float]:
    """Paired percentile-bootstrap interval of R = p_s / p_b (rows resampled together).

    Args:
        outcomes: Shape (n, 2): (baseline stabilised, supervised stabilised) per sample.
        n_boot: Bootstrap replicates.
        seed: Seed of :func:`numpy.random.default_rng`.
        level: Coverage.

    Returns:
        (lo, hi); replicates with no baseline success count as R = ∞.
    """
    o = np.asarray(outcomes, bool)
    if o.ndim != 2 or o.shape[1] != 2 or o.shape[0] == 0:
        raise RoaMapError(f"outcomes must have shape (n > 0, 2), got {o.shape}")
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, o.shape[0], (n_boot, o.shape[0]))
    kb = o[idx, 0].sum(axis=1).astype(float)
    ks = o[idx, 1].sum(axis=1).astype(float)
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.where(kb > 0, ks / np.where(kb > 0, kb, 1.0), np.inf)
    a = (1 - level) / 2
    return (float(np.quantile(r, a, method="inverted_cdf")),
            float(np.quantile(r, 1 - a, method="inverted_cdf")))


@dataclass
class RoaVolume:
    """Monte-Carlo ROA volume over a box of initial states.

    Attributes:
        box_lo, box_hi: The box (x = (q, q̇)).
        n: Samples.
        baseline_fraction, supervised_fraction: Stabilised fractions.
        baseline_ci, supervised_ci: Wilson 95 % intervals.
        box_volume: Volume of the box.
        enlargement: supervised / baseline fraction (inf if the baseline has none).
        enlargement_ci: Conservative interval (lower/upper of the two Wilson intervals).
        elapsed_s: Wall time.
        both_fraction: Fraction stabilised by both.
        enlargement_ci_delta: Paired delta-method 95 % interval
            (:func:`enlargement_interval_delta`).
        enlargement_ci_bootstrap: Paired bootstrap 95 % interval.
        outcomes: Shape (n, 2) booleans (baseline, supervised) per sample.
        states: Shape (n, 2 n_v) sampled initial states.
    """

    box_lo: FloatArray
    box_hi: FloatArray
    n: int
    baseline_fraction: float
    supervised_fraction: float
    baseline_ci: tuple[float, float]
    supervised_ci: tuple[float, float]
    box_volume: float
    enlargement: float
    enlargement_ci: tuple[float, float]
    elapsed_s: float
    both_fraction: float = math.nan
    enlargement_ci_delta: tuple[float, float] = (math.nan, math.nan)
    enlargement_ci_bootstrap: tuple[float, float] = (math.nan, math.nan)
    outcomes: NDArray[np.bool_] | None = None
    states: FloatArray | None = None

    def as_dict(self) -> dict[str, Any]:
        """JSON-able summary."""
        return {
            "box_lo": self.box_lo.tolist(),
            "box_hi": self.box_hi.tolist(),
            "n": self.n,
            "baseline_fraction": self.baseline_fraction,
            "supervised_fraction": self.supervised_fraction,
            "baseline_ci95": list(self.baseline_ci),
            "supervised_ci95": list(self.supervised_ci),
            "baseline_volume": self.baseline_fraction * self.box_volume,
            "supervised_volume": self.supervised_fraction * self.box_volume,
            "enlargement": self.enlargement,
            "enlargement_ci95": list(self.enlargement_ci),
            "enlargement_ci95_delta": list(self.enlargement_ci_delta),
            "enlargement_ci95_bootstrap": list(self.enlargement_ci_bootstrap),
            "both_fraction": self.both_fraction,
            "elapsed_s": self.elapsed_s,
        }


def roa_volume(
    spec: dict[str, Any],
    box_lo: ArrayLike,
    box_hi: ArrayLike,
    n: int = 200,
    *,
    seed: int = 0,
    workers: int | None = None,
    scheduler: str | None = None,
    batch: int = 8,
    progress: Callable[[int, int], None] | None = None,
) -> RoaVolume:
    """Fraction of a box of initial states stabilised with and without the supervisor.

    Raises:
        RoaMapError: Empty box or n < 1.
    """
    lo = np.asarray(box_lo, float)
    hi = np.asarray(box_hi, float)
    if lo.shape != hi.shape or np.any(hi < lo) or n < 1:
        raise RoaMapError("box_hi must be ≥ box_lo componentwise (same length) and n ≥ 1")
    t0 = time.perf_counter()
    rng = np.random.default_rng(seed)
    states = rng.uniform(lo, hi, (n, lo.size))
    res = _run_batches(
        spec, states, workers=workers, scheduler=scheduler, batch=batch, progress=progress
    )
    out = np.array(res, bool).reshape(n, 2)
    kb = int(out[:, 0].sum())
    ks = int(out[:, 1].sum())
    k11 = int((out[:, 0] & out[:, 1]).sum())
    cb, cs = wilson_interval(kb, n), wilson_interval(ks, n)
    enl = ks / kb if kb else math.inf
    enl_ci = (cs[0] / cb[1] if cb[1] > 0 else math.inf, cs[1] / cb[0] if cb[0] > 0 else math.inf)
    vol = float(np.prod(np.where(hi > lo, hi - lo, 1.0)))
    return RoaVolume(
        lo, hi, n, kb / n, ks / n, cb, cs, vol, enl, enl_ci, time.perf_counter() - t0,
        both_fraction=k11 / n,
        enlargement_ci_delta=enlargement_interval_delta(kb, ks, k11, n),
        enlargement_ci_bootstrap=enlargement_interval_bootstrap(out, seed=seed),
        outcomes=out, states=states,
    )


# ----------------------------------------------------------------------------- set-ups
def spec_from_scenario(name_or_path: str, **overrides: Any) -> dict[str, Any]:
    """The picklable case ``spec`` of a Chapter 4 scenario (``roa_*``): robot, params, t_end.

    Raises:
        RoaMapError: The scenario's runner is not :func:`~impctl.control.roa_scenarios.run_roa`.
    """
    from impctl.scenario import load_scenario

    sc = load_scenario(name_or_path)
    if not str(sc.runner).endswith(":run_roa"):
        raise RoaMapError(
            f"scenario {sc.name!r} is not a region-of-attraction case (runner {sc.runner}); "
            "use a roa_* scenario"
        )
    p = dict(sc.params)
    if "q_eq" not in p:  # Sec. 4.5 stabilisers: the equilibrium is the seed's origin
        p["q_eq"] = (seed_origin(str(p.get("robot", sc.robot))) + 0.0).tolist()
    spec: dict[str, Any] = {
        "robot": str(p.get("robot", sc.robot)),
        "params": p,
        "t_end": float(p.get("t_end", 20.0)),
        "divergence_level": float(p.get("divergence_level", 1e4)),
        "stabilized_V_tol": float(p.get("stabilized_V_tol", 1e-6)),
        "scenario": sc.name,
    }
    if "search" in p:
        spec["search"] = dict(p["search"])
    spec.update(overrides)
    return spec


def seed_origin(robot_name: str) -> FloatArray:
    """The configuration whose seed coordinates are zero, q = T⁻¹(−c) (q_seed = T q + c).

    The controlled-Lagrangian (Eqs. 4.37–4.40) and IDA-PBC (Eqs. 4.46–4.51) stabilisers are
    written in the seed's coordinates about their origin; this is their equilibrium (q_eq).
    """
    from impctl.robot import load_robot

    robot = load_robot(robot_name)
    return np.asarray(np.linalg.solve(robot.seed_T, -np.asarray(robot.seed_c, float)), float)


@dataclass(frozen=True)
class MapSetup:
    """The stated box and slice of a ROA map (offsets from the equilibrium (q_eq, 0)).

    Attributes:
        scenario: The ``roa_*`` scenario giving robot, stabiliser and Ω.
        half_width: Half-widths of the Monte-Carlo box in x = (q, q̇) about (q_eq, 0).
        slice_axes: The two varied components of the slice (2, 3: the velocity plane of Fig. 4.4).
        slice_half_width: Half-widths of the slice's two ranges about the base state.
        slice_base: "initial" (the scenario's (q0, v0)) or "equilibrium".
        labels: Axis labels of the slice.
    """

    scenario: str
    half_width: tuple[float, ...]
    slice_axes: tuple[int, int] = (2, 3)
    slice_half_width: tuple[float, float] = (3.0, 3.0)
    slice_base: str = "initial"
    labels: tuple[str, str] = ("dθ1/dt [rad/s]", "dθ2/dt [rad/s]")

    def box(self, spec: Mapping[str, Any]) -> tuple[FloatArray, FloatArray]:
        """(lo, hi) of the Monte-Carlo box."""
        q_eq = np.asarray(spec["params"]["q_eq"], float)
        c = np.concatenate([q_eq, np.zeros(q_eq.size)])
        hw = np.asarray(self.half_width, float)
        return c - hw, c + hw

    def base(self, spec: Mapping[str, Any]) -> FloatArray:
        """The fixed state of the slice."""
        p = spec["params"]
        if self.slice_base == "equilibrium":
            return np.concatenate([np.asarray(p["q_eq"], float), np.zeros(len(p["q_eq"]))])
        return np.concatenate([np.asarray(p["q0"], float), np.asarray(p["v0"], float)])

    def ranges(self, spec: Mapping[str, Any]) -> tuple[tuple[float, float], tuple[float, float]]:
        """The slice's two ranges."""
        xb = self.base(spec)
        i, j = self.slice_axes
        a, b = self.slice_half_width
        return (xb[i] - a, xb[i] + a), (xb[j] - b, xb[j] + b)


#: impctl's stated boxes (the seed states none): ±0.2 rad in each angle and ±1 rad/s (Pendubot)
#: or ±0.25 rad and ±1.5 rad/s (Acrobot) about the upright equilibrium; slices in the velocity
#: plane at the scenario's initial configuration, like Fig. 4.4.
MAP_SETUPS: dict[str, MapSetup] = {
    "roa_pendubot_1": MapSetup("roa_pendubot_1", (0.2, 0.2, 1.0, 1.0),
                               slice_half_width=(2.0, 2.0)),
    "roa_acrobot_1": MapSetup("roa_acrobot_1", (0.25, 0.25, 1.5, 1.5),
                              slice_half_width=(3.0, 3.0)),
}


def map_setup(name: str, spec: Mapping[str, Any]) -> MapSetup:
    """The stated set-up of ``name``, or a default: ±0.2 in each q, ±1 in each q̇."""
    if name in MAP_SETUPS:
        return MAP_SETUPS[name]
    nv = len(spec["params"]["q_eq"])
    return MapSetup(name, (0.2,) * nv + (1.0,) * nv, slice_axes=(nv, nv + 1) if nv >= 2 else (0, 1),
                    slice_half_width=(2.0, 2.0), labels=("x_a", "x_b"))


def plot_roa_map(
    path: Path,
    sl: RoaSlice | None,
    vol: RoaVolume | None,
    *,
    spec: Mapping[str, Any] | None = None,
    labels: Sequence[str] = ("x_a", "x_b"),
    title: str = "",
) -> None:
    """Slice maps and Monte-Carlo fractions with their 95 % intervals.

    The slice panels show baseline and supervised outcomes; on a velocity-plane slice the
    curve V̇ = 0 is overlaid (dashed), as in Fig. 4.4.
    """
    from matplotlib.figure import Figure

    n_pan = (2 if sl is not None else 0) + (1 if vol is not None else 0)
    if n_pan == 0:
        raise RoaMapError("nothing to plot: give a slice and/or a volume")
    fig = Figure(figsize=(4.6 * n_pan, 4.3))
    axs = fig.subplots(1, n_pan, squeeze=False)
    ax_list = list(axs[0])
    if sl is not None:
        vd = None
        nq = sl.x_base.size // 2
        if spec is not None and all(i >= nq for i in sl.axes):
            _, st, _ = _case(dict(spec))
            vd = np.empty((sl.b.size, sl.a.size))
            for i, bv in enumerate(sl.b):
                for j, av in enumerate(sl.a):
                    x = sl.x_base.copy()
                    x[sl.axes[0]], x[sl.axes[1]] = av, bv
                    vd[i, j] = st.Vdot(x[:nq], x[nq:])
        for ax, m, ttl in zip(ax_list[:2], (sl.baseline, sl.supervised),
                              ("stabiliser alone", "with impulsive supervisor")):
            ax.pcolormesh(sl.a, sl.b, m.astype(float), shading="nearest", vmin=0, vmax=1,
                          cmap="RdYlGn")
            if vd is not None:
                ax.contour(sl.a, sl.b, vd, levels=[0.0], colors="k", linestyles="--",
                           linewidths=0.8)
            ax.plot(sl.x_base[sl.axes[0]], sl.x_base[sl.axes[1]], "k*", ms=9)
            ax.set_title(f"{ttl}: {m.mean():.1%} of grid", fontsize=9)
            ax.set_xlabel(labels[0])
            ax.set_ylabel(labels[1])
    if vol is not None:
        ax = ax_list[-1]
        fr = [vol.baseline_fraction, vol.supervised_fraction]
        ci = [vol.baseline_ci, vol.supervised_ci]
        err = np.array([[f - c[0] for f, c in zip(fr, ci)], [c[1] - f for f, c in zip(fr, ci)]])
        ax.bar([0, 1], fr, yerr=err, color=["C1", "C2"], capsize=6)
        ax.set_xticks([0, 1], ["alone", "supervised"])
        ax.set_ylim(0, 1)
        lo, hi = vol.enlargement_ci_delta
        ax.set_title(f"Monte Carlo, n = {vol.n}: enlargement {vol.enlargement:.2f} "
                     f"[{lo:.2f}, {hi:.2f}]", fontsize=9)
        ax.set_ylabel("stabilised fraction of the box (95 % Wilson CI)")
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100)


def sublevel_check(spec: Mapping[str, Any], level: float, n: int = 2000, seed: int = 0) -> dict:
    """Whether V̇ < 0 on the level set V = ``level`` (justifies stopping once V ≤ level).

    Samples ``n`` random directions X of the state error about (q_eq, 0), scales each so that
    V = level (V is quadratic near the equilibrium; refined by two secant steps), and
    evaluates V̇ there along the closed loop without impulses.

    Returns:
        {"level", "n", "fraction_Vdot_negative", "max_Vdot_over_V"}.
    """
    robot, st, _ = _case(dict(spec))
    q_eq = np.asarray(spec["params"]["q_eq"], float)
    nq = q_eq.size
    rng = np.random.default_rng(seed)
    worst, neg = -math.inf, 0
    for d in rng.normal(size=(n, 2 * nq)):
        s = 1e-3
        for _ in range(3):
            x = s * d
            val = st.V(q_eq + x[:nq], x[nq:])
            s *= math.sqrt(level / val) if val > 0 else 1.0
        x = s * d
        q, v = q_eq + x[:nq], x[nq:]
        r = st.Vdot(q, v) / st.V(q, v)
        worst = max(worst, r)
        neg += r < 0
    return {"level": level, "n": n, "fraction_Vdot_negative": neg / n, "max_Vdot_over_V": worst}
