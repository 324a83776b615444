"""Regenerate ``viz/gallery/`` (Chapters 2–4): figures, seed-vs-impctl page, animations.

One command::

    PYTHONPATH=src python viz/make_gallery.py [--workers 2] [--out viz/gallery] [--no-animations]

For every Chapter 2–4 scenario (``pendubot_p2_swingup``, ``acrobot_*``, ``roa_*``) it runs the
scenario, calls its plot callable into ``OUT/<name>.png`` (the ROA cases with a velocity plane
also write ``OUT/<name>_velocity_plane.png``, Fig. 4.4), and writes ``OUT/index.md``: each
figure next to the seed's claims and impctl's values (the scenario's checks). The browser
animations are ``OUT/acrobot_swingup.html`` (the Acrobot impulsive swing-up,
``acrobot_xin_kaneda_impulsive``) and ``OUT/roa_pendubot_1.html`` (one ROA case), written by
:func:`impctl.viz.animation.animate_trajectory` through the scenarios' animate callables.

The page also lists the beyond-the-seed results found in ``OUT``: ``roa_maps.json`` /
``roa_map_*.png`` (``bench/roa_maps.py``), ``peak_torque_sweep.json``
(``impctl sweep peak-torque --json``) and ``tuning.json`` (``impctl sweep tune --json``); pass
``--beyond`` to (re)compute the sweep and the tuning here (≈ 3 + 5 min on 2 cores).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

ANIMATIONS = {
    "acrobot_xin_kaneda_impulsive": "acrobot_swingup.html",
    "roa_pendubot_1": "roa_pendubot_1.html",
}
MAX_HTML_BYTES = 3_000_000


def chapter_scenarios() -> list[str]:
    """The Chapter 2–4 scenario names (the seed's simulations)."""
    from impctl.runners.scenario import list_scenarios

    return [n for n in list_scenarios() if n.startswith(("pendubot_", "acrobot_", "roa_"))]


def _one(name: str, out: str, animations: bool) -> dict[str, Any]:
    from impctl.runners.scenario import load_scenario, run_scenario

    t0 = time.perf_counter()
    rec: dict[str, Any] = {"scenario": name, "figures": []}
    try:
        sc = load_scenario(name)
        rec["title"] = sc.title
        res, checks = run_scenario(sc)
    except Exception as exc:  # noqa: BLE001 - one failing scenario must not hide the others
        rec["error"] = f"{type(exc).__name__}: {exc}"
        return rec
    rec["checks"] = [c.as_dict() for c in checks]
    rec["notes"] = list(res.notes)
    png = Path(out) / f"{name}.png"
    if res.plot is not None:
        try:
            res.plot(png)
            rec["figures"] = sorted(
                p.name
                for p in Path(out).glob(f"{name}*.png")
                if p.name == png.name or p.stem == f"{name}_velocity_plane"
            )
        except Exception as exc:  # noqa: BLE001 - a figure must not sink the page
            rec["figure_error"] = f"{type(exc).__name__}: {exc}"
    if animations and name in ANIMATIONS and res.animate is not None:
        html = Path(out) / ANIMATIONS[name]
        try:
            res.animate(html)
            rec["animation"] = html.name
            rec["animation_bytes"] = html.stat().st_size
        except Exception as exc:  # noqa: BLE001
            rec["animation_error"] = f"{type(exc).__name__}: {exc}"
    rec["seconds"] = time.perf_counter() - t0
    return rec


def _fmt(x: Any) -> str:
    if isinstance(x, float):
        return f"{x:.5g}"
    if isinstance(x, list):
        s = "[" + ", ".join(_fmt(v) for v in x) + "]"
        return s if len(s) <= 60 else s[:57] + "…]"
    return str(x)


def _beyond(out: Path) -> list[str]:
    md: list[str] = ["## Beyond the seed", ""]
    roa = out / "roa_maps.md"
    if roa.exists():
        md += ["### Region-of-attraction maps (`bench/roa_maps.py`)", ""]
        md += roa.read_text(encoding="utf-8").splitlines()[2:]
        for p in sorted(out.glob("roa_map_*.png")):
            md += ["", f"![{p.stem}]({p.name})"]
        md.append("")
    sweep = out / "peak_torque_sweep.json"
    if sweep.exists():
        from impctl.runners.sweeps import format_cap_table

        rows = json.loads(sweep.read_text())["rows"]
        for r in rows:  # JSON wrote ∞ as null
            if r.get("mode") == "saturated" and r.get("factor") is None:
                r["factor"] = float("inf")
        md += [
            "### Realisable impulses: saturated high-gain impulses under a peak-torque cap",
            "",
            "Each impulse realised inside the controller (`impctl.runners.sweeps."
            "SaturatedImpulses`): τ = clip(high-gain τ of Eq. 3.11/4.3, ±cap) until "
            "|v_a − v_a,des| < 1e-3 rad/s (timeout 1 s); τ_c = max continuous torque of the "
            "ideal run. `impctl sweep peak-torque --json peak_torque_sweep.json`.",
            "",
            format_cap_table(rows),
            "",
        ]
    tune = out / "tuning.json"
    if tune.exists():
        t = json.loads(tune.read_text())
        b, s0 = t.get("best"), t.get("seed_point")
        md += [
            "### Tuning of Sec. 3.3.3 (λ, γ, α, first impulse)",
            "",
            f"Random search, {len(t['trials'])} trials ({t['n_admissible']} admissible: "
            f"stabilised, max continuous torque ≤ {t['torque_limit_Nm']} N·m), "
            f"{t['wall_s']:.0f} s. Seed's result: {t['seed_time_s']} s.",
            "",
        ]
        if s0:
            md.append(
                f"* Eq. (3.34) point (2.5, 60°, 5°, 3 rad/s) in impctl: "
                f"{_fmt(s0.get('swingup_time_s'))} s, τ_c = "
                f"{_fmt(s0.get('max_continuous_torque_Nm'))} N·m."
            )
        if b:
            md.append(
                f"* Best: λ = {b['lam']}, γ = {b['gamma_deg']}°, α = {b['alpha_deg']}°, "
                f"first impulse {b['v_first']} rad/s → **{b['swingup_time_s']:.3f} s**, "
                f"τ_c = {b['max_continuous_torque_Nm']:.2f} N·m."
            )
        else:
            md.append("* No admissible trial.")
        md.append("")
    return md


def main(argv: list[str] | None = None) -> int:
    """Run the scenarios and write the gallery."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", type=Path, default=ROOT / "viz" / "gallery")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--no-animations", action="store_true")
    ap.add_argument(
        "--beyond", action="store_true", help="also recompute the peak-torque sweep and the tuning"
    )
    ap.add_argument("names", nargs="*", help="subset of scenarios (default: all of Chs. 2-4)")
    a = ap.parse_args(argv)
    out: Path = a.out
    out.mkdir(parents=True, exist_ok=True)
    names = a.names or chapter_scenarios()
    t0 = time.perf_counter()
    recs: dict[str, dict[str, Any]] = {}
    with ProcessPoolExecutor(max_workers=max(1, a.workers)) as ex:
        futs = {ex.submit(_one, n, str(out), not a.no_animations): n for n in names}
        for k, fut in enumerate(as_completed(futs), 1):
            r = fut.result()
            recs[futs[fut]] = r
            sys.stderr.write(f"[{k}/{len(names)}] {futs[fut]} ({r.get('seconds', 0):.1f} s)\n")
    if a.beyond:
        from impctl._io import write_json
        from impctl.runners.sweeps import peak_torque_sweep, tune_impulsive_pumping

        write_json(out / "peak_torque_sweep.json", {"rows": peak_torque_sweep(workers=a.workers)})
        write_json(out / "tuning.json", tune_impulsive_pumping(workers=a.workers))
    wall = time.perf_counter() - t0
    n_c = sum(len(r.get("checks", [])) for r in recs.values())
    n_p = sum(c["passed"] for r in recs.values() for c in r.get("checks", []))
    md = [
        "# impctl gallery: Chapters 2–4 (swing-up, region-of-attraction enlargement)",
        "",
        "Regenerate with `PYTHONPATH=src python viz/make_gallery.py`. Each figure is shown next "
        "to the seed's claims and impctl's computed values (✓ within the stated tolerance, "
        "✗ a finding: see the scenario's findings).",
        "",
        f"{len(names)} scenarios, {n_p}/{n_c} checks pass; wall time {wall:.0f} s "
        f"({a.workers} workers).",
        "",
        "Animations (open in a browser):",
        "",
    ]
    for n, html in ANIMATIONS.items():
        r = recs.get(n, {})
        if "animation" in r:
            md.append(f"* [{html}]({html}) — {n} ({r['animation_bytes'] / 1e6:.2f} MB)")
        elif n in recs:
            md.append(f"* {html}: not written ({r.get('animation_error', 'no animation')})")
    md.append("")
    for n in names:
        r = recs[n]
        md += [f"## {n}", "", f"*{r.get('title', '')}*", ""]
        if "error" in r:
            md += [f"**run failed**: {r['error']}", ""]
            continue
        for f in r["figures"]:
            md += [f"![{f}]({f})", ""]
        if r.get("figure_error"):
            md += [f"figure failed: {r['figure_error']}", ""]
        md += ["| claim | seed | impctl | rule | ok | source |", "|---|---|---|---|---|---|"]
        for c in r["checks"]:
            md.append(
                f"| {c['metric']} | {_fmt(c['seed'])} | {_fmt(c['impctl'])} | {c['rule']} "
                f"| {'✓' if c['passed'] else '✗'} | {c['source']} |"
            )
        for note in r.get("notes", []):
            md.append(f"\n> note: {note}")
        md.append("")
    md += _beyond(out)
    (out / "index.md").write_text("\n".join(md) + "\n", encoding="utf-8")
    big = [r["animation"] for r in recs.values() if r.get("animation_bytes", 0) > MAX_HTML_BYTES]
    print(
        f"wrote {out / 'index.md'}: {len(names)} scenarios, {n_p}/{n_c} checks pass, "
        f"{wall:.0f} s" + (f"; animations over 3 MB: {big}" if big else "")
    )
    return 1 if big else 0


if __name__ == "__main__":
    sys.exit(main())
