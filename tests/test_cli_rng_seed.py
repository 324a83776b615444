"""``--rng-seed`` names a random-number seed ("seed" is the dissertation); ``--seed`` is its
hidden, deprecated spelling for one release (same destination, a note on stderr)."""

from __future__ import annotations

import pytest

from impctl.cli import build_parser

#: (command line before the flag, Namespace attribute)
COMMANDS = [
    (["roa-map", "pendubot"], "rng_seed"),
    (["sweep", "tune"], "rng_seed"),
    (["robustness", "all"], "seed"),
    (["safe-fall", "plan", "humanoid7", "--change", "10", "--out", "x.npz"], "seed"),
]


@pytest.mark.parametrize(("argv", "dest"), COMMANDS)
def test_rng_seed_and_its_deprecated_alias(argv, dest, capsys):
    parser = build_parser()
    default = getattr(parser.parse_args(argv), dest)
    assert str(default) == "0"
    assert str(getattr(parser.parse_args([*argv, "--rng-seed", "7"]), dest)) == "7"
    assert capsys.readouterr().err == ""
    assert str(getattr(parser.parse_args([*argv, "--seed", "9"]), dest)) == "9"
    assert "--seed is deprecated; use --rng-seed" in capsys.readouterr().err


@pytest.mark.parametrize(("argv", "dest"), COMMANDS)
def test_help_shows_only_rng_seed(argv, dest, capsys):
    # the subcommand's own parser: its name is the first one or two words of argv
    words = argv[: 2 if argv[0] in ("sweep", "safe-fall") else 1]
    with pytest.raises(SystemExit):
        build_parser().parse_args([*words, "--help"])
    out = capsys.readouterr().out
    assert "--rng-seed" in out
    assert "--seed" not in out
