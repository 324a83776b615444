"""Hostile inputs the project's own fuzz lists did not name: each class refused in one line.

Every test runs the command line in-process (``impctl.cli.main``) on files in a temporary folder
and checks the one ``impctl:`` line, the exit status, and that nothing was written.
"""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from impctl.cli import main


def _run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


#: Progress lines a run writes to stderr before it fails (not messages).
_PROGRESS = re.compile(r"^(\S+ \[[#. -]*\]|robustness: \d+/\d+ runs|ROA map: \d+/\d+)")


def _one_line(err: str) -> str:
    lines = [
        ln
        for ln in err.replace("\r", "\n").splitlines()
        if ln.strip() and not ln.startswith("impctl: warning:") and not _PROGRESS.match(ln)
    ]
    assert len(lines) == 1, err
    assert lines[0].startswith("impctl: "), err
    assert "Traceback" not in err
    return lines[0]


# --- scenario runners are checked before anything is imported ------------------------------


@pytest.mark.parametrize(
    "runner",
    ["impctl.__main__:main", "impctl.cli:main", "impctl.runners.report:write_report", "impctl.x:y"],
)
def test_runner_module_is_checked_before_import(
    runner: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    mod = runner.partition(":")[0]
    sys.modules.pop("impctl.__main__", None)
    f = tmp_path / "s.toml"
    f.write_text(f'runner = "{runner}"\n[params]\nx = 1\n', encoding="utf-8")
    code, _out, err = _run(["run", str(f)], capsys)
    assert code == 2
    line = _one_line(err)
    assert "is not a runner module" in line and "impctl.runners.roa" in line
    if mod == "impctl.__main__":
        assert "impctl.__main__" not in sys.modules  # never imported (it re-enters the CLI)


# --- exit 2 writes nothing ------------------------------------------------------------------


def test_json_is_not_written_when_animate_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out"
    out.mkdir()
    argv = ["run", "iot_table_8_1", "--json", str(out / "a.json"), "--animate", str(out / "b.html")]
    code, _out, err = _run(argv, capsys)
    assert code == 2
    assert "has no animation" in _one_line(err)
    assert list(out.iterdir()) == []


# --- library files: the loader refuses every forged header or metadata in one line ----------


def _library_members(n: int = 3, nv: int = 6, na: int = 3, big: float = 0.0) -> dict[str, Any]:
    rng = np.random.default_rng(0)
    arrays = {k: rng.normal(size=(n, nv)) for k in ("qB", "vB", "qE", "vE")}
    arrays["vC"] = rng.normal(size=(n, na))
    arrays["index"] = np.arange(n)
    arrays["tBE"] = rng.uniform(0.1, 0.4, n)
    arrays["psiE"] = np.full(n, 5.0)
    if big:
        arrays["qB"][0, 0] = big
    return arrays


def _write_library(path: Path, arrays: dict[str, Any], meta_bytes: bytes | None = None) -> None:
    """A library zip; ``meta_bytes`` replaces the metadata written by the library writer."""
    import io
    import zipfile

    from impctl.safe_fall.library.libfile import write_library_file

    buf = io.BytesIO()
    write_library_file(buf, arrays, {"robot": "x"})
    if meta_bytes is None:
        path.write_bytes(buf.getvalue())
        return
    src = zipfile.ZipFile(io.BytesIO(buf.getvalue()))
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        for info in src.infolist():
            data = src.read(info)
            if info.filename == "meta.npy":
                out = io.BytesIO()
                np.save(out, np.frombuffer(meta_bytes, dtype=np.uint8))
                data = out.getvalue()
            z.writestr(info.filename, data)


def _encrypted_flag(path: Path) -> None:
    data = bytearray(path.read_bytes())
    # set bit 0 of the general-purpose flags in every local and central header
    for sig, off in ((b"PK\x03\x04", 6), (b"PK\x01\x02", 8)):
        i = data.find(sig)
        while i >= 0:
            data[i + off] |= 0x1
            i = data.find(sig, i + 4)
    path.write_bytes(bytes(data))


def _meta_of(arrays: dict[str, Any]) -> dict[str, Any]:
    import io
    import zipfile

    from impctl.safe_fall.library.libfile import write_library_file

    buf = io.BytesIO()
    write_library_file(buf, arrays, {"robot": "x"})
    raw = np.load(io.BytesIO(zipfile.ZipFile(buf).read("meta.npy")))
    return json.loads(raw.tobytes())


@pytest.mark.parametrize(
    "forgery",
    ["encrypted", "deep", "nan-size", "inf-size", "huge-size", "bool-size", "huge-values"],
)
def test_forged_library_files_are_one_line_library_errors(forgery: str, tmp_path: Path) -> None:
    from impctl.errors import LibraryError
    from impctl.safe_fall.library.libfile import digest, read_library_file

    p = tmp_path / "lib.npz"
    arrays = _library_members(big=1e300 if forgery == "huge-values" else 0.0)
    meta = _meta_of(arrays)
    raw: bytes | None = None
    if forgery == "deep":
        raw = json.dumps(meta)[:-1].encode() + b', "x": ' + b"[" * 100_000 + b"]" * 100_000 + b"}"
    elif forgery in ("nan-size", "inf-size", "huge-size", "bool-size"):
        value = (
            {"nan-size": "NaN", "inf-size": "Infinity", "huge-size": "1" + "0" * 30}[forgery]
            if forgery != "bool-size"
            else "true"
        )
        text = json.dumps(meta).replace(f'"nv": {meta["nv"]}', f'"nv": {value}')
        raw = text.encode()
    elif forgery == "huge-values":  # the hash recomputed by the forger
        meta["sha256"] = digest(
            {
                k: np.ascontiguousarray(v, dtype="<i8" if k == "index" else "<f8")
                for k, v in arrays.items()
            },
            meta,
        )
        raw = json.dumps(meta, sort_keys=True).encode()
    _write_library(p, arrays, raw)
    if forgery == "encrypted":
        _encrypted_flag(p)
    with pytest.raises(LibraryError) as info:
        read_library_file(p)
    assert "\n" not in str(info.value)


# --- sidecars and URDFs: one decoder, numbers checked once, urdfdom's lines captured --------


def _toy(tmp: Path, urdf_edit: tuple[str, str] | None = None, side: str | bytes | None = None):
    from test_robot_hostile import BIPED

    text = BIPED if urdf_edit is None else BIPED.replace(*urdf_edit)
    assert urdf_edit is None or text != BIPED
    p = tmp / "toy.urdf"
    p.write_text(text, encoding="utf-8")
    if side is not None:
        s = tmp / "toy.toml"
        s.write_bytes(side if isinstance(side, bytes) else side.encode())
    return p


@pytest.mark.parametrize(
    ("side", "match"),
    [
        (b'[contact]\nlink = "lfoot\xff\xfe"\n', "not UTF-8"),
        ("x = " + "[" * 50_000 + "]" * 50_000 + "\n", "nested too deeply"),
        ('[contact]\nlink = "lfoot"\n[safe_fall]\nq0_deg = [1e308, 0, 0, 0, 0, 0, 0]\n', "±"),
        ('[contact]\nlink = "lfoot"\n[safe_fall]\nq0_deg = ["a", 0]\n', "list of numbers"),
        ('[contact]\nlink = "lfoot"\n[safe_fall]\nt_max = "x"\n', "t_max must be a number"),
        ('[contact]\nlink = "lfoot"\n[safe_fall]\nt_detect = 1e300\n', "t_detect must be"),
    ],
)
def test_hostile_sidecars_are_one_line(
    side: str | bytes, match: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    urdf = _toy(tmp_path, side=side)
    code, _out, err = _run(["safe-fall", "run", str(urdf), "--change", "5"], capsys)
    line = _one_line(err)
    assert code == 2 and match in line, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["toy.toml", "toy.urdf"]


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (('<box size="0.2 0.1 0.04"/>', '<cylinder radius="abc" length="1"/>'), "radius='abc'"),
        (('<box size="0.2 0.1 0.04"/>', '<sphere radius="-1"/>'), "≥ 0"),
        (('<box size="0.2 0.1 0.04"/>', '<box size="1 2"/>'), "three finite numbers"),
        (('<axis xyz="1 0 0"/>', '<axis xyz="1 0 nan"/>'), "axis"),
        (('effort="100" velocity="10"/></joint>', 'effort="x" velocity="10"/></joint>'), "effort"),
        (('<mass value="5"/>', '<mass value="1e12"/>'), "at most"),
    ],
)
def test_non_numbers_in_a_urdf_are_one_line_everywhere(
    edit: tuple[str, str], match: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    urdf = _toy(tmp_path, edit, side='[contact]\nlink = "lfoot"\n')
    for argv in (
        ["inspect", str(urdf)],
        ["robot", "init", str(urdf), "--stance", "lfoot", "--out", str(tmp_path / "out")],
    ):
        code, _out, err = _run(argv, capsys)
        assert code == 2, (argv, err)
        assert match in _one_line(err), err
    assert not (tmp_path / "out").exists()


def test_urdfdom_error_lines_are_captured_into_the_one_line(
    tmp_path: Path, capfd: pytest.CaptureFixture[str]
) -> None:
    """urdfdom prints ``Error:`` on the C++ stderr; impctl's one line quotes it instead."""
    p = tmp_path / "nolimit.urdf"
    p.write_text(
        '<robot name="x"><link name="a"/><link name="b"/><joint name="j" type="revolute">'
        '<parent link="a"/><child link="b"/><axis xyz="0 1 0"/></joint></robot>',
        encoding="utf-8",
    )
    for argv in (
        ["inspect", str(p)],
        ["robot", "init", str(p), "--stance", "b", "--active", "j", "--out", str(tmp_path / "o")],
    ):
        code = main(argv)
        err = capfd.readouterr().err
        lines = [ln for ln in err.splitlines() if ln.strip()]
        assert code == 2 and len(lines) == 1 and lines[0].startswith("impctl: "), err
        assert "does not specify limits" in lines[0] or "cannot build" in lines[0], err


# --- numbers at the edges: every numeric option bounded; overflow refused in one line --------


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (["inspect", "acrobot", "--v", "1e308", "0"], "finite number"),
        (["inspect", "acrobot", "--q", "nan", "0"], "finite number"),
        (
            ["iot", "de", "--num", "1", "--den", "1", "2", "--delta", "1e300", "--p", "0.5"],
            "--delta",
        ),
        (
            ["iot", "de", "--num", "1", "--den", "1", "-50", "--delta", "900", "--p", "0.5"],
            "overflows",
        ),
        (
            [
                "safe-fall",
                "run",
                "humanoid7",
                "--change",
                "5",
                "--within-limits",
                "--torque-factor",
                "1e308",
            ],
            "--torque-factor",
        ),
        (
            [
                "safe-fall",
                "run",
                "humanoid7",
                "--change",
                "5",
                "--realisation",
                "high-gain",
                "--gain",
                "1e-300",
            ],
            "high-gain k must be in",
        ),
        (["safe-fall", "plan", "humanoid7", "--change", "5", "--samples", "0"], "at least 16"),
        (
            ["safe-fall", "plan", "humanoid7", "--range", "-5", "5", "--step", "1e-308"],
            "more than 360 built directions",
        ),
        (
            [
                "safe-fall",
                "plan",
                "humanoid7",
                "--range",
                "-5",
                "5",
                "--step",
                "1e-308",
                "--region-deg",
                "1",
            ],
            "more than 360 built directions",
        ),
        (["gait", "design", "biped5", "--beta-deg", "1e308"], "finite number"),
    ],
)
def test_numbers_at_the_edges_are_one_line(
    argv: list[str], match: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    if argv[:2] == ["safe-fall", "plan"]:
        argv = [*argv, "--out", str(tmp_path / "lib.npz"), "--workers", "1"]
    code, _out, err = _run(argv, capsys)
    assert code == 2 and match in _one_line(err), err
    assert list(tmp_path.iterdir()) == []


def test_a_sidecar_seed_map_of_strings_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    urdf = _toy(tmp_path, side='[contact]\nlink = "lfoot"\n[seed]\nT = [[1e308, "x"]]\n')
    code, _out, err = _run(["inspect", str(urdf)], capsys)
    assert code == 2 and "[seed] T must be" in _one_line(err)


def test_no_refine_outside_its_tolerance_is_a_failed_check(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    lib = tmp_path / "lib.npz"
    plan = ["safe-fall", "plan", "humanoid7", "--change", "5", "--samples", "4x2"]
    assert main([*plan, "--workers", "1", "--out", str(lib)]) == 0
    capsys.readouterr()
    run = ["safe-fall", "run", "humanoid7", "--library", str(lib), "--no-refine"]
    code, out, err = _run([*run, "--tolerance", "0.001"], capsys)
    assert code == 1, err
    assert "beyond --tolerance 0.001 deg" in _one_line(err)
    assert "two impulse sets" in out  # the answer is still reported


# --- several outputs: all or nothing ---------------------------------------------------------


def test_outputs_are_written_all_or_nothing(tmp_path: Path) -> None:
    import errno

    from impctl._output_batch import write_outputs
    from impctl.errors import OutputPathError

    def ok(p: Path) -> None:
        p.write_text("{}")

    def full(p: Path) -> None:
        raise OSError(errno.ENOSPC, "No space left on device")

    outs = [(tmp_path / "a.json", ok, "--json"), (tmp_path / "new" / "b.html", full, "--animate")]
    with pytest.raises(OutputPathError, match="No space left"):
        write_outputs(outs)
    assert list(tmp_path.iterdir()) == []  # no JSON, no temporary, no created folder
    with pytest.raises(OutputPathError, match="No space left"):
        write_outputs([(tmp_path / "a.json", ok, "--json"), ("/dev/full", ok, "--animate")])
    assert list(tmp_path.iterdir()) == []
    assert write_outputs([(tmp_path / "a.json", ok, "--json"), (None, full, "--plot")]) == [
        tmp_path / "a.json"
    ]
    assert (tmp_path / "a.json").read_text() == "{}"


@pytest.mark.parametrize("bad", ["loop", "long"])
def test_outputs_refused_before_the_run(
    bad: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A self-referencing symlink or a name over 255 bytes as --animate/--markdown: one line."""
    if bad == "loop":
        target = tmp_path / "loop.html"
        target.symlink_to("loop.html")
    else:
        target = tmp_path / ("n" * 300 + ".html")
    for argv in (
        ["run", "iot_table_8_1", "--json", str(tmp_path / "a.json"), "--animate", str(target)],
        [
            "robustness",
            "acrobot_xin_kaneda",
            "--runs",
            "1",
            "--periods",
            "5",
            "--markdown",
            str(target),
        ],
    ):
        code, _out, err = _run(argv, capsys)
        assert code == 2, err
        _one_line(err)
    assert sorted(p.name for p in tmp_path.iterdir()) == (["loop.html"] if bad == "loop" else [])


@pytest.mark.parametrize(
    "text", ["", "not xml", "<robot>" + "<x>" * 5000 + "</x>" * 5000 + "</robot>"]
)
def test_free_flyer_urdfs_get_the_checks_of_every_urdf(
    text: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    p = tmp_path / "r.urdf"
    p.write_text(text, encoding="utf-8")
    code, _out, err = _run(["inspect", str(p), "--free-flyer"], capsys)
    assert code == 2
    _one_line(err)


def test_a_report_folder_longer_than_the_file_system_allows_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "/".join(["D" * 200] * 25)
    code, _out, err = _run(["reproduce", "iot_table_8_1", "--out", str(out)], capsys)
    assert code == 2 and "too long" in _one_line(err)
    assert list(tmp_path.iterdir()) == []


def test_validate_refuses_a_friction_that_makes_mujoco_diverge(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = ["safe-fall", "validate", "humanoid7_foot", "--change", "5", "--friction", "1e300"]
    code, _out, err = _run([*argv, "--json", str(tmp_path / "a.json")], capsys)
    assert code == 2 and "(0, 10]" in _one_line(err)
    assert list(tmp_path.iterdir()) == []


def test_roa_map_plot_is_not_left_when_json_cannot_be_written(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = ["roa-map", "roa_pendubot_1", "--grid", "2", "--samples", "0", "--t-end", "0.5"]
    argv += ["--workers", "0", "--plot", str(tmp_path / "m.png"), "--json", "/dev/full"]
    code, _out, err = _run(argv, capsys)
    assert code == 2 and "No space left" in _one_line(err), err
    assert list(tmp_path.iterdir()) == []


def test_iot_search_skips_grid_points_whose_de_gain_underflows(
    capsys: pytest.CaptureFixture[str],
) -> None:
    argv = ["iot", "search", "--num", "1", "--den", "1", "1", "--delta-n", "2", "--p-n", "3"]
    code, out, err = _run([*argv, "--delta-min", "5", "--delta-max", "45"], capsys)
    assert code == 0 and "Traceback" not in err, err
    assert "5 of 6 grid points feasible" in out


def test_a_figure_that_cannot_be_written_fails_the_reproduce_run() -> None:
    """A full disk under ``reproduce``: the figure's error fails the scenario (exit 1), not 0."""
    from impctl.runners.report import record_status

    ok = {"checks": [{"passed": True}], "metrics": {}}
    assert record_status(ok) == "ok"
    assert record_status({**ok, "figure_error": "OSError: No space left on device"}) == "error"


# --- Dask: one address check on every command, and the warning in every --help -------------


@pytest.mark.parametrize(
    "cmd",
    [
        ["robustness", "acrobot_xin_kaneda", "--runs", "1"],
        ["roa-map", "roa_pendubot_1"],
        ["safe-fall", "plan", "humanoid7", "--change", "5"],
    ],
)
@pytest.mark.parametrize("address", ["", "tcp://", "x://h:1", "tcp://h:99999", "tcp://a b:1"])
def test_scheduler_addresses_are_checked_alike(
    cmd: list[str], address: str, capsys: pytest.CaptureFixture[str]
) -> None:
    code, _out, err = _run([*cmd, "--scheduler", address], capsys)
    assert code == 2 and "is not a Dask scheduler address" in _one_line(err)


def test_an_unreachable_scheduler_is_one_line_in_seconds(
    capsys: pytest.CaptureFixture[str],
) -> None:
    import time

    pytest.importorskip("distributed")
    t0 = time.monotonic()
    argv = ["robustness", "acrobot_xin_kaneda", "--runs", "1", "--scheduler", "tcp://127.0.0.1:1"]
    code, _out, err = _run(argv, capsys)
    assert code == 2 and "cannot reach the Dask scheduler" in _one_line(err)
    assert time.monotonic() - t0 < 15.0


@pytest.mark.parametrize("cmd", [["robustness"], ["roa-map"], ["safe-fall", "plan"]])
def test_every_scheduler_help_says_it_exchanges_pickles(
    cmd: list[str], capsys: pytest.CaptureFixture[str]
) -> None:
    assert main([*cmd, "--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "pickled functions" in text and "run any code" in text
