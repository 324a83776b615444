"""URDF parsing: impctl's ElementTree reader vs. yourdfpy (the evidence for not depending on it).

Prints, on this machine:

* import time of ``xml.etree.ElementTree``, ``lxml.etree``, ``trimesh`` and ``yourdfpy`` in a
  fresh interpreter (median and min of 5; the command line's ``--help`` must stay < 0.3 s);
* CPU time (median) to parse humanoid7, Talos reduced and G1 29-dof: impctl's
  :func:`~impctl.robot.urdf_xml.parse_urdf` + tree, mimic and inertial checks, vs.
  ``yourdfpy.URDF.load`` without meshes, with and without its scene graph;
* for each hostile URDF that impctl refuses in one line (DOCTYPE/entities, malformed XML, bad
  inertials, bad ``<mimic>``, loops, unknown links, undeclared latin-1, ...): impctl's error
  and what yourdfpy does with it.

yourdfpy is not a dependency of impctl: ``pip install yourdfpy`` to run this.
Run: ``PYTHONPATH=src python bench/bench_urdf_parsers.py``.
"""

from __future__ import annotations

import io
import os
import statistics
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from impctl import _urdf_checks  # noqa: E402
from impctl._paths import example_robot_data_dir, urdf_dir  # noqa: E402
from impctl.robot import Robot  # noqa: E402
from impctl.robot.urdf_xml import check_tree, mimic_table, parse_urdf  # noqa: E402
from test_robot_hostile import BIPED  # noqa: E402 - the hostile tests' toy biped


def _import_ms(module: str, n: int = 5) -> tuple[float, float]:
    code = f"import time; t = time.perf_counter(); import {module}; print(time.perf_counter() - t)"
    ts = [
        float(
            subprocess.run(
                [sys.executable, "-c", code], capture_output=True, text=True, check=True
            ).stdout
        )
        for _ in range(n)
    ]
    return 1e3 * statistics.median(ts), 1e3 * min(ts)


def _cpu_ms(fn, n: int) -> float:
    ts = []
    for _ in range(n):
        t = time.process_time()
        fn()
        ts.append(time.process_time() - t)
    return 1e3 * statistics.median(ts)


def hostile_cases() -> dict[str, str | bytes]:
    doctype = (
        '<?xml version="1.0"?><!DOCTYPE r [<!ENTITY a "aaaaaaaaaa"><!ENTITY b "&a;&a;&a;&a;">]>'
    )
    external = '<?xml version="1.0"?><!DOCTYPE r [<!ENTITY x SYSTEM "file:///etc/hostname">]>'
    arm = '<axis xyz="1 0 0"/>'
    latin = BIPED.replace('<robot name="toy">', '<robot name="toy"><!-- Müller, Genève -->')
    return {
        "entity bomb": BIPED.replace('<?xml version="1.0"?>', doctype).replace(
            '<robot name="toy">', '<robot name="&b;">'
        ),
        "external entity": BIPED.replace('<?xml version="1.0"?>', external).replace(
            '<robot name="toy">', '<robot name="&x;">'
        ),
        "malformed XML": BIPED[:-20],
        "undeclared latin-1": latin.encode("latin-1"),
        "root not <robot>": BIPED.replace("<robot name", "<robto name").replace(
            "</robot>", "</robto>"
        ),
        "kinematic loop": BIPED.replace('<child link="arm"/>', '<child link="lfoot"/>'),
        "joint to unknown link": BIPED.replace('<child link="arm"/>', '<child link="nolink"/>'),
        "self mimic": BIPED.replace(arm, arm + '<mimic joint="rhip_roll"/>'),
        "mimic of unknown joint": BIPED.replace(arm, arm + '<mimic joint="nope"/>'),
        "mimic multiplier 'abc'": BIPED.replace(
            arm, arm + '<mimic joint="lhip" multiplier="abc"/>'
        ),
        "mass without value": BIPED.replace('<mass value="1"/>', "<mass/>", 1),
        "mass NaN": BIPED.replace('<mass value="1"/>', '<mass value="nan"/>', 1),
        "mass negative": BIPED.replace('<mass value="1"/>', '<mass value="-1"/>', 1),
        "inertial origin NaN": BIPED.replace(
            '<origin xyz="0 0 -0.25"/><mass value="2"/>',
            '<origin xyz="0 nan 0"/><mass value="2"/>',
            1,
        ),
        "limit effort 'x'": BIPED.replace('effort="100"', 'effort="x"', 1),
    }


def main() -> None:
    import yourdfpy

    print(f"load average {os.getloadavg()[0]:.2f} ({os.cpu_count()} cores)")
    for m in ("xml.etree.ElementTree", "lxml.etree", "trimesh", "yourdfpy"):
        med, mn = _import_ms(m)
        print(f"import {m:<22} median {med:7.1f} ms, min {mn:7.1f} ms (fresh interpreter, 5 runs)")
    erd = example_robot_data_dir()
    paths = {"humanoid7": urdf_dir() / "humanoid7.urdf"}
    if erd is not None:
        paths["talos_reduced"] = erd / "talos_data/robots/talos_reduced.urdf"
        paths["g1_29dof_rev_1_0"] = erd / "g1_description/urdf/g1_29dof_rev_1_0.urdf"
    for name, p in paths.items():
        text = p.read_text(encoding="utf-8")

        def impctl_parse(text: str = text, name: str = name) -> None:
            root = parse_urdf(text, name)
            check_tree(root, name)
            mimic_table(root, name)
            _urdf_checks.check_inertials(root, name)

        def ydf(p: Path = p, graph: bool = False) -> None:
            yourdfpy.URDF.load(
                str(p),
                build_scene_graph=graph,
                build_collision_scene_graph=False,
                load_meshes=False,
                load_collision_meshes=False,
            )

        print(
            f"{name} ({len(text)} chars): impctl {_cpu_ms(impctl_parse, 50):.2f} ms, yourdfpy "
            f"{_cpu_ms(ydf, 20):.2f} ms, with its scene graph "
            f"{_cpu_ms(lambda: ydf(graph=True), 10):.2f} ms (CPU, median)"
        )
    accepted = raised = 0
    with tempfile.TemporaryDirectory() as tmp:
        for case, body in hostile_cases().items():
            raw = body if isinstance(body, bytes) else body.encode("utf-8")
            path = Path(tmp) / "case.urdf"
            path.write_bytes(raw)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                try:
                    Robot(path)
                    ours = "loads"
                except Exception as exc:  # noqa: BLE001 - the bench reports every outcome
                    ours = f"{type(exc).__name__}: {str(exc).replace(str(path), 'URDF')[:90]}"
                try:
                    u = yourdfpy.URDF.load(
                        io.BytesIO(raw),
                        build_scene_graph=False,
                        build_collision_scene_graph=False,
                        load_meshes=False,
                        load_collision_meshes=False,
                    )
                    theirs = (
                        f"accepted (robot name {u.robot.name[:24]!r}, validate() = {u.validate()})"
                    )
                    accepted += 1
                except Exception as exc:  # noqa: BLE001
                    theirs = f"{type(exc).__name__}: {str(exc)[:80]}"
                    raised += 1
            print(f"- {case}\n    impctl:   {ours}\n    yourdfpy: {theirs}")
    print(f"yourdfpy: {accepted} of {accepted + raised} accepted, {raised} raised")
    print(f"load average {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
