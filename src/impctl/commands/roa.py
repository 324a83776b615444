"""``impctl roa-map ROBOT_OR_SCENARIO``: region of attraction with and without impulses.

Beyond the seed (Ch. 4): a 2-D slice (by default the velocity plane at the scenario's initial
configuration, like Fig. 4.4) and a Monte-Carlo volume over a stated box of initial states,
with Wilson 95 % intervals and the enlargement factor (paired delta-method and bootstrap
intervals). Parallel local processes (``--workers``) or a Dask scheduler (``--scheduler``);
progress on stderr.

    impctl roa-map pendubot --grid 21 --samples 300 --json out.json --plot out.png
    impctl roa-map roa_acrobot_1 --box 0.25,0.25,1.5,1.5 --scheduler tcp://127.0.0.1:8786
"""

from __future__ import annotations

import argparse
import math
import os
from pathlib import Path
from typing import Any

import tomllib

from impctl._cli_types import add_rng_seed, add_scheduler, bounded_float, bounded_int
from impctl._io import atomic_write, check_output_path, write_json
from impctl.errors import RoaCliError
from impctl.runners.params import MAX_DURATION_S, MIN_DURATION_S

#: Largest slice grid (N×N states) and Monte-Carlo sample count of ``roa-map``.
MAX_GRID = 201
MAX_SAMPLES = 100_000

__all__ = [
    "add_commands",
    "resolve_case",
    "roa_map",
]


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Add ``roa-map``."""
    p = sub.add_parser(
        "roa-map",
        help="ROA slice and Monte-Carlo volume with/without the impulsive supervisor",
        description="Estimate the region of attraction of a Chapter 4 case with and without the "
        "impulsive supervisor: a grid slice (default: velocity plane at the initial q, like "
        "Fig. 4.4) and a Monte-Carlo volume with 95 % intervals and the enlargement factor.",
    )
    p.add_argument(
        "case",
        metavar="ROBOT_OR_SCENARIO",
        help="a roa_* scenario name/path, or a robot (pendubot, acrobot, acrobot_roa, "
        "...): its first roa_<robot> scenario",
    )
    p.add_argument(
        "--grid",
        type=bounded_int(0, MAX_GRID),
        default=21,
        help=f"slice grid N×N, N ≤ {MAX_GRID} (0: no slice)",
    )
    p.add_argument(
        "--samples",
        type=bounded_int(0, MAX_SAMPLES),
        default=200,
        help=f"Monte-Carlo samples, ≤ {MAX_SAMPLES} (0: none)",
    )
    p.add_argument(
        "--box",
        default=None,
        help="half-widths of the box about (q_eq, 0), 2·n_v comma-separated numbers "
        "(default: the stated set-up of the case)",
    )
    p.add_argument(
        "--slice-half-width",
        default=None,
        metavar="A,B",
        help="half-widths of the slice's two ranges about the base state",
    )
    p.add_argument(
        "--t-end",
        type=bounded_float(MIN_DURATION_S, MAX_DURATION_S, unit="s"),
        default=None,
        help=f"simulated time per state, {MIN_DURATION_S:g} to {MAX_DURATION_S:g} [s]",
    )
    add_rng_seed(p, type=bounded_int(0, 2**32 - 1), help="seed of the Monte-Carlo samples")
    p.add_argument(
        "--workers",
        type=bounded_int(0, 1024),
        default=min(2, os.cpu_count() or 1),
        help="local processes (0: in this process; at most the machine's cores are started)",
    )
    add_scheduler(p)
    p.add_argument("--json", type=Path, dest="json_out")
    p.add_argument("--plot", type=Path)
    p.set_defaults(func=_cmd)


def resolve_case(case: str) -> str:
    """Scenario name for a robot or scenario argument.

    Raises:
        RoaCliError: No roa_* scenario matches.
    """
    from impctl._paths import scenarios_dir

    sdir = Path(scenarios_dir())
    if case.endswith(".toml") or (sdir / f"{case}.toml").exists():
        return case
    found = []
    for f in sorted(sdir.glob("roa_*.toml")):
        with open(f, "rb") as fh:
            d = tomllib.load(fh)
        robot = str(d.get("params", {}).get("robot", d.get("robot", "")))
        if case in (robot, robot.removesuffix("_roa")):
            found.append(f.stem)
    if not found:
        names = sorted(f.stem for f in sdir.glob("roa_*.toml"))
        raise RoaCliError(
            f"no region-of-attraction case for {case!r}; scenarios: " + ", ".join(names)
        )
    return found[0]


def _floats(text: str | None, what: str, n: int | None = None) -> tuple[float, ...] | None:
    if text is None:
        return None
    try:
        vals = tuple(float(x) for x in text.split(",") if x.strip())
    except ValueError as exc:
        raise RoaCliError(f"{what} must be comma-separated numbers, got {text!r}") from exc
    if (n is not None and len(vals) != n) or not all(0 <= v <= 1e3 for v in vals):
        raise RoaCliError(f"{what} needs {n or 'the'} finite numbers in [0, 1000], got {text!r}")
    return vals


def roa_map(
    case: str,
    *,
    grid: int = 21,
    samples: int = 200,
    box: tuple[float, ...] | None = None,
    slice_half_width: tuple[float, float] | None = None,
    t_end: float | None = None,
    rng_seed: int = 0,
    workers: int | None = 2,
    scheduler: str | None = None,
    plot: Path | None = None,
    progress: Any = None,
) -> dict[str, Any]:
    """Slice and volume of one case; returns a JSON-able summary (the CLI's ``--json``).

    Raises:
        RoaCliError: Bad box length or grid/sample count.
    """
    import dataclasses

    from impctl.roa.figures import plot_roa_map
    from impctl.roa.maps import roa_slice, roa_volume
    from impctl.runners.roa_map import map_setup, spec_from_scenario

    if grid < 0 or samples < 0:
        raise RoaCliError(f"--grid and --samples must be >= 0, got {grid}, {samples}")
    name = resolve_case(case)
    spec = spec_from_scenario(name)
    if t_end is not None:
        spec["t_end"] = float(t_end)
    setup = map_setup(Path(name).stem, spec)
    nx = 2 * len(spec["params"]["q_eq"])
    if box is not None:
        if len(box) != nx:
            raise RoaCliError(f"--box needs {nx} half-widths (q then q̇), got {len(box)}")
        setup = dataclasses.replace(setup, half_width=tuple(box))
    if slice_half_width is not None:
        hw_a, hw_b = slice_half_width
        setup = dataclasses.replace(setup, slice_half_width=(hw_a, hw_b))
    out: dict[str, Any] = {
        "scenario": spec["scenario"],
        "robot": spec["robot"],
        "t_end_s": spec["t_end"],
        "stabilized_V_tol": spec["stabilized_V_tol"],
    }
    sl = vol = None
    if grid > 0:
        ra, rb = setup.ranges(spec)
        sl = roa_slice(
            spec,
            setup.base(spec),
            setup.slice_axes,
            ra,
            rb,
            (grid, grid),
            workers=workers,
            scheduler=scheduler,
            progress=progress,
        )
        out["slice"] = {
            "axes": list(sl.axes),
            "labels": list(setup.labels),
            "x_base": sl.x_base.tolist(),
            "a": sl.a.tolist(),
            "b": sl.b.tolist(),
            "baseline_fraction": float(sl.baseline.mean()),
            "supervised_fraction": float(sl.supervised.mean()),
            "baseline": sl.baseline.astype(int).tolist(),
            "supervised": sl.supervised.astype(int).tolist(),
            "elapsed_s": sl.elapsed_s,
        }
    if samples > 0:
        lo, hi = setup.box(spec)
        vol = roa_volume(
            spec,
            lo,
            hi,
            samples,
            rng_seed=rng_seed,
            workers=workers,
            scheduler=scheduler,
            progress=progress,
        )
        out["volume"] = {"half_width": list(setup.half_width), **vol.as_dict()}
    if plot is not None:
        title = f"{spec['scenario']}: region of attraction, alone vs. supervised"
        atomic_write(
            plot,
            lambda p: plot_roa_map(p, sl, vol, spec=spec, labels=setup.labels, title=title),
            "--plot",
        )
    return out


def _cmd(args: argparse.Namespace) -> int:
    if args.grid == 0 and args.samples == 0:
        raise RoaCliError(
            "--grid 0 and --samples 0: nothing to compute; give a slice, a volume or both"
        )
    for flag, path in (("--json", args.json_out), ("--plot", args.plot)):
        if path is not None:
            check_output_path(path, flag)  # refuse a bad path before the map, not after
    if args.scheduler is None:
        args.workers = min(args.workers, os.cpu_count() or 1)
    box = _floats(args.box, "--box")
    shw_ = _floats(args.slice_half_width, "--slice-half-width", 2)
    shw = None if shw_ is None else (shw_[0], shw_[1])  # two numbers, checked by _floats
    from impctl._output_batch import write_outputs

    done: dict[str, dict] = {}

    def compute(plot: Path | None) -> None:
        done["res"] = roa_map(
            args.case,
            grid=args.grid,
            samples=args.samples,
            box=box,
            slice_half_width=shw,
            t_end=args.t_end,
            rng_seed=args.rng_seed,  # type: ignore[arg-type]
            workers=args.workers,
            scheduler=args.scheduler,
            plot=plot,
        )

    if args.plot is None:
        compute(None)
    # all or nothing: the map is computed while --plot is staged, --json then written with it
    write_outputs(
        [
            (args.plot, compute, "--plot"),
            (args.json_out, lambda p: write_json(p, done["res"], "--json"), "--json"),
        ]
    )
    res = done["res"]
    print(f"{res['scenario']} ({res['robot']})")
    if "slice" in res:
        s = res["slice"]
        print(
            f"  slice {len(s['a'])}×{len(s['b'])} over {s['labels']}: stabilised "
            f"{s['baseline_fraction']:.1%} alone, {s['supervised_fraction']:.1%} supervised "
            f"({s['elapsed_s']:.1f} s)"
        )
    if "volume" in res:
        v = res["volume"]
        print(f"  box ±{v['half_width']} about (q_eq, 0), n = {v['n']}:")
        print(f"    alone      {v['baseline_fraction']:.3f}  95 % CI {_ci(v['baseline_ci95'])}")
        print(f"    supervised {v['supervised_fraction']:.3f}  95 % CI {_ci(v['supervised_ci95'])}")
        if v["enlargement"] is None or math.isnan(v["enlargement"]):
            print(
                "    enlargement undefined: neither controller stabilised any sample in the box"
                f"  ({v['elapsed_s']:.1f} s)"
            )
        else:
            print(
                f"    enlargement {v['enlargement']:.3f}  95 % CI "
                f"{_ci(v['enlargement_ci95_delta'])} (delta), "
                f"{_ci(v['enlargement_ci95_bootstrap'])} (bootstrap)  ({v['elapsed_s']:.1f} s)"
            )
    return 0


def _ci(c: list[float]) -> str:
    return f"[{c[0]:.3f}, {c[1]:.3f}]"
