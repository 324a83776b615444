"""Region-of-attraction maps with and without the impulsive supervisor (beyond the seed).

Over 400 lines: slices, volumes and their parallel execution share one batch runner.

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
it is then stopped early), optionally ``search`` (:class:`~impctl.roa.supervisor.SearchOptions`)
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
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from impctl.errors import RoaMapError
from impctl.roa.statistics import (
    enlargement_interval_bootstrap,
    enlargement_interval_delta,
    enlargement_ratio,
    wilson_interval,
)

if TYPE_CHECKING:
    from impctl.robot.model import Robot

__all__ = [
    "VelocityPlane",
    "velocity_plane",
    "RoaSlice",
    "roa_slice",
    "RoaVolume",
    "roa_volume",
    "evaluate_states",
    "sublevel_check",
]

FloatArray = NDArray[np.float64]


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
    robot: Robot,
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


# ----------------------------------------------------------------------------- workers
_CACHE: dict[str, Any] = {}


def _case(spec: dict[str, Any]):
    """Robot, stabiliser and constraints of a spec, cached per process."""
    import json

    key = json.dumps(spec, sort_keys=True, default=str)
    if key not in _CACHE:
        from impctl.roa.build import build_constraints, build_stabilizer
        from impctl.robot.loading import load_robot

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
    from impctl.errors import SimulationError
    from impctl.roa.supervisor import RoaSupervisor, SearchOptions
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
                robot,
                st,
                constraints=cons,
                impulses=imp,
                options=SearchOptions(**spec.get("search", {})),
                divergence_level=float(spec.get("divergence_level", 1e4)),
            )
            ctrl = _StopWhenConverged(sup, st, tol)
            try:
                tr = simulate(
                    robot, ctrl, x[:n], x[n:], t_end, rtol=1e-8, atol=1e-8, max_step=max_step
                )
            except SimulationError:
                res.append(False)
                continue
            done = tr.status == "finished" or (
                tr.status == "terminated" and bool(tr.log) and tr.log[-1].label == "converged"
            )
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


@dataclass
class RoaVolume:
    """Monte-Carlo ROA volume over a box of initial states.

    Attributes:
        box_lo, box_hi: The box (x = (q, q̇)).
        n: Samples.
        baseline_fraction, supervised_fraction: Stabilised fractions.
        baseline_ci, supervised_ci: Wilson 95 % intervals.
        box_volume: Volume of the box.
        enlargement: supervised / baseline fraction (inf if only the baseline has none, nan
            if neither stabilises any sample).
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
    rng_seed: int = 0,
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
    rng = np.random.default_rng(rng_seed)
    states = rng.uniform(lo, hi, (n, lo.size))
    res = _run_batches(
        spec, states, workers=workers, scheduler=scheduler, batch=batch, progress=progress
    )
    out = np.array(res, bool).reshape(n, 2)
    kb = int(out[:, 0].sum())
    ks = int(out[:, 1].sum())
    k11 = int((out[:, 0] & out[:, 1]).sum())
    cb, cs = wilson_interval(kb, n), wilson_interval(ks, n)
    enl = enlargement_ratio(kb, ks)
    enl_ci = (cs[0] / cb[1] if cb[1] > 0 else math.inf, cs[1] / cb[0] if cb[0] > 0 else math.inf)
    vol = float(np.prod(np.where(hi > lo, hi - lo, 1.0)))
    return RoaVolume(
        lo,
        hi,
        n,
        kb / n,
        ks / n,
        cb,
        cs,
        vol,
        enl,
        enl_ci,
        time.perf_counter() - t0,
        both_fraction=k11 / n,
        enlargement_ci_delta=enlargement_interval_delta(kb, ks, k11, n),
        enlargement_ci_bootstrap=enlargement_interval_bootstrap(out, rng_seed=rng_seed),
        outcomes=out,
        states=states,
    )


def seed_origin(robot_name: str) -> FloatArray:
    """The configuration whose seed coordinates are zero, q = T⁻¹(−c) (q_seed = T q + c).

    The controlled-Lagrangian (Eqs. 4.37–4.40) and IDA-PBC (Eqs. 4.46–4.51) stabilisers are
    written in the seed's coordinates about their origin; this is their equilibrium (q_eq).
    """
    from impctl.robot.loading import load_robot

    robot = load_robot(robot_name)
    return np.asarray(np.linalg.solve(robot.seed_T, -np.asarray(robot.seed_c, float)), float)


def sublevel_check(spec: Mapping[str, Any], level: float, n: int = 2000, rng_seed: int = 0) -> dict:
    """Whether V̇ < 0 on the level set V = ``level`` (justifies stopping once V ≤ level).

    Samples ``n`` random directions X of the state error about (q_eq, 0), scales each so that
    V = level (:func:`impctl.roa.level_set.scale_to_level`: V is quadratic near the
    equilibrium; refined by two secant steps), and evaluates V̇ there along the closed loop
    without impulses (:func:`impctl.roa.level_set.vdot_check`).

    Returns:
        {"level", "n", "fraction_Vdot_negative", "max_Vdot_over_V"}.
    """
    from impctl.roa.level_set import scale_to_level, vdot_check

    robot, st, _ = _case(dict(spec))
    q_eq = np.asarray(spec["params"]["q_eq"], float)
    nq = q_eq.size
    rng = np.random.default_rng(rng_seed)

    def V(x: FloatArray) -> float:  # noqa: N802 - the seed's symbol
        return float(st.V(q_eq + x[:nq], x[nq:]))

    def Vdot(x: FloatArray) -> float:  # noqa: N802 - the seed's symbol
        return float(st.Vdot(q_eq + x[:nq], x[nq:]))

    states = scale_to_level(V, rng.normal(size=(n, 2 * nq)), level)
    chk = vdot_check(Vdot, states, V=V)
    return {
        "level": level,
        "n": n,
        "fraction_Vdot_negative": chk.fraction_negative,
        "max_Vdot_over_V": chk.worst,
    }
