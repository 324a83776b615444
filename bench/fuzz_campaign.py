"""A bad-input and fault campaign against every ``impctl`` subcommand (run on demand).

Usage::

    PYTHONPATH=src nice python bench/fuzz_campaign.py --n 5000 --faults 60 --seed 7 \
        --bound 60 [--log FILE]

Its generators and value pools are written apart from ``tests/cli_fuzz.py`` (the fuzz test's):
numbers at the edges of float64 and of the text ``float()`` accepts (subnormals, 1e308, Unicode
digits, hex floats, 400-digit integers), paths the file system refuses (names over 255 bytes,
paths over 4096, self-referencing symlinks, symlink loops, a FIFO as input, ``/dev/full`` as
output), and hostile files: URDFs (not UTF-8, deeply nested, non-numbers in every numeric
attribute, huge masses, mesh URIs leaving the package), sidecars, scenario files (runner modules
that are not runners, deep nesting, huge values), state files and safe-fall libraries (forged
with a recomputed hash, encrypted or bzip2 members, truncated, bit flips, pickles).

Each invocation runs ``impctl.cli.main(argv)`` in a forked child (impctl imported once) in its
own scratch folder and process group, with an address-space limit. Recorded per run: the exit
code, a Python traceback (and its site: the deepest frame in impctl), a run over ``--bound``
seconds, processes of its group still alive after it exited (orphans), files left after an exit
2 (bad input writes nothing), temporaries left after any exit, and an exit 2 whose stderr is not
exactly one ``impctl:`` line (warnings aside).

The time bound is ``--bound`` for every invocation but the legitimately long ones, whose work
grows with what was asked and is bounded by it (:data:`LONG_RUNS`): a ``sweep peak-torque``
that accepts its factors simulates every Chapter 2-3 swing-up (3 + factors) times.

The fault part runs real processes: ``kill -9`` of a parallel run (its workers must exit),
SIGINT at a random moment of ``safe-fall plan --workers 2`` with faulthandler on (exit 130 in a
few seconds, no ``Fatal Python error``), Ctrl-C of ``robustness``.
"""

from __future__ import annotations

import argparse
import collections
import io
import json
import os
import random
import re
import resource
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

import numpy as np

SRC = Path(__file__).resolve().parents[1] / "src"
sys.path.insert(0, str(SRC))

import impctl.cli  # noqa: E402

# ------------------------------------------------------------------ value pools (new ones)
EDGE_NUMBERS = [
    "1e-308",
    "4.9e-324",
    "-4.9e-324",
    "2.2250738585072014e-308",
    "1.7976931348623157e308",
    "-1.7976931348623157e308",
    "1e300",
    "-1e300",
    "1e-300",
    "Infinity",
    "-Infinity",
    "+nan",
    "NaN",
    "9" * 400,
    "-" + "9" * 30,
    "0x1p3",
    "1__0",
    "١٢",  # Arabic-Indic digits: float() accepts them
    "٣.٥",
    "１２",  # fullwidth digits
    "+0",
    "-0.0",
    "0e0",
    "1e",
    "e5",
    ".",
    "-.",
    " 7 ",
    "7\t",
    "1.5e+3",
    "2**10",
    "1/3",
    "None",
    "null",
    "−1",  # U+2212 minus
    "1e12",
    "-1e12",
    "123456789012",
    "2147483648",
    "-2147483649",
    "18446744073709551616",
    "0.1e1",
    "1E-5",
]
SANE = ["0.5", "1", "2", "3", "5", "10", "20", "0.05", "-3", "-10", "45", "0.25", "100"]


def num(rng: random.Random, sane: list[str] | None = None, p_edge: float = 0.5) -> str:
    """A number: an edge value with probability ``p_edge``, else a sane one."""
    if rng.random() < p_edge:
        return rng.choice(EDGE_NUMBERS)
    return rng.choice(sane or SANE)


BUNDLED = [
    "acrobot",
    "pendubot",
    "pendubot_p2",
    "humanoid7",
    "humanoid7_foot",
    "biped5",
    "biped3_pointfoot",
    "ball_beam",
    "rolling_acrobot",
    "swb_ch6",
]
SCENARIOS = [
    "iot_table_8_1",
    "iot_example_8_2_1",
    "iot_nmp_stable",
    "roa_pendubot_1",
    "roa_ball_beam_2",
    "biped3_no_gait",
    "biped5_gait_one_step",
    "swb_gait",
    "acrobot_xin_kaneda",
    "safe_fall_humanoid7",
]

# ------------------------------------------------------------------ hostile files
TOY = """<?xml version="1.0"?>
<robot name="toy">
  <link name="pelvis"><inertial><mass value="{m}"/><inertia ixx="0.1" iyy="0.1" izz="0.1"
    ixy="0" ixz="0" iyz="0"/></inertial>{vis}</link>
  <link name="lleg"><inertial><origin xyz="0 0 -0.25"/><mass value="2"/><inertia ixx="0.05"
    iyy="0.05" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="lfoot"><inertial><mass value="0.5"/><inertia ixx="0.001" iyy="0.001" izz="0.001"
    ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0.03 0 -0.02"/><geometry>{col}</geometry></collision></link>
  <link name="rleg"><inertial><origin xyz="0 0 -0.25"/><mass value="2"/><inertia ixx="0.05"
    iyy="0.05" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="lhip" type="revolute"><parent link="pelvis"/><child link="lleg"/>
    <origin xyz="0 0.1 0"/><axis xyz="{axis}"/>
    <limit lower="-2" upper="2" effort="{effort}" velocity="10"/></joint>
  <joint name="lknee" type="revolute"><parent link="lleg"/><child link="lfoot"/>
    <origin xyz="0 0 -0.5"/><axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="100" velocity="10"/></joint>
  <joint name="rhip" type="revolute"><parent link="pelvis"/><child link="rleg"/>
    <origin xyz="0 -0.1 0"/><axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="100" velocity="10"/></joint>
</robot>
"""


def _stl(marker: bytes = b"campaign") -> bytes:
    tri = np.array([0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1, 0], "<f4").tobytes()
    return marker.ljust(80, b"#") + (1).to_bytes(4, "little") + tri + b"\0\0"


def hostile_urdf(rng: random.Random, d: Path) -> Path:
    """A URDF (with sometimes a sidecar) in ``d``: mostly hostile, sometimes valid."""
    d.mkdir(parents=True, exist_ok=True)
    fields = {
        "m": "5",
        "vis": "",
        "col": '<box size="0.2 0.1 0.04"/>',
        "axis": "0 1 0",
        "effort": "100",
    }
    kind = rng.choice(
        [
            "valid",
            "number",
            "mass",
            "mesh",
            "encoding",
            "nested",
            "garbage",
            "xxe",
            "empty",
            "nolimit",
            "loop",
            "big",
        ]
    )
    if kind == "number":
        key = rng.choice(["col", "axis", "effort", "vis"])
        bad = rng.choice(["abc", "nan", "1e400", "", "1 2", "-1", "inf", "0x10", "١"])
        if key == "col":
            fields["col"] = rng.choice(
                [
                    f'<cylinder radius="{bad}" length="1"/>',
                    f'<sphere radius="{bad}"/>',
                    f'<box size="{bad}"/>',
                    f'<mesh filename="x.stl" scale="{bad}"/>',
                    "<capsule/>",
                    "",
                ]
            )
        elif key == "vis":
            fields["vis"] = f'<visual><geometry><sphere radius="{bad}"/></geometry></visual>'
        else:
            fields[key] = bad
    elif kind == "mass":
        fields["m"] = rng.choice(["1e12", "1e-12", "0", "1e5", "99999", "1e300", "-0"])
    elif kind == "mesh":
        secret = d.parent / "secret.stl"
        secret.write_bytes(_stl(b"SECRET"))
        uri = rng.choice(
            [
                "package://./secret.stl",
                f"package://{d.parent.name}/secret.stl",
                "../secret.stl",
                str(secret),
                "file://" + str(secret),
                "package://" + "p" * 300 + "/x.stl",
                "meshes/" + "n" * 300 + ".stl",
                "package:///secret.stl",
                "package://../secret.stl",
                "package://pkg/../../secret.stl",
            ]
        )
        where = rng.choice(["vis", "col"])
        geom = f'<mesh filename="{uri}"/>'
        if where == "vis":
            fields["vis"] = f"<visual><geometry>{geom}</geometry></visual>"
        else:
            fields["col"] = geom
    text = TOY.format(**fields)
    p = d / "toy.urdf"
    if kind == "encoding":
        raw = rng.choice(
            [
                text.encode("utf-16"),
                text.replace("toy", "t\xf6y").encode("latin-1"),
                text.encode() + b"\xff\xfe\x80",
                text.replace(
                    '<?xml version="1.0"?>', '<?xml version="1.0" encoding="nope"?>'
                ).encode(),
                text.replace(
                    '<?xml version="1.0"?>', '<?xml version="1.0" encoding="utf-32"?>'
                ).encode(),
            ]
        )
    elif kind == "nested":
        depth = rng.choice([1000, 100_000])
        raw = text.replace("</robot>", "<x>" * depth + "</x>" * depth + "</robot>").encode()
    elif kind == "garbage":
        raw = bytes(rng.getrandbits(8) for _ in range(rng.choice([0, 10, 5000])))
    elif kind == "xxe":
        raw = (
            b'<?xml version="1.0"?><!DOCTYPE r [<!ENTITY x SYSTEM "file:///etc/passwd">]>'
            b'<robot name="&x;"/>'
        )
    elif kind == "empty":
        raw = rng.choice([b"", b"<robot/>", b'<robot name="x"/>', b"<x:robot xmlns:x='u'/>"])
    elif kind == "nolimit":
        raw = text.replace('<limit lower="-2" upper="2" effort="100" velocity="10"/>', "").encode()
    elif kind == "loop":
        raw = text.replace('<child link="lleg"/>', '<child link="pelvis"/>').encode()
    elif kind == "big":
        raw = text.replace("</robot>", "<!--" + "x" * 3_000_000 + "--></robot>").encode()
    else:
        raw = text.encode()
    p.write_bytes(raw)
    if rng.random() < 0.7:
        (d / "toy.toml").write_bytes(hostile_sidecar(rng, d))
    return p


SIDE_GOOD = '[contact]\nlink = "lfoot"\n'


def hostile_sidecar(rng: random.Random, d: Path) -> bytes:
    """Sidecar bytes, mostly hostile."""
    choice = rng.choice(
        [
            "good",
            "good",
            "enc",
            "deep",
            "q0",
            "types",
            "viz",
            "unknown",
            "free",
            "seed",
            "locked",
            "bigint",
        ]
    )
    if choice == "enc":
        return rng.choice(
            [SIDE_GOOD.encode("utf-16"), b'[contact]\nlink = "\xff"\n', b"\x00\x00\x00"]
        )
    if choice == "deep":
        k = rng.choice([100, 60_000])
        return (SIDE_GOOD + "x = " + "[" * k + "]" * k + "\n").encode()
    if choice == "q0":
        vals = ", ".join(
            rng.choice(["1e308", "0", "nan", "inf", '"a"', "1e5", "9e4"]) for _ in range(7)
        )
        return (SIDE_GOOD + f"[safe_fall]\nq0_deg = [{vals}]\nv0_deg_s = [{vals}]\n").encode()
    if choice == "types":
        key = rng.choice(
            ["t_max", "t_detect", "phi_A_deg", "active_angle_halfwidth_deg", "yaw_joint"]
        )
        val = rng.choice(['"x"', "1e308", "-1", "0", "[1]", "true", "nan", "1e-300"])
        return (SIDE_GOOD + f"[safe_fall]\n{key} = {val}\n").encode()
    if choice == "viz":
        val = rng.choice(['"/"', '"../.."', f'"{d.parent}"', "5", '""', '"' + "m" * 300 + '"'])
        return (SIDE_GOOD + f"[viz]\nmesh_dir = {val}\n").encode()
    if choice == "unknown":
        return (SIDE_GOOD + "[nope]\nx = 1\n").encode()
    if choice == "free":
        return b'[root]\njoint = "free_flyer"\n'
    if choice == "seed":
        return (SIDE_GOOD + '[seed]\ncoordinates = ["a"]\nT = [[1e308, "x"]]\nc = "q"\n').encode()
    if choice == "locked":
        return (SIDE_GOOD + '[joints]\nlocked = { lhip = "x" }\npassive = 5\n').encode()
    if choice == "bigint":
        return (SIDE_GOOD + f"[contact]\noffset = [{2**70}, 0, 0]\n").encode()
    return SIDE_GOOD.encode()


RUNNERS = [
    "impctl.runners.roa:run_roa",
    "impctl.runners.iot:run_iot",
    "impctl.runners.gait:run_biped3_no_gait",
    "impctl.__main__:main",
    "impctl.cli:main",
    "impctl.runners.report:summary",
    "impctl._parallel:process_pool",
    "impctl.runners.roa:SCENARIO_PARAMS",
    "impctl.runners.roa:__init__",
    "impctl.runners.iot:run_iot:x",
    "impctl..x:y",
    "impctl.runners.roa:",
    "builtins:eval",
    "impctl.runners." + "a" * 300 + ":f",
]


def hostile_scenario(rng: random.Random, d: Path) -> Path:
    """A scenario file in ``d`` (its name, runner and params hostile)."""
    d.mkdir(parents=True, exist_ok=True)
    runner = rng.choice(RUNNERS)
    lines = []
    if rng.random() < 0.3:
        lines.append(
            f"name = {json.dumps(rng.choice(['../../x', 'n' * 400, 'a/b', '', '.', 'ok']))}"
        )
    lines.append(f"runner = {json.dumps(runner)}")
    lines.append("[params]")
    key = rng.choice(["t_end", "q0", "v0", "num", "den", "delta", "p", "beta_deg", "rows"])
    val = rng.choice(
        [
            "1e-300",
            "1e308",
            "[1e308, 1e308]",
            "nan",
            '"x"',
            "[" * 200 + "]" * 200,
            "[" + ", ".join(["1.0"] * 5000) + "]",
            "{a = {b = {c = 1}}}",
            "2026-01-01",
            "-0.0",
            str(2**64),
        ]
    )
    lines.append(f"{key} = {val}")
    if rng.random() < 0.3:
        lines.append("[expected.x]\nseed = 1e308\nsource = 5\n")
    p = d / rng.choice(["s.toml", "scen.toml", "n" * 250 + ".toml"])
    try:
        p.write_text("\n".join(lines) + "\n", encoding="utf-8")
    except OSError:
        p = d / "s.toml"
        p.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return p


def hostile_state(rng: random.Random, d: Path) -> Path:
    d.mkdir(parents=True, exist_ok=True)
    kind = rng.choice(["json", "toml", "deep", "enc", "big", "fifo", "dir", "ok"])
    if kind == "fifo":
        p = d / "state_fifo.json"
        os.mkfifo(p)
        return p
    if kind == "dir":
        p = d / "state_dir.json"
        p.mkdir()
        return p
    p = d / ("state.toml" if kind == "toml" else "state.json")
    q = [
        rng.choice(["90", "10", "0", "-10", "1e5", "1e308", "NaN", "Infinity", '"x"'])
        for _ in range(6)
    ]
    if kind == "json":
        p.write_text('{"q_deg": [' + ", ".join(q) + '], "v_deg_s": [0, 5, 0, 0, 0, 0]}')
    elif kind == "toml":
        p.write_text("q_deg = [" + ", ".join(q) + "]\nv_deg_s = [0, 5, 0, 0, 0, 0]\n")
    elif kind == "deep":
        p.write_text('{"q_deg": ' + "[" * 100_000 + "]" * 100_000 + "}")
    elif kind == "enc":
        p.write_bytes(b'{"q_deg": [90, 10, 0, -10, 0, 0], "v_deg_s": [0\xff]}')
    elif kind == "big":
        p.write_text('{"q_deg": [' + ", ".join(["1"] * 300_000) + '], "v_deg_s": []}')
    else:
        p.write_text('{"q_deg": [90, 10, 0, -10, 0, 0], "v_deg_s": [0, 5, 0, 0, 0, 0]}')
    return p


def hostile_library(rng: random.Random, d: Path, base: bytes) -> Path:
    """A library file in ``d`` made from ``base`` (a real library's bytes), mostly forged."""
    d.mkdir(parents=True, exist_ok=True)
    p = d / "lib.npz"
    kind = rng.choice(
        [
            "random",
            "truncate",
            "flip",
            "forge",
            "encrypt",
            "bzip2",
            "pickle",
            "extra",
            "fifo",
            "devzero",
            "npy",
            "ok",
        ]
    )
    if kind == "fifo":
        os.mkfifo(p)
        return p
    if kind == "devzero":
        p.symlink_to("/dev/zero")
        return p
    data = base
    if kind == "random":
        data = bytes(rng.getrandbits(8) for _ in range(rng.choice([0, 22, 4096])))
    elif kind == "truncate":
        data = base[: rng.randrange(1, len(base))]
    elif kind == "flip":
        b = bytearray(base)
        for _ in range(rng.choice([1, 8])):
            i = rng.randrange(len(b))
            b[i] ^= 1 << rng.randrange(8)
        data = bytes(b)
    elif kind in ("forge", "encrypt", "bzip2", "pickle", "extra"):
        data = _forge(rng, base, kind)
    elif kind == "npy":
        buf = io.BytesIO()
        np.save(buf, np.zeros(3))
        data = buf.getvalue()
    p.write_bytes(data)
    return p


def _forge(rng: random.Random, base: bytes, kind: str) -> bytes:
    from impctl.safe_fall.library.libfile import digest

    z = zipfile.ZipFile(io.BytesIO(base))
    members = {i.filename: z.read(i) for i in z.infolist()}
    arrays = {n[:-4]: np.load(io.BytesIO(b)) for n, b in members.items() if n != "meta.npy"}
    meta = json.loads(np.load(io.BytesIO(members["meta.npy"])).tobytes())
    floor = meta.get("format") == "impctl-floor-library-1"
    if floor:  # the floor planner's library: its own members and hash
        from impctl.safe_fall.floor.floor_library import _digest as digest  # noqa: F811
    if kind == "forge":
        what = rng.choice(["huge", "nan-meta", "deep-meta", "shape", "index", "planes", "sizes"])
        if what == "huge":
            name = rng.choice(sorted(arrays)) if floor else "qB"
            arrays[name] = np.array(arrays[name], dtype=float)
            arrays[name].flat[0] = rng.choice([1e300, 1e200, -1e308])
        elif floor and what in ("index", "planes", "shape", "sizes"):
            meta[rng.choice(["states", "knots", "rollouts", "timestep"])] = rng.choice(
                [10**30, -1, 1.5, True, 1e-300, "x"]
            )
            meta["sha256"] = digest(arrays, meta)
        elif what == "index":
            arrays["index"] = arrays["index"].copy()
            arrays["index"][0] = rng.choice([-1, 2**62])
        elif what == "sizes":
            meta["n_solutions"] = rng.choice([10**30, -1, 1.5, True])
        elif what == "planes":
            meta["planes"] = {"neighbours": 10**30, "velocity_scale": 1e308}
        elif what == "shape":
            meta["nv"] = 10**6
        if what in ("huge", "index", "planes"):
            meta["sha256"] = digest(arrays, meta)
        text = json.dumps(meta, sort_keys=True)
        if what == "nan-meta":
            text = text[:-1] + ', "x": NaN}'
        elif what == "deep-meta":
            text = text[:-1] + ', "x": ' + "[" * 50_000 + "]" * 50_000 + "}"
        out = io.BytesIO()
        np.save(out, np.frombuffer(text.encode(), np.uint8))
        members = {f"{k}.npy": _npy(v) for k, v in arrays.items()}
        members["meta.npy"] = out.getvalue()
    buf = io.BytesIO()
    method = zipfile.ZIP_BZIP2 if kind == "bzip2" else zipfile.ZIP_DEFLATED
    with zipfile.ZipFile(buf, "w", method) as w:
        for name, b in members.items():
            if kind == "pickle" and name == "tBE.npy":
                pb = io.BytesIO()
                np.save(pb, np.array([object()] * 2, dtype=object), allow_pickle=True)
                b = pb.getvalue()
            w.writestr(name, b)
        if kind == "extra":
            w.writestr("evil.py", b"import os")
    data = bytearray(buf.getvalue())
    if kind == "encrypt":
        for sig, off in ((b"PK\x03\x04", 6), (b"PK\x01\x02", 8)):
            i = data.find(sig)
            while i >= 0:
                data[i + off] |= 1
                i = data.find(sig, i + 4)
    return bytes(data)


def _npy(a: np.ndarray) -> bytes:
    b = io.BytesIO()
    np.save(b, a)
    return b.getvalue()


def out_path(rng: random.Random, d: Path, suffix: str) -> str:
    """An output path: ordinary, or one the file system refuses."""
    d.mkdir(parents=True, exist_ok=True)
    kind = rng.choice(
        [
            "ok",
            "ok",
            "long",
            "longtotal",
            "loop",
            "loop2",
            "full",
            "fifo",
            "underfile",
            "dir",
            "dot",
        ]
    )
    if kind == "long":
        return str(d / ("L" * 300 + suffix))
    if kind == "longtotal":
        return str(d / "/".join(["D" * 200] * 25) / f"x{suffix}")
    if kind == "loop":
        link = d / f"loop{suffix}"
        if not link.is_symlink():
            link.symlink_to(link.name)
        return str(link)
    if kind == "loop2":
        a, b = d / f"la{suffix}", d / f"lb{suffix}"
        if not a.is_symlink():
            a.symlink_to(b.name)
            b.symlink_to(a.name)
        return str(a)
    if kind == "full":
        return "/dev/full"
    if kind == "fifo":
        f = d / f"fifo{suffix}"
        if not f.exists():
            os.mkfifo(f)
        return str(f)
    if kind == "underfile":
        (d / "afile").write_text("x")
        return str(d / "afile" / f"x{suffix}")
    if kind == "dir":
        return str(d)
    if kind == "dot":
        return rng.choice([".", "..", "/", "-"])
    return str(d / f"out{suffix}")


# ------------------------------------------------------------------ command lines
def argv_for(
    rng: random.Random, tmp: Path, base_lib: bytes, families: list[str] | None = None
) -> tuple[str, list[str]]:
    """(family, argv) of one invocation; ``tmp`` is its scratch folder; ``families``
    restricts the draw (default: every family)."""
    fam = rng.choice(
        [
            "robots",
            "inspect",
            "inspect-urdf",
            "run",
            "run-file",
            "reproduce",
            "roa-map",
            "sweep",
            "sf-plan",
            "sf-run",
            "sf-validate",
            "sf-ocp",
            "gait",
            "iot-de",
            "iot-search",
            "robot-init",
            "robustness",
            "sf-floor",
        ]
        if families is None
        else families
    )
    o = tmp / "o"
    if fam == "robots":
        return fam, ["robots"] + (["--json"] if rng.random() < 0.5 else [])
    if fam in ("inspect", "inspect-urdf"):
        robot = rng.choice(BUNDLED) if fam == "inspect" else str(hostile_urdf(rng, tmp / "r"))
        argv = ["inspect", robot]
        n = rng.choice([1, 2, 3, 6, 7])
        if rng.random() < 0.6:
            argv += ["--q"] + [num(rng, p_edge=0.4) for _ in range(n)]
        if rng.random() < 0.6:
            argv += ["--v"] + [num(rng, p_edge=0.4) for _ in range(n)]
        if rng.random() < 0.2:
            argv.append("--free-flyer")
        if rng.random() < 0.3:
            argv.append("--json")
        return fam, argv
    if fam in ("run", "run-file"):
        scen = rng.choice(SCENARIOS) if fam == "run" else str(hostile_scenario(rng, tmp / "s"))
        argv = ["run", scen]
        for _ in range(rng.randint(0, 2)):
            key = rng.choice(["t_end", "q0", "delta", "p", "num", "beta_deg", "x", ""])
            argv += ["--set", f"{key}={rng.choice(EDGE_NUMBERS + ['[' * 3000])}"]
        if fam == "run":  # a bundled scenario's full run is legitimately long: keep one bad
            argv += ["--set", "t_end=" + rng.choice(["-1", "1e9", "0", "nan", "1e-300"])]
        for flag, suf in (("--json", ".json"), ("--plot", ".png"), ("--animate", ".html")):
            if rng.random() < 0.3:
                argv += [flag, out_path(rng, o, suf)]
        if rng.random() < 0.1:
            argv += ["--variant", rng.choice(["nope", "", "x" * 300])]
        return fam, argv
    if fam == "reproduce":
        cheap = ["iot_table_8_1", "iot_example_8_2_1", "biped3_no_gait"]
        names = [rng.choice(cheap + [str(hostile_scenario(rng, tmp / "s")), "nope"])]
        argv = ["reproduce", *names, "--out", out_path(rng, o, "")]
        argv += ["--workers", rng.choice(["0", "-1", "1e3", "x", "99999999999", "1", "1"])]
        argv.append("--no-figures")
        return fam, argv
    if fam == "roa-map":
        argv = ["roa-map", rng.choice(["roa_pendubot_1", "roa_ball_beam_1", "acrobot", "nope"])]
        argv += ["--grid", rng.choice(["0", "-1", "1e3", "x", "100000", "2"])]
        argv += ["--samples", rng.choice(["0", "x", "99999999999"])]
        if rng.random() < 0.5:
            argv += ["--box", ",".join(num(rng) for _ in range(rng.choice([2, 4, 5])))]
        if rng.random() < 0.3:
            argv += ["--t-end", num(rng)]
        if rng.random() < 0.2:
            argv += ["--scheduler", rng.choice(["", "tcp://", "tcp://127.0.0.1:0", "x://y:1"])]
        if rng.random() < 0.3:
            argv += ["--json", out_path(rng, o, ".json")]
        return fam, argv
    if fam == "sweep":
        if rng.random() < 0.5:
            factors = [rng.choice(EDGE_NUMBERS)] + [num(rng) for _ in range(2)]  # never a full run
            argv = ["sweep", "peak-torque", "--factors", ",".join(factors)]
            argv += ["--gain", rng.choice(EDGE_NUMBERS)]
        else:
            argv = ["sweep", "tune", "--trials", rng.choice(["0", "x", "1e9", "99999999999"])]
            argv += ["--refine", num(rng)]
        if rng.random() < 0.3:
            argv += ["--json", out_path(rng, o, ".json")]
        return fam, argv
    if fam == "sf-plan":
        argv = ["safe-fall", "plan", rng.choice(["humanoid7", str(hostile_urdf(rng, tmp / "r"))])]
        c = rng.random()
        if c < 0.4:
            argv += ["--range", num(rng), num(rng), "--step", num(rng, ["1e-308", "0.001", "5"])]
        else:
            argv += ["--change", num(rng)]
        if rng.random() < 0.3:
            argv += ["--region-deg", num(rng), "--region-states", num(rng)]
        bad_samples = ["0", "x", "9999999x9999999", "1x0", "0x16", "99999999", "15"]
        argv += ["--samples", rng.choice(bad_samples if rng.random() < 0.4 else ["4x2", "16"])]
        argv += ["--out", out_path(rng, o, ".npz"), "--workers", "1"]
        if rng.random() < 0.3:
            argv += ["--state", str(hostile_state(rng, tmp / "st"))]
        if rng.random() < 0.2:
            argv += ["--scheduler", rng.choice(["", "tcp://[::1", "tcp://h:99999", "inproc://"])]
        return fam, argv
    if fam == "sf-run":
        robot = rng.choice(["humanoid7", str(hostile_urdf(rng, tmp / "r"))])
        argv = ["safe-fall", "run", robot]
        if rng.random() < 0.6:
            argv += ["--library", str(hostile_library(rng, tmp / "l", base_lib))]
            argv += ["--change", num(rng, ["5", "-5", "20"], 0.3)]
        else:
            argv += ["--change", num(rng), "--samples", rng.choice(["0", "x", "1x0"])]
        if rng.random() < 0.3:
            argv += ["--state", str(hostile_state(rng, tmp / "st"))]
        if rng.random() < 0.3:
            argv += ["--realisation", "high-gain", "--gain", num(rng, ["1e-300", "1e7", "10"])]
        if rng.random() < 0.2:
            argv += ["--within-limits", "--torque-factor", num(rng)]
            argv += ["--impulse-duration", num(rng)]
        if rng.random() < 0.2:
            argv.append("--no-refine")
        for flag, suf in (("--json", ".json"), ("--plot", ".png"), ("--animate", ".html")):
            if rng.random() < 0.2:
                argv += [flag, out_path(rng, o, suf)]
        return fam, argv
    if fam == "sf-validate":
        robot = rng.choice(["humanoid7_foot", "humanoid7", str(hostile_urdf(rng, tmp / "r"))])
        argv = ["safe-fall", "validate", robot, "--change", num(rng, ["5"], 0.4)]
        if rng.random() < 0.5:
            argv += ["--library", str(hostile_library(rng, tmp / "l", base_lib))]
        argv += ["--friction", num(rng, ["0.8"], 0.7)]
        if rng.random() < 0.3:
            argv += ["--sole-lift", num(rng), "--contact-until", num(rng)]
        if rng.random() < 0.3:
            argv += ["--pin-ms", num(rng)]
        for flag, suf in (("--json", ".json"), ("--animate", ".html")):
            if rng.random() < 0.3:
                argv += [flag, out_path(rng, o, suf)]
        return fam, argv
    if fam == "sf-floor":
        robot = rng.choice(["humanoid7_foot", "humanoid7", str(hostile_urdf(rng, tmp / "r"))])
        action = rng.choice(["plan", "run", "validate"])
        argv = ["safe-fall", "floor", action, robot]
        if rng.random() < 0.5:
            argv += ["--friction", num(rng, ["0.8", "0.5"], 0.6)]
        if rng.random() < 0.3:
            argv += ["--state", str(hostile_state(rng, tmp / "st"))]
        if action == "plan":  # a valid build is tiny: one state, a short CEM
            argv += ["--out", out_path(rng, o, ".npz"), "--states", num(rng, ["1"], 0.4)]
            argv += ["--population", num(rng, ["4"], 0.4), "--iterations", num(rng, ["1"], 0.4)]
            argv += ["--knots", num(rng, ["2"], 0.4)]
        else:
            lib = rng.random()
            if lib < 0.6:
                argv += ["--library", str(hostile_library(rng, tmp / "l", _base_floor_library()))]
            elif lib < 0.8:  # a library of the other planner
                argv += ["--library", str(hostile_library(rng, tmp / "l", base_lib))]
            if action == "run":
                argv += ["--change", num(rng, ["0.5", "-0.5"], 0.5)]
                argv += ["--budget", num(rng, ["32"], 0.4)]
                if rng.random() < 0.3:
                    argv += ["--no-refine"]
                for flag, suf in (("--json", ".json"), ("--plot", ".png"), ("--animate", ".html")):
                    if rng.random() < 0.25:
                        argv += [flag, out_path(rng, o, suf)]
            else:
                argv += ["--falls", num(rng, ["1"], 0.5)]
                if rng.random() < 0.3:
                    argv += ["--json", out_path(rng, o, ".json")]
        if rng.random() < 0.2:
            argv += ["--rng-seed", num(rng, ["0"], 0.6)]
        return fam, argv
    if fam == "sf-ocp":
        argv = ["safe-fall", "ocp", rng.choice(["humanoid7", "nope"]), "--change", num(rng)]
        # a valid OCP solve is minutes of honest work, not an edge value: one bad element
        argv += ["--solver", rng.choice(["nope", "", "SLSQP", "crocoddyl"])]
        if rng.random() < 0.3:
            argv += ["--state", str(hostile_state(rng, tmp / "st"))]
        return fam, argv
    if fam == "gait":
        argv = ["gait", "design", rng.choice(["biped5", "swb_ch6", "biped3_pointfoot", "acrobot"])]
        for opt in rng.sample(
            ["--beta-deg", "--a2", "--a3", "--C", "--cv", "--A", "--sdot-deg"], 2
        ):
            argv += [opt, num(rng, p_edge=0.6)]
        if rng.random() < 0.2:
            argv += ["--json", out_path(rng, o, ".json")]
        return fam, argv
    if fam in ("iot-de", "iot-search"):
        nums = [num(rng, ["1", "2", "-1", "0.5"], 0.3) for _ in range(rng.randint(1, 2))]
        dens = [num(rng, ["1", "3", "2", "-2", "0"], 0.3) for _ in range(rng.randint(2, 4))]
        argv = ["iot", fam[4:], "--num", *nums, "--den", *dens]
        if fam == "iot-de":
            argv += ["--delta", num(rng, ["0.1", "1", "50", "900"], 0.5)]
            argv += ["--p", num(rng, ["0.5", "0.1", "0.9"], 0.4)]
        else:
            argv += ["--delta-n", rng.choice(["0", "2", "-1", "1e3", "99999999999", "3", "2"])]
            argv += ["--p-n", rng.choice(["0", "2", "x", "3"])]
            argv += ["--delta-min", num(rng), "--delta-max", num(rng)]
        if rng.random() < 0.2:
            argv += ["--json", out_path(rng, o, ".json")]
        return fam, argv
    if fam == "robot-init":
        urdf = str(hostile_urdf(rng, tmp / "r"))
        argv = ["robot", "init", urdf, "--stance", rng.choice(["lfoot", "nope", "", "x" * 300])]
        if rng.random() < 0.5:
            argv += ["--active", rng.choice(["lhip", "lhip,lhip", ",,", "rhip,lknee", "nope"])]
        if rng.random() < 0.4:
            argv += ["--offset", ",".join(num(rng) for _ in range(rng.choice([2, 3, 4])))]
        argv += ["--out", out_path(rng, o, "")]
        if rng.random() < 0.3:
            argv += ["--name", rng.choice(["", "../x", "n" * 300, ".h", "ok"])]
        return fam, argv
    argv = ["robustness", rng.choice(["acrobot_xin_kaneda", "nope", "all", ""])]
    argv += ["--runs", rng.choice(["0", "-1", "x", "1e9", "9999999999", "100001"])]
    if rng.random() < 0.5:
        argv += ["--periods", rng.choice(["", "0", "nan", "1e-300", "1e308", ",", "1," * 100])]
    if rng.random() < 0.4:
        argv += ["--workers", rng.choice(["0", "-1", "x", "99999999999999"])]
    if rng.random() < 0.3:
        argv += ["--scheduler", rng.choice(["", "tcp://127.0.0.1:1", "tcp://a b:1", "inproc://"])]
    for flag, suf in (("--json", ".json"), ("--markdown", ".md")):
        if rng.random() < 0.3:
            argv += [flag, out_path(rng, o, suf)]
    return fam, argv


# ------------------------------------------------------------------ running one invocation
#: Progress lines a run writes to stderr before it fails (``library [###...] 8/8 ...``).
PROGRESS = re.compile(r"^(\r?\S+ \[[#. -]*\]|robustness: \d+/\d+ runs|ROA map: \d+/\d+)")
TEMP_NAMES = re.compile(r"^\..*\.tmp$|^\.robot-init-|^impctl-")


def _snapshot(d: Path) -> set[str]:
    out = set()
    for root, dirs, files in os.walk(d, followlinks=False):
        for n in dirs + files:
            out.add(os.path.relpath(os.path.join(root, n), d))
    return out


def _group_alive(pgid: int) -> list[int]:
    alive = []
    for e in os.listdir("/proc"):
        if not e.isdigit():
            continue
        try:
            fields = Path(f"/proc/{e}/stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[2]) == pgid and fields[0] != "Z":
            alive.append(int(e))
    return alive


#: Invocations whose accepted form is a long, bounded run, with their time bound [s] per unit
#: of work: ``sweep peak-torque`` runs the five swing-ups of Chs. 2-3 (20 s each) once
#: ideal, once high-gain, once uncapped and once per factor (about 5 s each on a busy core).
LONG_RUNS = {("sweep", "peak-torque"): 5.0 * 5}


def bound_for(argv: list[str], bound: float) -> float:
    """The time bound of one invocation: ``bound``, or a long run's bound for its work."""
    per_unit = LONG_RUNS.get(tuple(argv[:2]))
    if per_unit is None:
        return bound
    factors = argv[argv.index("--factors") + 1].count(",") + 1 if "--factors" in argv else 4
    return max(bound, per_unit * (3 + factors))


def run_one(argv: list[str], tmp: Path, bound: float) -> dict:
    before = _snapshot(tmp)
    out, err = tmp.parent / f"{tmp.name}.stdout", tmp.parent / f"{tmp.name}.stderr"
    t0 = time.perf_counter()
    pid = os.fork()
    if pid == 0:  # child
        code = 99
        try:
            os.setpgid(0, 0)
            os.chdir(tmp)
            resource.setrlimit(resource.RLIMIT_AS, (6 << 30, 6 << 30))
            fo = os.open(out, os.O_WRONLY | os.O_CREAT | os.O_TRUNC)
            fe = os.open(err, os.O_WRONLY | os.O_CREAT | os.O_TRUNC)
            os.dup2(fo, 1)
            os.dup2(fe, 2)
            sys.stdin = open(os.devnull)  # noqa: SIM115
            code = impctl.cli.main(argv)
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else 1
        except BaseException:  # noqa: BLE001 - the traceback is what is counted
            import traceback

            traceback.print_exc()
            code = 1
        finally:
            try:
                sys.stdout.flush()
                sys.stderr.flush()
            finally:
                os._exit(code if isinstance(code, int) else 1)
    over = False
    while True:
        wpid, status = os.waitpid(pid, os.WNOHANG)
        if wpid:
            break
        if time.perf_counter() - t0 > bound:
            over = True
            try:
                os.killpg(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            os.waitpid(pid, 0)
            status = 9 << 8
            break
        time.sleep(0.003)
    seconds = time.perf_counter() - t0
    orphans = [] if over else _group_alive(pid)
    if orphans:
        time.sleep(1.0)  # a parent-death watch takes up to 0.2 s
        orphans = _group_alive(pid)
    try:
        os.killpg(pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass
    code = os.waitstatus_to_exitcode(status) if not over else None
    stderr = err.read_text(errors="replace")
    stdout = out.read_text(errors="replace")
    tb = "Traceback (most recent call last)" in stderr or "Fatal Python error" in stderr
    site = None
    if tb:
        frames = re.findall(r'File "([^"]+)", line (\d+), in (\S+)', stderr)
        mine = [f for f in frames if "/impctl/" in f[0]] or frames
        last = [ln for ln in stderr.strip().splitlines() if ln and not ln.startswith(" ")]
        if mine:
            f, line, fn = mine[-1]
            site = f"{Path(f).name}:{line} {fn}: {(last[-1] if last else '')[:90]}"
        else:
            site = (last[-1] if last else "?")[:120]
    after = _snapshot(tmp)
    new = sorted(after - before)
    left = new if code == 2 else []
    temps = [n for n in new if TEMP_NAMES.match(Path(n).name)]
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    not_warn = [
        ln for ln in lines if not ln.startswith("impctl: warning:") and not PROGRESS.match(ln)
    ]
    bad_line = (
        code == 2 and not tb and not (len(not_warn) == 1 and not_warn[0].startswith("impctl: "))
    )
    nan_ok = code == 0 and bool(re.search(r"\bnan\b", stdout, re.I))
    return {
        "argv": [a[:200] for a in argv],
        "code": code,
        "over_bound": over,
        "traceback": tb,
        "site": site,
        "left_after_exit2": left,
        "temporaries": temps,
        "orphans": orphans,
        "not_one_line": bad_line,
        "nan_on_exit0": nan_ok,
        "seconds": round(seconds, 3),
        "stderr_tail": "\n".join(lines[-3:])[:400],
    }


# ------------------------------------------------------------------ faults (real processes)
def _spawn(argv: list[str], cwd: Path) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=str(SRC), PYTHONFAULTHANDLER="1")
    return subprocess.Popen(
        [sys.executable, "-m", "impctl", *argv],
        cwd=cwd,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
        # SIGINT at its default, as under a terminal: a campaign started in the background
        # inherits it ignored, and its Ctrl-C faults would then test nothing
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )


def _children(pid: int) -> list[int]:
    kids = []
    for e in os.listdir("/proc"):
        if e.isdigit():
            try:
                fields = Path(f"/proc/{e}/stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid and fields[0] != "Z":
                kids.append(int(e))
    return kids


def _alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


PARALLEL = {
    "reproduce": lambda d: [
        "reproduce",
        "acrobot_swingup_rest_to_rest",
        "pendubot_p2_swingup",
        "--out",
        str(d / "rep"),
        "--workers",
        "2",
        "--no-figures",
    ],
    "robustness": lambda d: ["robustness", "acrobot_xin_kaneda", "--runs", "40", "--workers", "2"],
    "plan": lambda d: [
        "safe-fall",
        "plan",
        "humanoid7",
        "--change",
        "5",
        "--samples",
        "512x16",
        "--workers",
        "2",
        "--out",
        str(d / "lib.npz"),
    ],
    "roa-map": lambda d: ["roa-map", "roa_pendubot_1", "--grid", "12", "--workers", "2"],
}


def fault_one(rng: random.Random, kind: str, tmp: Path) -> dict:
    """One fault run: ``kill9-<study>`` or ``sigint-<study>``."""
    action, study = kind.split("-", 1)
    early = action == "sigintearly"  # at any moment from the start (imports included)
    proc = _spawn(PARALLEL[study](tmp), tmp)
    t_start = time.monotonic()
    kids: list[int] = []
    if early:
        time.sleep(rng.uniform(0.0, 8.0))
    while not early and time.monotonic() - t_start < 120:
        kids = _children(proc.pid)
        if len(kids) >= 2 or proc.poll() is not None:
            break
        time.sleep(0.1)
    if not early:
        time.sleep(rng.uniform(0.0, 4.0))
    kids = sorted(set(kids) | set(_children(proc.pid)))
    rec: dict = {"fault": kind, "workers_seen": len(kids)}
    if proc.poll() is not None:
        rec.update(code=proc.returncode, note="finished before the fault")
        return rec
    t0 = time.monotonic()
    if action == "kill9":
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(10)
        while any(_alive(k) for k in kids) and time.monotonic() - t0 < 5:
            time.sleep(0.1)
        rec["orphans"] = [k for k in kids if _alive(k)]
        rec["code"] = proc.returncode
    else:
        os.killpg(proc.pid, signal.SIGINT)
        try:
            _, err = proc.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            os.kill(proc.pid, signal.SIGABRT)  # faulthandler dumps every thread's stack
            try:
                _, err = proc.communicate(timeout=5)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                _, err = proc.communicate()
            rec["over_bound"] = True
            rec["stacks"] = err[-6000:]
        rec["seconds_to_exit"] = round(time.monotonic() - t0, 2)
        rec["code"] = proc.returncode
        rec["fatal"] = "Fatal Python error" in err or proc.returncode == -signal.SIGSEGV
        rec["traceback"] = "Traceback" in err
        rec["stderr_tail"] = err.strip()[-600:]
        time.sleep(0.5)
        rec["orphans"] = [k for k in kids if _alive(k)]
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    for k in rec.get("orphans", []):
        try:
            os.kill(k, signal.SIGKILL)
        except ProcessLookupError:
            pass
    return rec


# ------------------------------------------------------------------ main
def _base_library(root: Path) -> bytes:
    p = root / "base.npz"
    code = subprocess.call(
        [
            sys.executable,
            "-m",
            "impctl",
            "safe-fall",
            "plan",
            "humanoid7",
            "--change",
            "5",
            "--samples",
            "8x2",
            "--workers",
            "1",
            "--out",
            str(p),
        ],
        env=dict(os.environ, PYTHONPATH=str(SRC)),
        stdout=subprocess.DEVNULL,
    )
    if code != 0:
        raise SystemExit(f"cannot build the base library (exit {code})")
    return p.read_bytes()


_BASE_FLOOR: dict[str, bytes] = {}


def _base_floor_library() -> bytes:
    """A real (tiny) floor library's bytes, built on first use in the campaign's root."""
    if "lib" not in _BASE_FLOOR:
        p = Path(os.environ["XDG_CACHE_HOME"]).parent / "base_floor.npz"
        argv = ["safe-fall", "floor", "plan", "humanoid7_foot", "--states", "1"]
        argv += ["--population", "4", "--iterations", "1", "--knots", "2", "--out", str(p)]
        code = subprocess.call(
            [sys.executable, "-m", "impctl", *argv],
            env=dict(os.environ, PYTHONPATH=str(SRC)),
            stdout=subprocess.DEVNULL,
        )
        if code != 0:
            raise SystemExit(f"cannot build the base floor library (exit {code})")
        _BASE_FLOOR["lib"] = p.read_bytes()
    return _BASE_FLOOR["lib"]


def _preload() -> None:
    """Import every impctl module (and what they import) once, so a forked run starts warm."""
    import importlib
    import pkgutil

    import impctl

    impctl.cli.build_parser()
    for m in pkgutil.walk_packages(impctl.__path__, "impctl."):
        if m.name.endswith("__main__"):
            continue
        try:
            importlib.import_module(m.name)
        except Exception:  # noqa: BLE001 - an optional extra that is not installed
            pass


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=500, help="in-process invocations")
    ap.add_argument("--faults", type=int, default=0, help="fault runs (real processes)")
    ap.add_argument(
        "--family",
        action="append",
        help="draw only from this family of invocations (repeatable; e.g. sf-floor)",
    )
    ap.add_argument("--bound", type=float, default=60.0, help="time bound per invocation [s]")
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument(
        "--fault-kind",
        default=None,
        help="run only this fault (e.g. sigint-plan: the SIGSEGV hunt) instead of the cycle",
    )
    ap.add_argument("--log", type=Path, help="one JSON record per line")
    args = ap.parse_args()
    root = Path(tempfile.mkdtemp(prefix="impctl-campaign-"))
    os.environ["XDG_CACHE_HOME"] = str(root / "cache")  # default libraries built there
    rng = random.Random(args.seed)
    log = args.log.open("w") if args.log else None
    codes: collections.Counter[str] = collections.Counter()
    fam_codes: dict[str, collections.Counter[str]] = collections.defaultdict(collections.Counter)
    sites: collections.Counter[str] = collections.Counter()
    flags: collections.Counter[str] = collections.Counter()
    examples: dict[str, list[str]] = collections.defaultdict(list)
    t_start = time.perf_counter()
    try:
        base = _base_library(root)
        _preload()  # import every impctl module once, before forking
        for i in range(args.n):
            case = root / f"case{i % 2}"
            shutil.rmtree(case, ignore_errors=True)
            case.mkdir()
            fam, argv = argv_for(rng, case, base, args.family)
            rec = run_one(argv, case, bound_for(argv, args.bound))
            rec["family"] = fam
            key = "over-bound" if rec["over_bound"] else str(rec["code"])
            codes[key] += 1
            fam_codes[fam][key] += 1
            for flag in (
                "traceback",
                "over_bound",
                "orphans",
                "left_after_exit2",
                "temporaries",
                "not_one_line",
                "nan_on_exit0",
            ):
                if rec[flag]:
                    flags[flag] += 1
                    if len(examples[flag]) < 6:
                        examples[flag].append(" ".join(rec["argv"])[:300])
            if rec["site"]:
                sites[rec["site"]] += 1
            if log:
                log.write(json.dumps(rec) + "\n")
                log.flush()
            if (i + 1) % 250 == 0:
                sys.stderr.write(f"[{i + 1}/{args.n}] {dict(codes)} {dict(flags)}\n")
                sys.stderr.flush()
        kinds = [f"{a}-{s}" for a in ("kill9", "sigint") for s in PARALLEL]
        faults = []
        for j in range(args.faults):
            kind = args.fault_kind or ("sigint-plan" if j % 3 == 2 else kinds[j % len(kinds)])
            case = root / "fault"
            shutil.rmtree(case, ignore_errors=True)
            case.mkdir()
            rec = fault_one(rng, kind, case)
            faults.append(rec)
            if log:
                log.write(json.dumps(rec) + "\n")
                log.flush()
            sys.stderr.write(f"fault {j + 1}/{args.faults}: {json.dumps(rec)[:300]}\n")
    finally:
        shutil.rmtree(root, ignore_errors=True)
    wall = time.perf_counter() - t_start
    print(f"{args.n} invocations + {args.faults} fault runs in {wall:.0f} s (seed {args.seed})")
    print("exit codes:", dict(sorted(codes.items())))
    for fam in sorted(fam_codes):
        print(f"  {fam:14s} {dict(sorted(fam_codes[fam].items()))}")
    print("findings:", dict(flags) or "none")
    for flag, ex in examples.items():
        print(f"  {flag}:")
        for e in ex:
            print(f"    {e}")
    print(f"traceback sites: {len(sites)}")
    for s, k in sites.most_common():
        print(f"  {k:5d}  {s}")
    if args.faults:
        bad = [
            f
            for f in faults
            if f.get("orphans")
            or f.get("fatal")
            or f.get("traceback")
            or f.get("over_bound")
            or (f["fault"].startswith("sigint") and "note" not in f and f.get("code") != 130)
        ]
        slow = [f.get("seconds_to_exit", 0) for f in faults if "seconds_to_exit" in f]
        print(
            f"faults: {len(faults)} runs, {len(bad)} failing; Ctrl-C to exit max "
            f"{max(slow, default=0):.1f} s"
        )
        for f in bad:
            print(f"  {json.dumps(f)[:500]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
