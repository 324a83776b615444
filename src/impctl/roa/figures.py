"""Figures of region-of-attraction runs and maps (matplotlib Figure API)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from impctl.errors import RoaMapError
from impctl.roa.maps import RoaSlice, RoaVolume, VelocityPlane, _case

if TYPE_CHECKING:
    from impctl.robot.model import Robot

__all__ = [
    "plot_velocity_plane",
    "plot_run",
    "plot_roa_map",
]


def plot_velocity_plane(vp: VelocityPlane, path: Path) -> None:
    """Draw Fig. 4.4: V = V0 (solid), V̇ = 0 (dashed), impulse line, A → B."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6, 5))
    ax = fig.subplots()
    V0 = vp.V0
    ax.contour(vp.v1, vp.v2, vp.V, levels=[V0], colors="C0")
    ax.contour(vp.v1, vp.v2, vp.Vdot, levels=[0.0], colors="C3", linestyles="--")
    ax.contourf(
        vp.v1,
        vp.v2,
        ((vp.V < V0) & (vp.Vdot < 0)).astype(float),
        levels=[0.5, 1.5],
        colors=["C2"],
        alpha=0.25,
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
    path: Path, robot: Robot, st: Any, traj: Any, base: Any, *, title: str = "", constraints=()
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
        for ax, m, ttl in zip(
            ax_list[:2],
            (sl.baseline, sl.supervised),
            ("stabiliser alone", "with impulsive supervisor"),
        ):
            ax.pcolormesh(
                sl.a, sl.b, m.astype(float), shading="nearest", vmin=0, vmax=1, cmap="RdYlGn"
            )
            if vd is not None:
                ax.contour(
                    sl.a, sl.b, vd, levels=[0.0], colors="k", linestyles="--", linewidths=0.8
                )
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
        ax.set_title(
            f"Monte Carlo, n = {vol.n}: enlargement {vol.enlargement:.2f} [{lo:.2f}, {hi:.2f}]",
            fontsize=9,
        )
        ax.set_ylabel("stabilised fraction of the box (95 % Wilson CI)")
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
