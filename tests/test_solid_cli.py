"""`--model solid` on the command line: its options are checked against validation.ranges before
any computation (one line, exit 2), a missing NGSolve is one usage error naming the extra, and
modes / static / simulate / orbit give the FEM's JSON keys plus the settings, with physical values
of the coarse solid (5 um, order 2, ungraded) checked against the converged solid of
docs/solid-model.md (35 185.0869 / 35 192.2756 Hz, pull-in 39.46816 V): a conforming Galerkin
solid is stiffer than its limit, and this mesh is +4.6e-4 above it (the ungraded p = 2 entry of the
convergence section). One basis cache per module: the first command builds, the rest read it."""

from __future__ import annotations

import json
import sys

import pytest

pytest.importorskip("ngsolve")

from gyroval.validation.cli import main  # noqa: E402

F_SENSE, F_DRIVE, V_PULLIN = 35185.0869, 35192.2756, 39.46816   # converged solid (docs/solid-model.md)
#: the coarse solid's error against the limit: ungraded 5 um p = 2 is +4.6e-4 (docs); allowed
#: (0, 6e-4]: above the limit (Galerkin), within the stated mesh error plus margin
COARSE_ERROR = 6e-4

COMMANDS = [["modes"], ["static"], ["simulate", "--freq-hz", "34700"], ["orbit", "--freq-hz", "34700"],
            ["frc", "--out", "{out}"]]


@pytest.fixture(scope="module")
def coarse(tmp_path_factory):
    cache = tmp_path_factory.mktemp("solid-cache")
    return ["--model", "solid", "--mesh-size", "5e-6", "--order", "2", "--grading-levels", "0",
            "--solid-modes", "2", "--cache-dir", str(cache)]


def _json(argv, capsys) -> dict:
    assert main([*argv, "--json"]) == 0, capsys.readouterr().err
    return json.loads(capsys.readouterr().out)


def test_cli_choices_are_the_settings_choices():
    from gyroval.fem.solid import settings as s
    from gyroval.validation.cli import solid
    from gyroval.validation.ranges import ORDER, RANGES

    assert solid.MATERIALS == s.MATERIALS and solid.ELECTRODE_PATCHES == s.ELECTRODE_PATCHES
    assert (ORDER.lo, ORDER.hi) == s.ORDER_RANGE and RANGES["--order"] is ORDER


@pytest.mark.parametrize("argv", COMMANDS, ids=[a[0] for a in COMMANDS])
@pytest.mark.parametrize("option, value, allowed", [("--order", "9", "[2, 8]"), ("--mesh-size", "1e-7", "[5e-07, 5e-05] m"),
                                                    ("--solid-modes", "65", "[1, 64]"), ("--mesh-size", "nan", "5e-05")])
def test_every_solid_option_out_of_range_is_one_line(argv, option, value, allowed, tmp_path, capsys, monkeypatch):
    import gyroval.fem.solid.reduced as reduced

    monkeypatch.setattr(reduced, "device_basis", lambda *a, **k: pytest.fail("a basis was built"))
    argv = [a.replace("{out}", str(tmp_path / "o")) for a in argv]
    assert main([*argv, "--model", "solid", option, value]) == 2
    err = capsys.readouterr().err.strip()
    assert option in err and allowed in err and len(err.splitlines()) == 1, err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("argv", COMMANDS, ids=[a[0] for a in COMMANDS])
def test_without_ngsolve_one_usage_error_naming_the_extra(argv, tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "ngsolve", None)   # `import ngsolve` raises ImportError
    argv = [a.replace("{out}", str(tmp_path / "o")) for a in argv]
    assert main([*argv, "--model", "solid", "--cache-dir", str(tmp_path / "c")]) == 2
    err = capsys.readouterr().err.strip()
    assert "gyroval[solid]" in err and len(err.splitlines()) == 1, err
    assert not (tmp_path / "o").exists() and not (tmp_path / "c").exists()


def test_modes_and_static_match_the_converged_solid_within_the_mesh_error(coarse, capsys):
    d = _json(["modes", *coarse, "--vdc", "0", "--omega", "0"], capsys)
    for key, limit in (("sense_hz", F_SENSE), ("drive_hz", F_DRIVE)):
        assert 0.0 < d[key] / limit - 1.0 <= COARSE_ERROR, (key, d[key])
    assert (d["model"], d["mesh_size_m"], d["order"], d["solid_modes"]) == ("solid", 5e-6, 2, 2)
    assert d["settings"]["grading_levels"] == 0
    st = _json(["static", *coarse], capsys)
    fem_keys = {"drive_deflection_m", "has_equilibrium", "has_pullin", "message", "model", "pullin_bracket_v",
                "pullin_message", "pullin_voltage_v", "sense_deflection_m", "v_dc_v"}
    assert fem_keys <= set(st) and st["has_pullin"]
    assert 0.0 < st["pullin_voltage_v"] / V_PULLIN - 1.0 <= COARSE_ERROR, st["pullin_voltage_v"]
    # 10 V: the CoM deflection of the linear flexibility 1.3721 m/N (docs) under the ROM's force
    # eps0 A V^2 / (2 (g - d)^2) with A = e h: the electrostatic softening enters via (g - d)
    eps0, area, gap, v = 8.854187817e-12, 25e-6 * 5e-6, 2e-6, 10.0
    d_m = st["sense_deflection_m"]
    force = eps0 * area * v ** 2 / (2 * (gap - d_m) ** 2)
    assert d_m == pytest.approx(1.3721 * force, rel=2e-3)


@pytest.mark.slow
def test_orbit_keys_and_the_upper_orbit(coarse, capsys):
    """Slow (~40 s: the ROM's start curve and ~45 periods): the orbit on the upper branch at
    34 700 Hz on the coarse mesh converges to <= 1e-8 and reports the FEM's orbit keys plus the
    settings."""
    o = _json(["orbit", *coarse, "--freq-hz", "34700", "--vac", "1"], capsys)
    keys = {"outcome", "freq_hz", "v_ac_v", "p_max", "p_min", "q_max", "q_min", "residual", "periods_integrated",
            "start", "multipliers", "stable", "newton_steps", "model", "mesh_size_m", "order", "solid_modes",
            "settings"}
    assert keys <= set(o), keys - set(o)
    assert o["outcome"] == "converged" and o["residual"] <= 1e-8
    assert 0.1 < o["q_max"] < 0.9        # resonant drive amplitude below the 0.9 g pull-in criterion


@pytest.mark.parametrize("argv", [a for a in COMMANDS if a[0] in ("simulate", "orbit", "frc")], ids=lambda a: a[0])
def test_one_mode_basis_with_a_rom_start_is_one_usage_error(argv, tmp_path, capsys, monkeypatch):
    """A ROM start maps the ROM's sense and drive motion onto the solid's first sense and drive
    modes: one clamped mode has no drive mode, so the command is refused before any basis."""
    import gyroval.fem.solid.reduced as reduced

    monkeypatch.setattr(reduced, "device_basis", lambda *a, **k: pytest.fail("a basis was built"))
    argv = [a.replace("{out}", str(tmp_path / "o")) for a in argv]
    assert main([*argv, "--model", "solid", "--solid-modes", "1"]) == 2
    err = capsys.readouterr().err.strip()
    assert "--solid-modes 1" in err and ">= 2" in err and len(err.splitlines()) == 1, err
    assert not (tmp_path / "o").exists()
