"""The CLI's help is its reference: every numeric option of every command shows its unit and range
from validation.ranges.RANGES (the table the checks read), the checks refuse a value just outside
the range that the help states, and `gyroval --version` prints the package's version."""

import argparse
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from gyroval.validation.cli import main
from gyroval.validation.cli.main import build_parser, package_version
from gyroval.validation.ranges import (
    CHECK_POINTS, PERIODS, RANGES, STEPS_PER_PERIOD, TOLERANCE, FloatRange, IntRange, range_for)

ROOT = Path(__file__).resolve().parents[1]


def _numeric_options():
    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    for name, p in sub.choices.items():
        for a in p._actions:
            if a.type in (int, float):
                yield name, a


def test_every_numeric_option_shows_its_range_from_the_table():
    seen = 0
    for name, a in _numeric_options():
        rng = next((range_for(name, o) for o in a.option_strings if range_for(name, o)), None)
        assert rng is not None, f"gyroval {name} {a.option_strings[0]}: no range in validation.ranges.RANGES"
        assert a.help and a.help.endswith(rng.help()), (name, a.option_strings, a.help)
        assert rng.unit and rng.text() in a.help
        seen += 1
    assert seen > 90   # the device options of 14 commands and every command's own


def test_the_help_text_is_what_argparse_prints():
    # the rendered --help (argparse wraps lines): the range of --tolerance and --q of report
    out = " ".join(_help("report").split())
    assert f"relative error tolerance (default 1e-3, as the envelope's) {TOLERANCE.help()}" in out
    assert "(unit: dimensionless; range: [0.5, inf))" in out
    assert "(unit: count; range: [1, 64])" in out


def _help(command: str) -> str:
    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    return sub.choices[command].format_help()


def test_every_table_entry_is_used_by_an_option():
    # no stale entry: each key of RANGES names an option of the parser (of that command, if given)
    options = {(name, o) for name, a in _numeric_options() for o in a.option_strings}
    for key in RANGES:
        cmd, _, opt = key.rpartition(" ")
        assert any(o == opt and (not cmd or n == cmd) for n, o in options), key


@pytest.mark.parametrize("argv, rng", [
    (["report", "--tolerance", "1"], TOLERANCE), (["report", "--tolerance", "0"], TOLERANCE),
    (["envelope", "--tolerance", "1.5"], TOLERANCE), (["report", "--points", "1"], CHECK_POINTS),
    (["report", "--steps-per-period", "19"], STEPS_PER_PERIOD), (["report", "--max-periods", "100001"], PERIODS),
], ids=lambda v: " ".join(v) if isinstance(v, list) else "")
def test_the_checks_refuse_just_outside_the_stated_range(argv, rng, tmp_path, capsys):
    # the range --help states is the one the check applies: one step outside is a one-line usage error
    # naming the option and that range, before any computation or file
    out = tmp_path / "o"
    assert main([*argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    bound = rng.text() if rng.hi is not None else f">= {rng.lo}"
    assert len(err.splitlines()) == 1 and bound in err and argv[1] in err, err
    assert not out.exists()


def test_the_ranges_accept_their_ends_and_refuse_beyond():
    # closed ends included, open ends excluded; NaN and bools never in range
    assert TOLERANCE.contains(1e-3) and not TOLERANCE.contains(0.0) and not TOLERANCE.contains(1.0)
    assert not TOLERANCE.contains(float("nan")) and not TOLERANCE.contains(True)
    assert PERIODS.contains(20) and PERIODS.contains(100_000) and not PERIODS.contains(100_001)
    assert FloatRange(0.5, None, "q", "1").text() == "[0.5, inf)" and IntRange(1, None, "n").text() == "[1, inf)"


def test_version_is_the_packages():
    # not installed here: pyproject.toml's version (installed, CI: the metadata, the same number)
    expected = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]
    assert package_version() == expected
    r = subprocess.run([sys.executable, "-m", "gyroval.validation.cli", "--version"], capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 0 and r.stdout.strip() == f"gyroval {expected}", (r.stdout, r.stderr)
    assert re.fullmatch(r"\d+\.\d+\.\d+\S*", expected)
