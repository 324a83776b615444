"""One output-path rule for every writer; bad command-line input gives one line and exit 2."""

from __future__ import annotations

import json
import os
import stat
import threading
import time
from pathlib import Path

import pytest

from impctl._io import atomic_write, check_output_path, read_state_file, safe_name, write_json
from impctl.cli import main
from impctl.errors import OutputPathError, StateError


def _one_line(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert err.startswith("impctl: "), err
    assert "\n" not in err and "Traceback" not in err
    return err


def _tree(d: Path) -> set[str]:
    return {str(p.relative_to(d)) for p in d.rglob("*")}


# --------------------------------------------------------------------------- the rule
@pytest.mark.parametrize(
    ("make", "needle"),
    [
        (lambda d: "", "empty path"),
        (lambda d: str(d), "is a directory"),
        (lambda d: str(d) + "/", "names a directory"),
        (lambda d: str(d / "afile" / "x.json"), "is not a directory"),
        (lambda d: str(d / ("n" * 300 + ".json")), "too long"),
        (lambda d: str(d) + "/" + "b/" * 2100 + "x", "too long"),
    ],
)
def test_refused_paths_name_the_problem(tmp_path, make, needle):
    (tmp_path / "afile").write_text("x")
    before = _tree(tmp_path)
    with pytest.raises(OutputPathError, match=needle):
        write_json(make(tmp_path), {"a": 1})
    assert _tree(tmp_path) == before


def test_missing_parents_are_created(tmp_path):
    out = tmp_path / "a" / "b" / "r.json"
    write_json(out, {"a": 1})
    assert json.loads(out.read_text()) == {"a": 1}
    assert _tree(tmp_path) == {"a", "a/b", "a/b/r.json"}


@pytest.mark.parametrize("exc", [RuntimeError("boom"), KeyboardInterrupt()])
def test_a_failed_write_leaves_nothing_behind(tmp_path, exc):
    old = tmp_path / "old.json"
    old.write_text("old")

    def writer(p: Path) -> None:
        p.write_text("half")
        raise exc

    with pytest.raises(type(exc)):
        atomic_write(tmp_path / "new" / "deep" / "x.json", writer)
    with pytest.raises(type(exc)):
        atomic_write(old, writer)
    assert _tree(tmp_path) == {"old.json"}  # no temporary, no new directory
    assert old.read_text() == "old"  # the previous file is intact


def test_a_symlink_is_followed_and_stays_a_link(tmp_path):
    target = tmp_path / "real.json"
    target.write_text("{}")
    link = tmp_path / "link.json"
    link.symlink_to(target)
    write_json(link, {"b": 2})
    assert link.is_symlink() and json.loads(target.read_text()) == {"b": 2}


def test_a_fifo_is_written_through_not_replaced(tmp_path):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    got: list[bytes] = []
    reader_ready = threading.Event()

    def read() -> None:
        fd = os.open(fifo, os.O_RDONLY | os.O_NONBLOCK)  # a reader before the writer opens
        reader_ready.set()
        data, deadline = b"", time.monotonic() + 10
        while time.monotonic() < deadline:
            try:
                chunk = os.read(fd, 1 << 16)
            except BlockingIOError:  # a writer is connected, no data yet
                time.sleep(0.005)
                continue
            if chunk:
                data += chunk
            elif data:  # end of file after the data: the writer closed
                break
            else:  # no writer yet
                time.sleep(0.005)
        os.close(fd)
        got.append(data)

    t = threading.Thread(target=read)
    t.start()
    reader_ready.wait(5)
    write_json(fifo, {"c": 3})
    t.join(5)
    assert stat.S_ISFIFO(fifo.stat().st_mode)
    assert json.loads(got[0]) == {"c": 3}


def test_a_fifo_without_reader_is_refused_not_waited_for(tmp_path):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    with pytest.raises(OutputPathError, match="cannot open"):
        write_json(fifo, {"c": 3})
    assert stat.S_ISFIFO(fifo.stat().st_mode)


@pytest.mark.skipif(os.geteuid() != 0, reason="creating a device node needs root")
def test_a_character_device_is_written_through_never_replaced(tmp_path, capsys):
    dev = tmp_path / "null"
    os.mknod(dev, 0o666 | stat.S_IFCHR, os.makedev(1, 3))  # a private /dev/null
    assert (
        main(
            [
                "iot",
                "de",
                "--num",
                "1",
                "--den",
                "1",
                "2",
                "--delta",
                "1",
                "--p",
                "0.5",
                "--json",
                str(dev),
            ]
        )
        == 0
    )
    assert stat.S_ISCHR(dev.stat().st_mode)
    assert set(os.listdir(tmp_path)) == {"null"}


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="no /dev/full")
def test_a_full_device_gives_one_line(capsys):
    with pytest.raises(OutputPathError, match="cannot write"):
        write_json("/dev/full", {"a": 1})
    assert (
        main(
            [
                "iot",
                "de",
                "--num",
                "1",
                "--den",
                "1",
                "2",
                "--delta",
                "1",
                "--p",
                "0.5",
                "--json",
                "/dev/full",
            ]
        )
        == 2
    )
    assert "No space left" in _one_line(capsys)
    assert stat.S_ISCHR(os.stat("/dev/full").st_mode)


def test_check_output_path_accepts_devices_and_new_files(tmp_path):
    assert check_output_path("/dev/null") == Path("/dev/null")
    assert check_output_path(tmp_path / "new" / "x.png") == tmp_path / "new" / "x.png"


@pytest.mark.parametrize(
    ("name", "expected"),
    [
        ("../../x", "_.._x"),
        ("/etc/passwd", "_etc_passwd"),
        ("..", "_"),
        ("", "_"),
        ("ok_name-1.2", "ok_name-1.2"),
        ("a\x00b\nc", "a_b_c"),
    ],
)
def test_safe_name_is_one_harmless_component(name, expected):
    out = safe_name(name)
    assert out == expected
    assert "/" not in out and not out.startswith(".") and len(out) <= 100


@pytest.mark.parametrize("bad", ["../../escaped", "/tmp/absolute_escape", "sub/dir/x"])
def test_reproduce_never_writes_outside_out(tmp_path, bad):
    from impctl.commands.run import run_one

    src = Path(__file__).resolve().parents[1] / "scenarios" / "iot_table_8_1.toml"
    text = src.read_text(encoding="utf-8").replace('name = "iot_table_8_1"', f'name = "{bad}"')
    assert f'name = "{bad}"' in text
    scen = tmp_path / "scen" / "evil.toml"
    scen.parent.mkdir()
    scen.write_text(text, encoding="utf-8")
    out = tmp_path / "out"
    out.mkdir()
    rec = run_one(str(scen), out_dir=str(out), figures=True)
    assert "figure_error" not in rec, rec.get("figure_error")
    assert {p.name for p in out.iterdir()} == {safe_name(bad) + ".png"}
    assert _tree(tmp_path) - {"scen", "scen/evil.toml"} == {"out", f"out/{safe_name(bad)}.png"}
    assert not Path("/tmp/absolute_escape.png").exists()


# ------------------------------------------------------------------ the CLI's one line
@pytest.mark.parametrize(
    "argv",
    [
        ["run", "roa_pendubot_1", "--json", "{d}"],
        ["run", "roa_pendubot_1", "--plot", "{d}/afile/x.png"],
        ["run", "roa_pendubot_1", "--animate", "{d}/" + "n" * 300 + ".html"],
        ["reproduce", "roa_pendubot_1", "--out", "{d}/afile"],
        ["roa-map", "roa_pendubot_1", "--json", "{d}"],
        ["gait", "design", "biped5", "--json", "{d}/afile/x.json"],
        ["sweep", "tune", "--trials", "1", "--json", "{d}"],
        ["safe-fall", "run", "humanoid7", "--change", "20", "--plot", "{d}"],
        ["safe-fall", "plan", "humanoid7", "--change", "20", "--out", "{d}"],
    ],
)
def test_bad_output_paths_are_refused_before_any_work(tmp_path, argv, capsys):
    (tmp_path / "afile").write_text("x")
    before = _tree(tmp_path)
    assert main([a.replace("{d}", str(tmp_path)) for a in argv]) == 2
    _one_line(capsys)
    assert _tree(tmp_path) == before


@pytest.mark.parametrize(
    ("content", "encoding", "needle"),
    [
        ('{"q_deg": [90, 10, 0, -10, 0, 0], "v_deg_s": [0, 5, 0, 0, 0, 0]}', "utf-16", "not UTF-8"),
        ('{"q_deg": "090000", "v_deg_s": [0, 5, 0, 0, 0, 0]}', "utf-8", "list of numbers"),
        ('{"q_deg": [90, NaN, 0, 0, 0, 0], "v_deg_s": [0, 5, 0, 0, 0, 0]}', "utf-8", "NaN"),
        ('{"q_deg": [true, 1, 0, 0, 0, 0], "v_deg_s": [0, 5, 0, 0, 0, 0]}', "utf-8", "numbers"),
        ("[" * 100_000, "utf-8", "cannot parse"),
    ],
)
def test_state_files_are_read_strictly(tmp_path, content, encoding, needle, capsys):
    p = tmp_path / "state.json"
    p.write_text(content, encoding=encoding)
    with pytest.raises(StateError, match=needle):
        read_state_file(p)
    assert main(["safe-fall", "run", "humanoid7", "--change", "20", "--state", str(p)]) == 2
    assert needle in _one_line(capsys)


def test_a_utf8_bom_state_file_is_read(tmp_path):
    p = tmp_path / "state.json"
    p.write_text(
        '{"q_deg": [90, 10, 0, -10, 0, 0], "v_deg_s": [0, 5, 0, 0, 0, 0]}', encoding="utf-8-sig"
    )
    assert read_state_file(p)[0][0] == 90.0


# ----------------------------------------------------------------- numbers on the CLI
def test_negative_numbers_with_exponents_are_values(capsys):
    assert (
        main(
            [
                "iot",
                "de",
                "--num",
                "1",
                "-1e-1",
                "--den",
                "1",
                "3",
                "2",
                "--delta",
                "0.5",
                "--p",
                "0.5",
            ]
        )
        == 0
    )
    assert "zeros" in capsys.readouterr().out


@pytest.mark.parametrize(
    "argv",
    [
        [
            "safe-fall",
            "run",
            "humanoid7",
            "--change",
            "-1e-9",
            "--gain",
            "-1",
            "--realisation",
            "high-gain",
        ],
        ["safe-fall", "run", "humanoid7", "--change", "20", "--gain", "nan"],
        ["safe-fall", "run", "humanoid7", "--change", "20", "--gain", "1e308"],
        [
            "safe-fall",
            "plan",
            "humanoid7",
            "--change",
            "20",
            "--out",
            "x.npz",
            "--samples",
            "100000x100000",
        ],
        ["roa-map", "roa_pendubot_1", "--samples", "0", "--grid", "0"],
        ["roa-map", "roa_pendubot_1", "--grid", "1e6"],
        ["roa-map", "roa_pendubot_1", "--t-end", "inf"],
        ["roa-map", "roa_pendubot_1", "--box", "nan,1,1,1"],
        ["iot", "search", "--num", "1", "--den", "1", "2", "--delta-n", "0"],
        ["iot", "search", "--num", "1", "--den", "1", "2", "--p-n", "100000000"],
        ["iot", "search", "--num", "1", "--den", "1", "2", "--delta-min", "2", "--delta-max", "1"],
        ["iot", "de", "--num", "1", "--den", *["1"] * 100, "--delta", "1", "--p", "0.5"],
        ["sweep", "tune", "--trials", "0"],
        ["sweep", "peak-torque", "--factors", "1e308"],
        ["reproduce", "roa_pendubot_1", "--out", "x", "--workers", "1000000"],
        ["reproduce", "roa_pendubot_1", "--out", "x", "--workers", "0"],
    ],
)
def test_nonsense_numbers_are_refused_in_one_line(tmp_path, monkeypatch, argv, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    _one_line(capsys)
    assert os.listdir(tmp_path) == []


def test_a_low_high_gain_is_warned_about(capsys, monkeypatch):
    import impctl.safe_fall.run as sf_run

    def stop(*args, **kwargs):
        raise KeyboardInterrupt  # the warning comes before any work

    monkeypatch.setattr(sf_run, "run_safe_fall", stop)
    assert (
        main(
            [
                "safe-fall",
                "run",
                "humanoid7",
                "--change",
                "20",
                "--realisation",
                "high-gain",
                "--gain",
                "100",
            ]
        )
        == 130
    )
    err = capsys.readouterr().err
    assert "warning: --gain 100 1/s" in err and "0.14 s" in err


# ------------------------------------------------------------------- roa-map coverage
@pytest.mark.parametrize("case", ["roa_ball_beam_1", "roa_cart_slope_1"])
def test_roa_map_works_for_the_sec_4_5_stabilisers(case, tmp_path, capsys):
    out = tmp_path / "m.json"
    assert (
        main(
            [
                "roa-map",
                case,
                "--grid",
                "2",
                "--samples",
                "0",
                "--t-end",
                "0.5",
                "--workers",
                "0",
                "--json",
                str(out),
            ]
        )
        == 0
    )
    res = json.loads(out.read_text())
    assert len(res["slice"]["baseline"]) == 2


def test_the_sec_4_5_equilibrium_is_the_seed_origin():
    import numpy as np

    from impctl.roa.maps import _case, _run_batches
    from impctl.runners.roa_map import spec_from_scenario

    spec = spec_from_scenario("roa_cart_slope_1", t_end=3.0)
    robot, st, _ = _case(dict(spec))
    q_eq = np.asarray(spec["params"]["q_eq"])
    qs, _ = robot.to_seed(q_eq, np.zeros_like(q_eq))
    assert np.allclose(qs, 0.0) and st.V(q_eq, np.zeros(2)) == pytest.approx(0.0, abs=1e-12)
    x = np.concatenate([q_eq + 0.01, np.zeros(2)])  # a state close to it is stabilised
    assert _run_batches(spec, np.array([x]), workers=0, scheduler=None, batch=1, progress=None) == [
        (True, True)
    ]


def test_library_to_dev_null_is_written_through_not_renamed(capsys):
    from impctl.cli import main

    assert (
        main(
            [
                "safe-fall",
                "plan",
                "humanoid7",
                "--change",
                "10",
                "--samples",
                "4x2",
                "--workers",
                "1",
                "--out",
                "/dev/null",
            ]
        )
        == 0
    )
    assert not Path("/dev/null.npz").exists() and Path("/dev/null").is_char_device()
