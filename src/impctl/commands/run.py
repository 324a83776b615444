"""``impctl run SCENARIO`` and ``impctl reproduce``: the seed's simulations, seed vs. impctl."""

from __future__ import annotations

import argparse
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

from impctl._cli_types import bounded_int, output_path
from impctl._io import atomic_write, check_output_path, jsonable, safe_name, write_json
from impctl.errors import ImpctlError, OutputPathError, ScenarioError

__all__ = ["add_commands", "run_one", "format_checks"]


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Add ``run`` and ``reproduce``."""
    p = sub.add_parser(
        "run",
        help="run one scenario of the seed and compare with the seed's numbers",
        description="Run a scenario (bundled name or .toml path), print a seed-vs-impctl table; "
        "--json writes {scenario, metrics, checks}, --plot a PNG figure, --animate an HTML "
        "animation.",
    )
    p.add_argument("scenario", nargs="?", help="scenario name or .toml path")
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a [params] key (TOML value), e.g. --set 'q0=[0.1, 0]'",
    )
    p.add_argument("--json", type=output_path, dest="json_out")
    p.add_argument("--plot", type=output_path)
    p.add_argument("--animate", type=output_path)
    p.add_argument("--list", action="store_true", help="list the bundled scenarios and exit")
    p.add_argument(
        "--help-params",
        action="store_true",
        help="list the scenario's declared parameters (type, unit, valid range, value) and exit",
    )
    p.set_defaults(func=_run)
    r = sub.add_parser(
        "reproduce",
        help="run many scenarios and write DIR/report.md and DIR/report.json",
        description="Run scenarios in parallel (progress on stderr) and write DIR/report.md, "
        "DIR/report.json and DIR/<scenario>.png figures.",
    )
    r.add_argument("names", nargs="*", help="scenario names (default with --all: every one)")
    r.add_argument("--all", action="store_true", help="every bundled scenario")
    r.add_argument("--out", type=output_path, required=True, help="output directory")
    r.add_argument(
        "--workers",
        type=bounded_int(1, 1024),
        default=min(2, os.cpu_count() or 1),
        help="worker processes, 1 or more (at most the machine's cores are started)",
    )
    r.add_argument("--no-figures", action="store_true")
    r.set_defaults(func=_reproduce)


def format_checks(name: str, checks) -> str:
    """A seed-vs-impctl table."""
    lines = [f"{name}", f"  {'metric':<34} {'seed':>14} {'impctl':>14}  {'rule':<22} ok  source"]
    for c in checks:

        def fmt(x: Any) -> str:
            if isinstance(x, float):
                return f"{x:.6g}"
            s = str(x)
            return s if len(s) <= 14 else s[:13] + "…"

        lines.append(
            f"  {c.metric:<34} {fmt(c.seed):>14} {fmt(c.value):>14}  {c.rule:<22} "
            f"{'✓' if c.passed else '✗'}   {c.source}"
        )
    return "\n".join(lines)


def run_one(
    name: str, overrides: list[str] | None = None, out_dir: str | None = None, figures: bool = True
) -> dict[str, Any]:
    """Run one scenario; returns the JSON record (and writes its figure into out_dir)."""
    from impctl.scenario import apply_overrides, load_scenario, run_scenario

    sc = load_scenario(name)
    if overrides:
        sc = apply_overrides(sc, overrides)
    t0 = time.perf_counter()
    result, checks = run_scenario(sc)
    rec = {
        "scenario": sc.name,
        "title": sc.title,
        "metrics": jsonable(result.metrics),
        "checks": [c.as_dict() for c in checks],
        "notes": result.notes,
        "seconds": time.perf_counter() - t0,
    }
    if out_dir and figures and result.plot is not None:
        png = Path(out_dir) / f"{safe_name(sc.name)}.png"  # never outside out_dir
        try:
            atomic_write(png, result.plot, "figure")
            rec["figure"] = png.name
        except Exception as exc:  # noqa: BLE001 - a figure must not sink the report
            rec["figure_error"] = f"{type(exc).__name__}: {exc}"
    rec["_checks"] = checks
    return rec


def _run(args) -> int:
    from impctl.scenario import list_scenarios

    if args.list:
        print("\n".join(list_scenarios()))
        return 0
    from impctl.scenario import apply_overrides, load_scenario, run_scenario

    if args.scenario is None:
        raise ScenarioError("give a scenario name; bundled: " + ", ".join(list_scenarios()))
    sc = load_scenario(args.scenario)
    if args.help_params:
        from impctl.params import declaration_for, format_params

        decl = declaration_for(sc.runner)
        if decl is None:
            raise ScenarioError(f"scenario {sc.name!r}: runner {sc.runner} declares no parameters")
        print(f"{sc.name}: parameters of {sc.runner} (value: this scenario's, else the default)")
        print(format_params(decl, sc.params))
        return 0
    sc = apply_overrides(sc, args.set)
    for flag, path in (("--json", args.json_out), ("--plot", args.plot),
                       ("--animate", args.animate)):
        if path is not None:
            check_output_path(path, flag)  # refuse a bad path before the run, not after
    result, checks = run_scenario(sc)
    print(f"{sc.title}")
    print(format_checks(sc.name, checks))
    for n in result.notes:
        print(f"  note: {n}")
    if args.json_out:
        write_json(
            args.json_out,
            {
                "scenario": sc.name,
                "metrics": result.metrics,
                "checks": [c.as_dict() for c in checks],
            },
            "--json",
        )
        print(f"wrote {args.json_out}")
    if args.plot:
        if result.plot is None:
            raise ScenarioError(f"scenario {sc.name} has no figure")
        atomic_write(args.plot, result.plot, "--plot")
        print(f"wrote {args.plot}")
    if args.animate:
        if result.animate is None:
            raise ScenarioError(f"scenario {sc.name} has no animation")
        atomic_write(args.animate, result.animate, "--animate")
        print(f"wrote {args.animate}")
    return 0


def _worker(name: str, out: str, figures: bool) -> dict[str, Any]:
    try:
        rec = run_one(name, out_dir=out, figures=figures)
        rec.pop("_checks", None)
        return rec
    except ImpctlError as exc:
        return {"scenario": name, "error": str(exc), "checks": [], "metrics": {}}
    except Exception as exc:  # noqa: BLE001 - one failing scenario must not hide the others
        return {
            "scenario": name,
            "error": f"{type(exc).__name__}: {exc}",
            "checks": [],
            "metrics": {},
        }


def _reproduce(args) -> int:
    from impctl.scenario import list_scenarios

    names = list_scenarios() if args.all else list(args.names)
    if not names:
        raise ScenarioError("give scenario names or --all; bundled: " + ", ".join(list_scenarios()))
    known = set(list_scenarios())
    for n in names:
        if n not in known and not n.endswith(".toml"):
            raise ScenarioError(
                f"unknown scenario {n!r}; bundled scenarios are: " + ", ".join(sorted(known))
            )
    if args.workers < 1:
        raise ScenarioError(f"--workers {args.workers}: give 1 or more worker processes")
    workers = min(args.workers, os.cpu_count() or 1, len(names))
    _output_dir(args.out)
    t0 = time.perf_counter()
    records: dict[str, dict[str, Any]] = {}
    with ProcessPoolExecutor(max_workers=workers) as ex:
        futs = {ex.submit(_worker, n, str(args.out), not args.no_figures): n for n in names}
        for k, fut in enumerate(as_completed(futs), 1):
            rec = fut.result()
            records[futs[fut]] = rec
            ok = "error" not in rec and all(c["passed"] for c in rec["checks"])
            sys.stderr.write(
                f"[{k}/{len(names)}] {futs[fut]}: {'ok' if ok else 'FINDING'} "
                f"({rec.get('seconds', 0):.1f} s)\n"
            )
    wall = time.perf_counter() - t0
    ordered = [records[n] for n in names]
    n_checks = sum(len(r["checks"]) for r in ordered)
    n_pass = sum(c["passed"] for r in ordered for c in r["checks"])
    report = {
        "wall_seconds": wall,
        "scenarios": ordered,
        "checks_passed": n_pass,
        "checks_total": n_checks,
    }
    write_json(args.out / "report.json", report, "--out")
    lines = [
        "# impctl reproduce: seed vs. impctl",
        "",
        f"{len(names)} scenarios, {n_pass}/{n_checks} checks within tolerance, "
        f"{wall:.1f} s wall time on {workers} workers.",
        "",
    ]
    for r in ordered:
        lines.append(f"## {r['scenario']}" + (f" — {r.get('title', '')}" if r.get("title") else ""))
        if "error" in r:
            lines += ["", f"**error**: {r['error']}", ""]
            continue
        lines += [
            "",
            "| metric | seed | impctl | rule | ok | source |",
            "|---|---|---|---|---|---|",
        ]
        for c in r["checks"]:
            lines.append(
                f"| {c['metric']} | {c['seed']} | {_short(c['impctl'])} | {c['rule']} | "
                f"{'✓' if c['passed'] else '✗ finding'} | {c['source']} |"
            )
        for n in r.get("notes", []):
            lines.append(f"\n> {n}")
        if r.get("figure"):
            lines.append(f"\n![{r['scenario']}]({r['figure']})")
        lines.append("")
    text = "\n".join(lines) + "\n"
    def _write(p: Path) -> None:
        p.write_text(text, encoding="utf-8")

    atomic_write(args.out / "report.md", _write, "--out")
    print(
        f"{n_pass}/{n_checks} checks within tolerance; wrote {args.out / 'report.md'} "
        f"and report.json ({wall:.1f} s)"
    )
    return 0


def _output_dir(out: Path) -> None:
    """Create the report directory ``--out`` (one missing level at a time) or refuse it."""
    text = str(out)
    if not text.strip():
        raise OutputPathError("--out: empty path; give a directory")
    if out.is_dir():
        probe = out / "report.json"
        check_output_path(probe, "--out")
        return
    if out.exists() or out.is_symlink():
        raise OutputPathError(f"--out {text}: exists and is not a directory")
    check_output_path(out, "--out")  # parent chain, length, permissions
    try:
        out.mkdir(parents=True)
    except OSError as exc:
        raise OutputPathError(f"--out {text}: cannot create ({exc.strerror})") from exc


def _short(x: Any) -> str:
    if isinstance(x, float):
        return f"{x:.6g}"
    s = str(x)
    return s if len(s) < 60 else s[:57] + "…"
