"""Adversarial command lines for every ``impctl`` subcommand (shared by the fuzz test and
``bench/fuzz_cli.py``).

:func:`random_argv` draws one command line from a :class:`random.Random`; every draw carries at
least one bad element for the expensive subcommands (``run``, ``reproduce``, ``roa-map``,
``sweep``, ``safe-fall``), so a correct impctl rejects it in well under a second; the cheap
subcommands (``robots``, ``inspect``, ``gait design``, ``iot``) are also drawn valid.
"""

from __future__ import annotations

import random
from pathlib import Path

SCENARIOS = [
    "roa_pendubot_1",
    "roa_ball_beam_1",
    "roa_cart_slope_2",
    "roa_rolling_acrobot_3",
    "acrobot_xin_kaneda",
    "acrobot_swingup_impulsive",
    "acrobot_swingup_rest_to_rest",
    "pendubot_p2_swingup",
    "acrobot_alternate_impulsive",
    "biped5_gait_one_step",
    "biped5_gait_two_step",
    "biped3_no_gait",
    "biped5_walking_closed_loop",
    "swb_gait",
    "swb_push_recovery_1",
    "swb_walking_closed_loop",
    "iot_table_8_1",
    "iot_example_8_2_1",
    "iot_nmp_stable",
    "iot_nmp_unstable",
    "safe_fall_humanoid7",
]
ROBOTS = [
    "acrobot",
    "pendubot",
    "ball_beam",
    "cart_pendulum_slope",
    "biped5",
    "humanoid7",
    "swb_ch7",
    "rolling_acrobot_sim",
]
KEYS = [
    "t_end",
    "q0",
    "v0",
    "gain",
    "poles",
    "samples",
    "a2",
    "rows",
    "delta",
    "p",
    "kp",
    "alpha",
    "beta_deg",
    "n_steps",
    "omega",
    "change_deg",
    "search.delta_n",
    "num",
    "den",
    "amplitudes",
    "critical_bracket",
    "disturbances",
    "constraints",
    "tracking_poles",
    "stabilizer",
    "robot",
    "reference",
    "sdot_i_deg_s",
    "periods",
    "nokey",
    "q_eq",
    "samples_per_segment",
    "C",
    "kind",
    "impulses",
    "divergence_level",
    "alpha_deg",
]
BAD_NUMBERS = [
    "1e308",
    "inf",
    "-inf",
    "nan",
    "1e9",
    "-1e9",
    "0",
    "-0",
    "-1",
    "1e-320",
    "090000",
    "",
    "abc",
    "0x10",
    "1_000",
    "1e6",
    "-1e-9",
    "3.5",
    "-7",
    "2e4",
    "1j",
    "[]",
    "{}",
    "'x'",
    "true",
    "[1e308, 1e308]",
    "[1, 2, 3, 4, 5, 6, 7, 8]",
    "[[1, 2]]",
    "[1e6, 1e6]",
    '""',
    "[nan, 0]",
    "[0, 0]",
    "{a = 1}",
    "[1]",
]
GOOD_NUMBERS = ["0.1", "1", "2", "10", "-0.5", "0.3", "5", "45"]


def _num(rng: random.Random, good: bool = False) -> str:
    return rng.choice(GOOD_NUMBERS if good else BAD_NUMBERS + GOOD_NUMBERS)


def bad_path(rng: random.Random, tmp: Path, suffix: str) -> str:
    """An output path that impctl must refuse (or write safely)."""
    (tmp / "afile").write_text("x")
    (tmp / "adir").mkdir(exist_ok=True)
    link = tmp / "devnull_link"
    if not link.is_symlink():
        link.symlink_to("/dev/null")
    return rng.choice(
        [
            "",
            str(tmp / "adir"),
            str(tmp / "afile" / f"x{suffix}"),
            str(tmp / "missing" / f"x{suffix}"),
            str(tmp / ("n" * 300 + suffix)),
            str(link),
            str(tmp / "adir") + "/",
            str(tmp / f"ok{suffix}"),
            "/proc/version",
            "-",
            str(tmp / "missing" / "deep" / "x"),
        ]
    )


BAD_FILES = [
    'runner = "impctl.runners.roa:run_roa"\nparams = "x"\n',
    'runner = "impctl.runners.roa:run_roa"\nexpected = [1, 2]\n',
    'runner = "os:system"\n',
    'runner = "impctl.os:system"\n',
    'runner = "impctl.cli:main"\n[params]\nx = 1\n',
    "runner = 5\n",
    'name = "../../x"\nrunner = "impctl.runners.iot:run_table_8_1"\n[params]\nrows = []\n',
    'runner = "impctl.runners.iot:run_iot"\n[params]\nnum = [1]\nden = [1, 2]\n',
    'runner = "impctl.runners.roa:run_roa"\n[params]\nq0 = [0.1, 0]\nv0 = [0, 0]\nrobot = "nope"\n',
    'runner = "impctl.runners.roa:run_roa"\n[params]\nq0 = [0.1, 0, 3]\n'
    'v0 = [0, 0]\nrobot = "pendubot"\nq_eq = [1.57, 0]\npoles = [-1, -2, -3, -4]\n'
    "t_end = 0.1\n",
    'runner = "impctl.runners.roa:run_roa"\n[params]\nq0 = [0.1, 0]\n'
    'v0 = [0, 0]\nrobot = "pendubot"\nstabilizer = "pole_placement"\nt_end = 0.1\n',
    'runner = "impctl.runners.roa:run_roa"\n[params]\nq0 = [0.1, 0]\n'
    'v0 = [0, 0]\nrobot = "pendubot"\nq_eq = [1.57, 0]\npoles = [-1, -1, -1, -1]\n'
    "t_end = 0.1\n",
    'runner = "impctl.runners.roa:run_roa"\n[expected.x]\nseed = 1\n',
    "[[[",
    'runner = "impctl.runners.gait:run_biped3_no_gait"\n[params]\nbeta_deg = 1e-300\n',
]


def bad_scenario_file(rng: random.Random, tmp: Path) -> str:
    """A malformed or hostile scenario file in ``tmp`` (returns its path)."""
    p = tmp / rng.choice(["bad.toml", "x.toml"])
    text = rng.choice(BAD_FILES)
    if rng.random() < 0.15:
        p.write_text(text, encoding="utf-16")
    else:
        p.write_text(text, encoding="utf-8")
    return str(p)


def random_argv(rng: random.Random, tmp: Path, cheap: bool = False) -> list[str]:
    """One adversarial ``impctl`` command line; ``tmp`` is an empty scratch directory.

    With ``cheap``, ``iot search`` always carries a bad grid, so that no drawn command line
    does seconds of valid work (the suite's budget).
    """
    cmd = rng.choice(
        [
            "robots",
            "inspect",
            "run",
            "reproduce",
            "roa-map",
            "sweep",
            "safe-fall",
            "gait",
            "iot",
            "help",
            "run-help",
            "robot-init",
            "validate",
            "robustness",
            "plan-range",
        ]
    )
    if cmd == "robot-init":  # every draw has a bad URDF, stance, active list or output path
        urdf = rng.choice(["nope", "", str(tmp / "afile.urdf"), "n" * 300, "acrobot"])
        if urdf == str(tmp / "afile.urdf"):
            (tmp / "afile.urdf").write_text(rng.choice(["<robot>", "not xml", "<robot name='x'/>"]))
        argv = ["robot", "init", urdf, "--stance", rng.choice(["nope", "", "link2", "a" * 300])]
        if rng.random() < 0.5:
            argv += ["--active", rng.choice(["", ",", "nope", "elbow,elbow", "shoulder"])]
        if rng.random() < 0.5:
            argv += ["--offset", rng.choice(["1,2", "nan,0,0", "a,b,c", "1e308,0,0"])]
        if rng.random() < 0.5:
            argv += ["--out", bad_path(rng, tmp, "")]
        return argv
    if cmd == "validate":  # a bad friction, change or robot in every draw
        argv = ["safe-fall", "validate", rng.choice(["humanoid7", "nope", "acrobot", ""])]
        argv += ["--change", rng.choice(["nan", "1e308", "-1e-9", "x", "200"])]
        argv += ["--friction", rng.choice(["0", "-1", "nan", "inf", "x", "0.8"])]
        if rng.random() < 0.3:
            argv += ["--json", bad_path(rng, tmp, ".json")]
        return argv
    if cmd == "robustness":  # a bad count, period, scenario or output in every draw
        argv = ["robustness", rng.choice(["acrobot_xin_kaneda", "nope", "", "roa_pendubot_1"])]
        argv += ["--runs", rng.choice(["0", "-1", "1e9", "x"])]
        if rng.random() < 0.5:
            argv += ["--periods", rng.choice(["", "0", "-1", "nan", "a,b", "1e9"])]
        if rng.random() < 0.3:
            argv += ["--workers", rng.choice(["0", "-1", "1e6", "x"])]
        if rng.random() < 0.3:
            argv += ["--json", bad_path(rng, tmp, ".json")]
        return argv
    if cmd == "plan-range":  # an empty, reversed, non-finite or huge range
        lo, hi = rng.choice(
            [
                ("5", "-5"),
                ("nan", "1"),
                ("-1e308", "1e308"),
                ("x", "1"),
                ("0", "0"),
                ("-400", "400"),
            ]
        )
        argv = [
            "safe-fall",
            "plan",
            "humanoid7",
            "--range",
            lo,
            hi,
            "--out",
            str(tmp / "lib.npz"),
            "--samples",
            "4x2",
        ]
        if rng.random() < 0.5:
            argv += ["--step", rng.choice(["0", "-5", "nan", "1e-9", "x"])]
        return argv
    if cmd == "reproduce" and rng.random() < 0.3:
        return [
            "reproduce",
            bad_scenario_file(rng, tmp),
            "--out",
            str(tmp / "rep"),
            "--workers",
            "1",
            "--no-figures",
        ] + (["--set"] if rng.random() < 0.1 else [])
    if cmd == "robots":
        return ["robots"] + (["--json"] if rng.random() < 0.5 else [])
    if cmd == "help":
        return rng.choice([[], ["--version"], ["nope"], ["--help"], ["run", "--help"]])
    if cmd == "run-help":
        return ["run", rng.choice(SCENARIOS + ["nope", ""]), "--help-params"]
    if cmd == "inspect":
        robot = rng.choice(ROBOTS + ["nope", "", str(tmp / "afile"), "n" * 300])
        argv = ["inspect", robot]
        if rng.random() < 0.6:
            argv += ["--q"] + [_num(rng) for _ in range(rng.randint(1, 7))]
        if rng.random() < 0.4:
            argv += ["--v"] + [_num(rng) for _ in range(rng.randint(1, 7))]
        if rng.random() < 0.3:
            argv.append("--json")
        return argv
    if cmd == "run":
        scen = rng.choice(SCENARIOS)
        if rng.random() < 0.25:
            scen = bad_scenario_file(rng, tmp)
        argv = ["run", scen]
        bad = []
        for _ in range(rng.randint(1, 3)):
            bad += ["--set", f"{rng.choice(KEYS)}={_num(rng)}"]
        if rng.random() < 0.3:
            bad += [
                rng.choice(["--json", "--plot", "--animate"]),
                bad_path(rng, tmp, rng.choice([".json", ".png", ".html"])),
            ]
            bad += ["--set", "t_end=-1"] if rng.random() < 0.5 else ["--set", "t_end=1e9"]
        return argv + bad
    if cmd == "reproduce":
        argv = [
            "reproduce",
            rng.choice(SCENARIOS + ["../../x", "nope"]),
            "--out",
            bad_path(rng, tmp, ""),
        ]
        if rng.random() < 0.5:
            argv += ["--workers", _num(rng)]
        if "--workers" not in argv or rng.random() < 0.5:
            argv += ["--workers", rng.choice(["0", "-1", "1e6", "abc", "1000000"])]
        return argv
    if cmd == "roa-map":
        argv = ["roa-map", rng.choice(SCENARIOS[:4] + ROBOTS[:3] + ["nope"])]
        # --seed: the deprecated spelling of --rng-seed
        opts = {
            "--grid": _num,
            "--samples": _num,
            "--t-end": _num,
            "--rng-seed": _num,
            "--seed": _num,
            "--workers": _num,
        }
        chosen = rng.sample(sorted(opts), rng.randint(1, 3))
        for o in chosen:
            argv += [o, _num(rng)]
        argv += [
            "--samples",
            rng.choice(["0", "-1", "1e9", "abc"]),
            "--grid",
            rng.choice(["0", "-3", "1e6", "x"]),
        ]
        if rng.random() < 0.3:
            argv += ["--box", rng.choice(["1,2", "", "nan,1,1,1", "1,1,1,1e308", "a,b"])]
        if rng.random() < 0.2:
            argv += ["--json", bad_path(rng, tmp, ".json")]
        return argv
    if cmd == "sweep":
        action = rng.choice(["peak-torque", "tune"])
        if action == "peak-torque":
            return [
                "sweep",
                action,
                "--factors",
                rng.choice(["", "0", "-1,2", "nan", "1e308", "a,b"]),
                "--gain",
                _num(rng),
            ]
        return [
            "sweep",
            action,
            "--trials",
            rng.choice(["0", "-1", "1e9", "x", "1e6"]),
            "--refine",
            _num(rng),
            "--rng-seed",
            rng.choice(["-1", "x", "1e3", "4294967296"]),
        ]
    if cmd == "safe-fall":
        sub = rng.choice(["plan", "run"])
        if sub == "plan":
            argv = ["safe-fall", "plan", "--change", _num(rng), "--out", bad_path(rng, tmp, ".npz")]
            argv += ["--samples", rng.choice(["0", "-1", "0x16", "128x0", "1e9", "x", "", "10x"])]
            return argv
        st = tmp / "state.json"
        choice = rng.random()
        if choice < 0.3:
            st.write_text('{"q_deg": "090000", "v_deg_s": [0,5,0,0,0,0]}')
        elif choice < 0.5:
            st.write_text(
                '{"q_deg": [90,10,0,-10,0,0], "v_deg_s": [0,5,0,0,0,0]}', encoding="utf-16"
            )
        elif choice < 0.7:
            st.write_text('{"q_deg": [90,10,0], "v_deg_s": [nan]}')
        else:
            st.write_text("q_deg = [1e308, 0, 0, 0, 0, 0]\nv_deg_s = [0, 0, 0, 0, 0, 0]\n")
        argv = [
            "safe-fall",
            "run",
            "--state",
            str(st),
            "--change",
            _num(rng),
            "--samples",
            rng.choice(["0", "4x2", "-3"]),
        ]
        if rng.random() < 0.4:
            argv += [
                "--gain",
                rng.choice(["-1", "1", "0", "nan", "1e308"]),
                "--realisation",
                "high-gain",
            ]
        return argv
    if cmd == "gait":
        argv = [
            "gait",
            "design",
            rng.choice(["biped5", "swb_ch7", "biped5_dissimilar", "nope", "acrobot"]),
        ]
        for o in rng.sample(
            ["--beta-deg", "--a2", "--a3", "--a4", "--C", "--cv", "--A", "--sdot-deg"],
            rng.randint(0, 3),
        ):
            argv += [o, _num(rng)]
        if rng.random() < 0.2:
            argv += ["--json", bad_path(rng, tmp, ".json")]
        return argv
    sub = rng.choice(["de", "search"])
    good = rng.random() < 0.4
    num = [_num(rng, good) for _ in range(rng.randint(1, 3))]
    den = [_num(rng, good) for _ in range(rng.randint(1, 4 if good else 101))]
    argv = ["iot", sub, "--num", *num, "--den", *den]
    if sub == "de":
        argv += ["--delta", _num(rng, good), "--p", _num(rng, good)]
    else:
        for o in rng.sample(
            ["--delta-min", "--delta-max", "--delta-n", "--p-min", "--p-max", "--p-n", "--margin"],
            rng.randint(1, 4),
        ):
            argv += [o, rng.choice(["0", "1e9", "-1", "3", "0.5", "nan"])]
        if cheap:
            argv += [rng.choice(["--delta-n", "--p-n"]), rng.choice(["0", "-1", "1000000"])]
    if rng.random() < 0.2:
        argv += ["--json", bad_path(rng, tmp, ".json")]
    return argv
