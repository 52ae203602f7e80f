"""The ROM's mode-matching bias (rom.tune) against the FEM's (its frequencies through the model
protocol, a bias per electrode) at Omega = 0: the FEM's matching bias is the root of its
f_drive - f_sense (Brent, rom.tune.matching_bias), bracketed around the ROM's."""

from __future__ import annotations

from gyroval.rom.device import OperatingPoint
from gyroval.rom.model import GyroscopeROM
from gyroval.rom.params import DeviceParams
from gyroval.rom.tune import biases, frequencies_at, matching_bias, tune

from gyroval.validation.models import model_for

#: half-width of the FEM's bracket around the ROM's matching bias, V (ROM and FEM frequencies
#: differ by ~1e-6 = 0.035 Hz, the split moves ~70 Hz/V: 5e-4 V)
BRACKET_V = 0.05


def fem_matching_check(params: DeviceParams, sweep: str = "drive", n_elements: int = 8) -> dict:
    """ROM and FEM matching biases at Omega = 0 (V), their relative difference, FEM evaluations."""
    p0 = params.replace(omega_rad_s=0.0)
    rom = GyroscopeROM(p0)
    v_rom = tune(rom, sweep, n_points=2).matching_vdc_v
    calls, fem = [], model_for("fem", p0.device, elements=n_elements)

    def fem_difference(v: float) -> float:
        vs, vd = biases(rom, sweep, v)
        r = fem.frequencies(OperatingPoint(v_dc_sense_v=vs, v_dc_drive_v=vd, v_ac_v=p0.v_ac_v, omega_rad_s=0.0))
        calls.append((v, r.sense_hz, r.drive_hz))
        return r.drive_hz - r.sense_hz

    v_fem = matching_bias(fem_difference, v_rom - BRACKET_V, v_rom + BRACKET_V)
    out = {"sweep": sweep, "elements": n_elements, "rom_matching_vdc_v": v_rom,
           "fem_matching_vdc_v": float("nan") if v_fem is None else v_fem, "fem_evaluations": len(calls)}
    out["rel_diff"] = out["fem_matching_vdc_v"] / v_rom - 1.0
    return out


def fem_split_check(params: DeviceParams, sweep: str = "drive", n_elements: int = 8, periods: int = 150) -> dict:
    """Spinning: the FEM's two natural frequencies from a ring-down of ``periods`` periods (the
    protocol's FEM frequencies at Omega != 0: corrected for damping and the integrator, 600 steps
    per period) at the ROM's matching biases, and their split against the ROM's smallest split (Hz)."""
    rom = GyroscopeROM(params)
    res = tune(rom, sweep, n_points=2)
    vs, vd = biases(rom, sweep, res.matching_vdc_v)
    fem = model_for("fem", params.device, elements=n_elements, ringdown_periods=periods)
    r = fem.frequencies(OperatingPoint(v_dc_sense_v=vs, v_dc_drive_v=vd, v_ac_v=params.v_ac_v,
                                       omega_rad_s=params.omega_rad_s))
    f = sorted((r.sense_hz, r.drive_hz))
    rom_f = frequencies_at(rom, sweep, res.matching_vdc_v)
    rom_lo, rom_hi = sorted((rom_f["sense_hz"], rom_f["drive_hz"]))
    return {"sweep": sweep, "elements": n_elements, "omega_rad_s": params.omega_rad_s,
            "matching_vdc_v": res.matching_vdc_v, "rom_min_split_hz": res.min_split_hz,
            "fem_split_hz": f[1] - f[0], "split_rel_diff": (f[1] - f[0]) / res.min_split_hz - 1.0,
            "fem_hz": f, "rom_hz": [rom_lo, rom_hi], "fit_quality": r.details["fit_quality"],
            "wall_s": r.details["wall_s"]}
