"""A DC bias per electrode reaches every ROM and FEM analysis: the combined
DeviceParams carries the drive bias, files and the CLI give it, and no analysis defaults a bias,
v_ac or Omega to "None means the device's value"."""

import ast
import json
import math
import re
from pathlib import Path

import pytest
from scipy.optimize import brentq

from gyroval.fem.protocol_model import FemProtocolModel
from gyroval.rom.device import Device, OperatingPoint
from gyroval.rom.interface import RomModel
from gyroval.rom.model import GyroscopeROM
from gyroval.rom.params import DeviceParams, ParameterError, load_device, load_params
from gyroval.validation.cli import main

ROOT = Path(__file__).resolve().parents[1]
#: the unequal biases of these tests: sense 10 V, drive 12 V (default device)
SPLIT = OperatingPoint(v_dc_sense_v=10.0, v_dc_drive_v=12.0, v_ac_v=0.1, omega_rad_s=0.0)
DEVICE = Device()


# --- the combined view and files ---------------------------------------------------------------
def test_drive_bias_defaults_to_the_one_value_and_replace_keeps_the_rule():
    p = DeviceParams(v_dc_v=7.0)
    assert p.v_dc_drive_v == 7.0 and p.equal_biases and "v_dc_drive_v" not in p.to_dict()
    two = DeviceParams(v_dc_v=10.0, v_dc_drive_v=12)
    assert isinstance(two.v_dc_drive_v, float) and not two.equal_biases
    assert two.replace(v_ac_v=1.0).v_dc_drive_v == 12.0          # other fields: drive bias kept
    assert two.replace(v_dc_v=5.0).v_dc_drive_v == 5.0           # v_dc_v alone: both electrodes
    assert two.replace(v_dc_v=5.0, v_dc_drive_v=6.0).v_dc_drive_v == 6.0
    assert DeviceParams.from_dict(two.to_dict()) == two
    assert DeviceParams.from_parts(two.device, two.operating) == two
    assert two.operating == OperatingPoint(v_dc_sense_v=10.0, v_dc_drive_v=12.0)
    with pytest.raises(ParameterError, match="v_dc_drive_v = inf"):
        DeviceParams(v_dc_drive_v=math.inf)


def test_two_bias_files_load_and_round_trip(tmp_path):
    two = DeviceParams(v_dc_v=10.0, v_dc_drive_v=12.0, v_ac_v=0.3)
    legacy = tmp_path / "legacy.toml"
    legacy.write_text(two.to_toml())                      # one [device] table with v_dc_drive_v
    assert "v_dc_drive_v = 12.0" in legacy.read_text()
    assert load_params(legacy) == two
    tables = tmp_path / "tables.toml"
    tables.write_text("[device]\ngap_m = 2e-6\n[operating]\nv_dc_sense_v = 10.0\nv_dc_drive_v = 12.0\n"
                      "v_ac_v = 0.3\nomega_rad_s = 100.0\n")
    assert load_params(tables) == two
    mixed = tmp_path / "mixed.toml"                       # DeviceParams' vocabulary in [operating]
    mixed.write_text("[device]\ngap_m = 2e-6\n[operating]\nv_dc_v = 10.0\nv_dc_drive_v = 12.0\nv_ac_v = 0.3\n")
    assert load_device(mixed)[1] == two.operating
    # overrides: v_dc_v sets both, v_dc_drive_v one electrode (the CLI's --vdc / --vdc-drive)
    assert load_params(tables, v_dc_v=8.0).v_dc_drive_v == 8.0
    assert (load_params(tables, v_dc_drive_v=9.0).v_dc_v, load_params(tables, v_dc_drive_v=9.0).v_dc_drive_v) == (
        10.0, 9.0)
    assert load_params(legacy, v_dc_v=8.0, v_dc_drive_v=9.0).operating == OperatingPoint(
        v_dc_sense_v=8.0, v_dc_drive_v=9.0, v_ac_v=0.3, omega_rad_s=100.0)
    bad = tmp_path / "bad.toml"
    bad.write_text("[device]\ngap_m = 2e-6\n[operating]\nv_dc_v = 10.0\nv_dc_sense_v = 12.0\n")
    with pytest.raises(ParameterError, match="give one bias for both electrodes or the two"):
        load_params(bad)


# --- ROM ------------------------------------------------------------------------------------------
def _closed_form_plane_hz(rom: GyroscopeROM, axis: str, v: float) -> float:
    """Omega = 0 single-mode plane frequency: u (1-u)^2 = nu phi^2 V^2 / k (S1), k_t = k - 2 nu V^2
    phi^2 / (1-u)^3, f = sqrt(k_t / m) / (2 pi kappa) (docs/rom-derivation.md, sections 6-7)."""
    c = rom.coeffs
    k, m, phi = (c.k_p, c.m_p, c.phi_com) if axis == "sense" else (c.k_q, c.m_q, c.psi_com)
    load = c.nu * phi**2 * v**2 / k
    u = brentq(lambda u: u * (1 - u) ** 2 - load, 0.0, 1 / 3, xtol=1e-16, rtol=1e-15)
    return math.sqrt((k - 2 * c.nu * v**2 * phi**2 / (1 - u) ** 3) / m) / (2 * math.pi * rom.kappa_s)


def test_rom_frequencies_at_unequal_biases_against_the_closed_form():
    # Omega = 0: each plane under its own bias, closed form per plane; same formula evaluated
    # another way (brentq on u, no rom.statics): rounding, 1e-12
    rom = GyroscopeROM(DeviceParams(omega_rad_s=0.0))
    f = RomModel(DEVICE).frequencies(SPLIT).details
    assert f["sense_hz"] == pytest.approx(_closed_form_plane_hz(rom, "sense", 10.0), rel=1e-12)
    assert f["drive_hz"] == pytest.approx(_closed_form_plane_hz(rom, "drive", 12.0), rel=1e-12)
    assert f["v_dc_v"] == 10.0 and f["v_dc_drive_v"] == 12.0
    # spinning (F1): w_lo w_hi = sqrt(k_p k_q / (m_p m_q)) and w_lo^2 + w_hi^2 = k_p/m_p + k_q/m_q
    # + (G Om)^2 / (m_p m_q), with each tangent stiffness at its own bias (tune's identity, rom.tune)
    op = SPLIT.replace(omega_rad_s=5e3)
    spin = RomModel(DEVICE).rom(op)
    c, hz = spin.coeffs, 2 * math.pi * spin.kappa_s
    f = RomModel(DEVICE).frequencies(op).details
    ws, wd = f["sense_uncoupled_hz"] * hz, f["drive_uncoupled_hz"] * hz
    lo, hi = f["sense_hz"] * hz, f["drive_hz"] * hz
    assert lo * hi == pytest.approx(ws * wd, rel=1e-12)
    assert lo**2 + hi**2 == pytest.approx(ws**2 + wd**2 + (c.gyro * c.omega) ** 2 / (c.m_p * c.m_q), rel=1e-12)


def test_rom_par_carries_the_drive_bias_and_equal_biases_are_todays_vector():
    rom = GyroscopeROM(DeviceParams(v_dc_v=10.0, v_dc_drive_v=12.0))
    par = rom.par(35_000.0, 0.1)
    assert (par[2], par[4], par[5]) == (10.0, 0.0, 2.0)
    assert list(rom.par_at(35_000.0, rom.params.operating.replace(v_ac_v=0.1))) == list(par)
    equal = GyroscopeROM(DeviceParams()).par(35_000.0, 0.1)
    assert (equal[4], equal[5]) == (0.0, 0.0)


def test_tune_holds_the_other_electrode_at_its_own_bias():
    # a sense sweep on a device with 10.5 V on the drive electrode: the drive stays at 10.5 V;
    # at the matching bias both planes' frequencies agree (Brent to 1e-9 V: ~7e-8 Hz at 70 Hz/V;
    # measured 1.7e-9 Hz). The coupled pair of the closed form (F1) is compared to 1e-3 Hz only:
    # at the crossing its discriminant cancels, sqrt(eps) ~ 1e-8 of 35 kHz (measured 4.6e-4 Hz)
    from gyroval.rom.tune import frequencies_at, tune

    rom = GyroscopeROM(DeviceParams(omega_rad_s=0.0, v_dc_v=10.0, v_dc_drive_v=10.5))
    r = tune(rom, "sense", n_points=5)
    assert r.held_vdc_v == 10.5 and {p.vdc_drive_v for p in r.points} == {10.5}
    f = frequencies_at(rom, "sense", r.matching_vdc_v)
    assert f["drive_uncoupled_hz"] == pytest.approx(f["sense_uncoupled_hz"], abs=1e-6)
    assert f["drive_hz"] == pytest.approx(f["sense_hz"], abs=1e-3)


def test_rom_orbit_at_unequal_biases_through_the_protocol():
    # the protocol's ROM orbit equals the function's at the combined params (the same solve)
    from gyroval.rom.orbit import rom_periodic_orbit

    op = SPLIT.replace(omega_rad_s=100.0)
    model = RomModel(DEVICE)
    f = 0.985 * model.frequencies(op).drive_hz
    res = model.periodic_orbit(op, f, "rom-upper")
    ref = rom_periodic_orbit(DEVICE, op.replace(v_ac_v=0.1), f)
    assert res.outcome.value == "converged" and (res.q_max, res.p_max) == (ref.q_max, ref.p_max)
    # second method: the orbit oscillates about the static state under the same two biases
    # (rom.statics); measured: mean of the q extrema 1.8e-4 off (the oscillation's second-order
    # asymmetry), of p 7e-8; bounds 1e-3 and 1e-6. 12 V on the drive electrode: 1.5x the
    # deflection of 10 V, so the equal-bias statics are far off
    st = model.statics(op)
    assert 0.5 * (res.q_max + res.q_min) == pytest.approx(st.q, rel=1e-3)
    assert 0.5 * (res.p_max + res.p_min) == pytest.approx(st.p, rel=1e-6)
    assert st.q > 1.3 * model.statics(OperatingPoint(10.0)).q


# --- FEM ------------------------------------------------------------------------------------------
def test_fem_eigen_frequencies_at_unequal_biases_match_the_rom():
    # 4 elements, Omega = 0: eigen solve about the two-bias static state against the ROM's linear
    # frequencies at the same biases. Measured FEM/ROM - 1: sense +4.6e-7, drive -8.6e-7 (8
    # elements: -1.0e-6, -2.3e-6; at equal 10 V: +4.5e-7, +4.4e-7), the single-mode truncation and
    # mesh difference of tests/test_tune.py (~1e-6); bound 1e-5
    fem = FemProtocolModel(DEVICE, elements=4).frequencies(SPLIT)
    rom = RomModel(DEVICE).frequencies(SPLIT)
    assert fem.details["method"] == "eigen (Omega = 0)" and fem.details["v_dc_drive_v"] == 12.0
    assert fem.sense_hz == pytest.approx(rom.sense_hz, rel=1e-5)
    assert fem.drive_hz == pytest.approx(rom.drive_hz, rel=1e-5)
    # each plane follows its own electrode only (Omega = 0: the planes couple through the beam's
    # geometric nonlinearity, ~(w/L)^2): the drive frequency is the one at 12 V on both, the sense
    # one the one at 10 V on both; measured 6.7e-10 and 2.7e-9, bound 1e-7
    both12 = FemProtocolModel(DEVICE, elements=4).frequencies(OperatingPoint(12.0, omega_rad_s=0.0))
    both10 = FemProtocolModel(DEVICE, elements=4).frequencies(OperatingPoint(10.0, omega_rad_s=0.0))
    assert fem.drive_hz == pytest.approx(both12.drive_hz, rel=1e-7)
    assert fem.sense_hz == pytest.approx(both10.sense_hz, rel=1e-7)
    assert fem.drive_hz < both10.drive_hz * (1 - 1e-3)  # 12 V softens the drive plane (by 2.4e-3)


def test_fem_ringdown_frequencies_at_unequal_biases_match_the_rom():
    # spinning (100 rad/s): the ring-down fit of the two split modes (4 elements, ~14 s) against
    # the ROM's gyroscopic frequencies at (10 V, 12 V). 12 V puts the drive mode 154 Hz below
    # the sense one (the pairing follows the ROM's). Measured FEM/ROM - 1: sense -1.0e-7, drive
    # -2.0e-6 (the eigen difference above plus the fit's ~1e-7); bound 1e-5
    op = SPLIT.replace(omega_rad_s=100.0)
    fem = FemProtocolModel(DEVICE, elements=4).frequencies(op)
    rom = RomModel(DEVICE).frequencies(op)
    assert fem.details["fit_quality"] == "ok" and fem.details["v_dc_drive_v"] == 12.0
    assert fem.sense_hz == pytest.approx(rom.sense_hz, rel=1e-5)
    assert fem.drive_hz == pytest.approx(rom.drive_hz, rel=1e-5)
    assert rom.drive_hz < rom.sense_hz - 100.0


def test_fem_orbit_at_unequal_biases_matches_the_rom():
    # the ROM's drive resonance at (10 V, 12 V), Omega = 100 rad/s, v_ac = 0.1 V: FEM periodic
    # orbit (4 elements, 300 steps per period) against the single-mode ROM's, as
    # tests/test_fem_rectangular.py does at equal biases. Measured FEM/ROM - 1: q_max -1.6e-4,
    # q_min +6.3e-5 (bound 1e-3); p_max -3.0e-4, p_min -7.8e-4: the sense side, the small
    # Coriolis motion about the static deflection, carries the single-mode ROM's static
    # truncation (the 3-mode ROM: -8.7e-5, +2.4e-4), bound 2e-3
    op = SPLIT.replace(omega_rad_s=100.0)
    f = RomModel(DEVICE).frequencies(op).drive_hz
    rom = RomModel(DEVICE).periodic_orbit(op, f)
    fem = FemProtocolModel(DEVICE, elements=4, steps_per_period=300).periodic_orbit(op, f)
    assert fem.outcome.value == "converged" and fem.residual < 1e-8
    for key, tol in (("q_max", 1e-3), ("q_min", 1e-3), ("p_max", 2e-3), ("p_min", 2e-3)):
        assert getattr(fem, key) == pytest.approx(getattr(rom, key), rel=tol), key
    # the drive bias acts on the orbit: at 10 V on both the resonance lies 173 Hz higher
    assert f < RomModel(DEVICE).frequencies(OperatingPoint(10.0, omega_rad_s=100.0)).drive_hz - 100.0


# --- CLI ------------------------------------------------------------------------------------------
def test_cli_vdc_drive_reaches_the_analyses(capsys):
    assert main(["static", "--vdc", "10", "--vdc-drive", "12", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    ref = RomModel(DEVICE).statics(SPLIT.replace(omega_rad_s=100.0))
    assert d["v_dc_drive_v"] == 12.0 and d["drive_deflection_m"] == ref.drive_deflection_m
    assert main(["modes", "--omega", "0", "--vdc-drive", "12", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert (d["v_dc_v"], d["v_dc_drive_v"], d["drive_hz"]) == (10.0, 12.0, RomModel(DEVICE).frequencies(SPLIT).drive_hz)
    assert main(["simulate", "--freq-hz", "30000", "--vdc-drive", "12", "--max-periods", "30", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    ref = RomModel(DEVICE).transient(SPLIT.replace(omega_rad_s=100.0), 30_000.0, max_periods=30)
    assert (d["v_dc_drive_v"], d["q_max"]) == (12.0, ref.q_max)
    # the FEM (eigen at Omega = 0) and the ROM orbit: the function results at the same biases
    assert main(["modes", "--model", "fem", "--elements", "2", "--omega", "0", "--vdc-drive", "12", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert (d["v_dc_drive_v"], d["drive_hz"]) == (12.0, FemProtocolModel(DEVICE, elements=2).frequencies(SPLIT).drive_hz)
    op = SPLIT.replace(omega_rad_s=100.0)
    f = round(0.985 * RomModel(DEVICE).frequencies(op).drive_hz, 3)
    assert main(["orbit", "--freq-hz", str(f), "--vdc-drive", "12", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert (d["v_dc_drive_v"], d["q_max"]) == (12.0, RomModel(DEVICE).periodic_orbit(op, f).q_max)
    # equal biases: no new key (today's JSON)
    assert main(["static", "--vdc", "10", "--json"]) == 0
    assert "v_dc_drive_v" not in json.loads(capsys.readouterr().out)


def test_cli_bad_vdc_drive_is_a_usage_error_naming_the_option(capsys):
    assert main(["static", "--vdc-drive", "1e6"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("gyroval") and "--vdc-drive = 1000000.0: out of range" in err


# --- no "None means the device's value" ---------------------------------------------------------
OPERATING_NAME = re.compile(r"(v_dc|v_ac|vdc|vac|omega)")
#: OperatingPoint's constructor: None says which of its two spellings (one bias or two) is used
ALLOWED = {("rom/device.py", "__init__")}


def none_defaults(source: str, path: str) -> list[str]:
    """'path:line name(arg)' for every function argument named like an operating-point value
    (v_dc*, v_ac*, vdc*, vac*, omega*) whose default is None."""
    out = []
    for node in ast.walk(ast.parse(source)):
        if not isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) or (path, node.name) in ALLOWED:
            continue
        a = node.args
        pos = a.posonlyargs + a.args
        pairs = list(zip(pos[len(pos) - len(a.defaults):], a.defaults)) + list(zip(a.kwonlyargs, a.kw_defaults))
        out += [f"{path}:{node.lineno} {node.name}({arg.arg})" for arg, d in pairs
                if d is not None and isinstance(d, ast.Constant) and d.value is None
                and OPERATING_NAME.search(arg.arg)]
    return out


def test_the_check_finds_a_none_default():
    src = "def simulate(params, freq_hz, v_ac_v=None, *, omega_rad_s: float | None = None, x0=None): pass\n"
    assert none_defaults(src, "x.py") == ["x.py:1 simulate(v_ac_v)", "x.py:1 simulate(omega_rad_s)"]


def test_no_analysis_defaults_an_operating_value_to_none():
    found = []
    for pkg in ("rom", "fem"):
        for f in sorted((ROOT / pkg).rglob("*.py")):
            rel = f.relative_to(ROOT).as_posix()
            found += none_defaults(f.read_text(), rel)
    assert found == [], found
