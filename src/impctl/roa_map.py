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
``t_end``, ``divergence_level``, ``stabilized_V_tol``.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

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
    "evaluate_states",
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
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 5))
    V0 = vp.V0
    ax.contour(vp.v1, vp.v2, vp.V, levels=[V0], colors="C0")
    ax.contour(vp.v1, vp.v2, vp.Vdot, levels=[0.0], colors="C3", linestyles="--")
    ax.contourf(
        vp.v1, vp.v2, ((vp.V < V0) & (vp.Vdot < 0)).astype(float), levels=[0.5, 1.5],
        colors=["C2"], alpha=0.25,
    )
    ax.plot(vp.line[:, 0], vp.line[:, 1], "k-", lw=1, label="impulse line (4.13)")
    ax.plot(*vp.v_minus, "ko")
    ax.annotate("A", vp.v_minus, xytext=(5, 5), textcoords="offset points")
    if vp.v_plus is not None:
        ax.plot(*vp.v_plus, "ks")
        ax.annotate("B", vp.v_plus, xytext=(5, 5), textcoords="offset points")
    ax.set_xlim(vp.v1[0], vp.v1[-1])
    ax.set_ylim(vp.v2[0], vp.v2[-1])
    ax.set_xlabel(f"d{vp.names[0]}/dt [rad/s]")
    ax.set_ylabel(f"d{vp.names[1]}/dt [rad/s]")
    ax.set_title("V = V0 (solid), dV/dt = 0 (dashed), V<V0 & dV/dt<0 (shaded)")
    ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_run(
    path: Path, robot: Any, st: Any, traj: Any, base: Any, *, title: str = "", constraints=()
) -> None:
    """Figs. 4.3, 4.5–4.7, 4.9–4.12, 4.14–4.15, 4.17–4.18: q, q̇, V, V̇, τ and impulses."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axs = plt.subplots(5, 1, figsize=(8, 11), sharex=True)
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
    plt.close(fig)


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
    out = []
    for x in states:
        x = np.asarray(x, float)
        res = []
        for imp in (False, True):
            sup = RoaSupervisor(
                robot, st, constraints=cons, impulses=imp,
                options=SearchOptions(**spec.get("search", {})),
                divergence_level=float(spec.get("divergence_level", 1e4)),
            )
            try:
                tr = simulate(robot, sup, x[:n], x[n:], t_end, rtol=1e-8, atol=1e-8)
            except SimulationError:
                res.append(False)
                continue
            ok = tr.status == "finished" and st.V(*tr.final_state) <= tol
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
        from dask.distributed import Client, as_completed

        with Client(scheduler) as client:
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

        with ProcessPoolExecutor(max_workers=workers) as pool:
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
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, axs = plt.subplots(1, 2, figsize=(10, 4.5), sharey=True)
        for ax, m, ttl in zip(axs, (self.baseline, self.supervised), ("baseline", "supervised")):
            ax.pcolormesh(self.a, self.b, m.astype(float), shading="nearest", vmin=0, vmax=1)
            ax.set_title(f"{ttl}: {m.mean():.1%} stabilised")
            ax.set_xlabel(labels[0])
        axs[0].set_ylabel(labels[1])
        fig.tight_layout()
        fig.savefig(path, dpi=100)
        plt.close(fig)


def roa_slice(
    spec: dict[str, Any],
    x_base: Sequence[float],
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
            "elapsed_s": self.elapsed_s,
        }


def roa_volume(
    spec: dict[str, Any],
    box_lo: Sequence[float],
    box_hi: Sequence[float],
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
    kb = sum(r[0] for r in res)
    ks = sum(r[1] for r in res)
    cb, cs = wilson_interval(kb, n), wilson_interval(ks, n)
    enl = ks / kb if kb else math.inf
    enl_ci = (cs[0] / cb[1] if cb[1] > 0 else math.inf, cs[1] / cb[0] if cb[0] > 0 else math.inf)
    vol = float(np.prod(np.where(hi > lo, hi - lo, 1.0)))
    return RoaVolume(lo, hi, n, kb / n, ks / n, cb, cs, vol, enl, enl_ci, time.perf_counter() - t0)
