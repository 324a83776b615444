"""The report of ``impctl run`` and ``impctl reproduce``: seed vs. impctl, check by check.

* :func:`format_checks` — the terminal table of one scenario's checks;
* :func:`record_status` — a scenario record's outcome (``ok``, ``findings``, ``fail``, ``error``);
* :func:`summary` — report.json's tally over every scenario;
* :func:`report_markdown` — report.md: every scenario's table, its misses with their recorded
  findings, and the alternative readings (variants) beside the default.

A miss with a recorded finding shows as ``finding``; one without as ``FAIL``.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from impctl.runners.scenario import Check

__all__ = ["format_checks", "record_status", "summary", "report_markdown", "variant_markdown"]


def format_checks(name: str, checks: list[Check]) -> str:
    """A seed-vs-impctl table; a miss shows as ``finding`` (recorded) or ``FAIL`` (not)."""
    lines = [f"{name}", f"  {'metric':<34} {'seed':>14} {'impctl':>14}  {'rule':<22} ok  source"]
    for c in checks:

        def fmt(x: Any) -> str:
            if isinstance(x, float):
                return f"{x:.6g}"
            s = str(x)
            return s if len(s) <= 14 else s[:13] + "…"

        lines.append(
            f"  {c.metric:<34} {fmt(c.seed):>14} {fmt(c.value):>14}  {c.rule:<22} "
            f"{_mark(c.passed, c.finding is not None) if c.applicable else 'n/a'}   {c.source}"
        )
    return "\n".join(lines)


def _mark(passed: bool, finding: bool) -> str:
    if passed:
        return "✓" if not finding else "✓ (stale finding)"
    return "✗ finding" if finding else "✗ FAIL"


def record_status(rec: Mapping[str, Any]) -> str:
    """``"error"`` (could not run), ``"fail"`` (a miss without a finding), ``"findings"``, ``"ok"``.

    A scenario without any check counts as ``"error"``: "0/0 checks" proves nothing.
    """
    if "error" in rec or not rec.get("checks"):
        return "error"
    checks = [c for c in rec["checks"] if c.get("applicable", True)]
    if any(not c["passed"] and not c.get("finding") for c in checks):
        return "fail"
    if any(not c["passed"] for c in checks):
        return "findings"
    return "ok"


def summary(ordered: list[dict[str, Any]], broken: list[str], wall: float) -> dict[str, Any]:
    """report.json: the records in order and the tally of their checks.

    ``broken`` are the variants that could not run (their misses are not gated, but a variant
    that cannot run is a failure); ``wall`` the run's wall time [s].
    """
    n_checks = sum(len(r["checks"]) for r in ordered)
    n_pass = sum(c["passed"] for r in ordered for c in r["checks"])
    n_find = sum(1 for r in ordered for c in r["checks"] if not c["passed"] and c.get("finding"))
    failing = [r["scenario"] for r in ordered if r["status"] in ("fail", "error")] + list(broken)
    return {
        "wall_seconds": wall,
        "scenarios": ordered,
        "checks_passed": n_pass,
        "checks_total": n_checks,
        "checks_findings": n_find,
        "checks_unexplained": n_checks - n_pass - n_find,
        "scenarios_failed": failing,
    }


def report_markdown(ordered: list[dict[str, Any]], report: Mapping[str, Any], workers: int) -> str:
    """report.md: the seed-vs-impctl table of every scenario and every miss with its reason.

    ``report`` is :func:`summary`'s; ``workers`` the number of worker processes of the run.
    """
    n_pass, n_checks = report["checks_passed"], report["checks_total"]
    n_find, failing = report["checks_findings"], report["scenarios_failed"]
    wall = report["wall_seconds"]
    lines = [
        "# impctl reproduce: seed vs. impctl",
        "",
        f"{len(ordered)} scenarios, {n_pass}/{n_checks} checks within tolerance, "
        f"{n_find} misses recorded as findings, {n_checks - n_pass - n_find} unexplained; "
        f"{len(failing)} scenario(s) failing"
        + (f" ({', '.join(failing)})" if failing else "")
        + f"; {wall:.1f} s wall time on {workers} workers.",
        "",
        "A *finding* is a seed claim that impctl does not reproduce, recorded with its reason and "
        "the test that proves it in the scenario file (`[findings.<metric>]`). A miss without a "
        "finding (`✗ FAIL`) fails `impctl run` and `impctl reproduce`.",
        "",
    ]
    for r in ordered:
        lines.append(f"## {r['scenario']}" + (f" — {r.get('title', '')}" if r.get("title") else ""))
        if "error" in r:
            lines += ["", f"**cannot run** (a failure): {r['error']}", ""]
            continue
        if not r["checks"]:
            lines += ["", "**no checks** (a failure: nothing is compared with the seed)", ""]
            continue
        lines += [
            "",
            "| metric | seed | impctl | rule | ok | source |",
            "|---|---|---|---|---|---|",
        ]
        for c in r["checks"]:
            lines.append(
                f"| {c['metric']} | {c['seed']} | {_short(c['impctl'])} | {c['rule']} | "
                f"{_mark(c['passed'], bool(c.get('finding')))} | {c['source']} |"
            )
        misses = [c for c in r["checks"] if not c["passed"]]
        if misses:
            lines += ["", "Misses:", ""]
            for c in misses:
                f = c.get("finding")
                if f:
                    extra = "".join(
                        f"; {k}: {v}" for k, v in f.items() if k not in ("reason", "evidence")
                    )
                    lines.append(
                        f"- `{c['metric']}` (finding): {f['reason']}{extra} "
                        f"(evidence: `{f['evidence']}`)"
                    )
                else:
                    lines.append(f"- `{c['metric']}` **FAIL**: no finding recorded for this miss")
        stale = [c for c in r["checks"] if c["passed"] and c.get("finding")]
        for c in stale:
            lines.append(f"- `{c['metric']}`: recorded as a finding but holds now (stale)")
        for n in r.get("notes", []):
            lines.append(f"\n> {n}")
        for vr in r.get("variant_runs", []):
            lines += variant_markdown(r, vr)
        if r.get("figure"):
            lines.append(f"\n![{r['scenario']}]({r['figure']})")
        lines.append("")
    return "\n".join(lines) + "\n"


def variant_markdown(default: Mapping[str, Any], vr: Mapping[str, Any]) -> list[str]:
    """The checks of one alternative reading, beside the default's outcome."""
    name = vr.get("variant") or "?"
    lines = ["", f"**Alternative reading `{name}`**: {vr.get('description', '')}"]
    if "error" in vr:
        return lines + ["", f"cannot run: {vr['error']}"]
    base = {c["metric"]: c for c in default.get("checks", [])}
    lines += [
        "",
        "| metric | seed | impctl (variant) | ok (variant) | impctl (default) | ok (default) |",
        "|---|---|---|---|---|---|",
    ]
    for c in vr["checks"]:
        d = base.get(c["metric"], {})
        lines.append(
            f"| {c['metric']} | {c['seed']} | {_short(c['impctl'])} | "
            f"{'✓' if c['passed'] else '✗'} | {_short(d.get('impctl'))} | "
            f"{'✓' if d.get('passed') else '✗'} |"
        )
    n_v = sum(c["passed"] for c in vr["checks"])
    n_d = sum(c["passed"] for c in default.get("checks", []))
    lines.append(
        f"\n{n_v}/{len(vr['checks'])} checks within tolerance with `{name}`, "
        f"{n_d}/{len(default.get('checks', []))} with the default reading."
    )
    return lines


def _short(x: Any) -> str:
    if isinstance(x, float):
        return f"{x:.6g}"
    s = str(x)
    return s if len(s) < 60 else s[:57] + "…"
