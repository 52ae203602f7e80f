"""Record the single-mode ROM's numbers with the code of commit b1b8f65 (before the N-mode ROM).

Run once from the repository root: ``python tests/data/record_single_mode_reference.py``; it writes
tests/data/single_mode_reference.json, which tests/test_nmode_reference.py compares the N = 1 ROM
against (coefficients, rhs/Jacobians, frequencies, statics, a transient, FRC folds).
"""

import json
from pathlib import Path

import numpy as np

from gyroval.rom.frc import FrcOptions, frequency_response
from gyroval.rom.frequencies import linear_frequencies
from gyroval.rom.model import GyroscopeROM
from gyroval.rom.params import DeviceParams
from gyroval.rom.simulate import SimulationOptions, simulate_steady
from gyroval.rom.statics import static_equilibrium

#: a second device: longer, wider tip body, CoM 40 um beyond the beam end, faster spin
SECOND_DEVICE = DeviceParams(tip_length_m=80e-6, tip_width_m=30e-6, eccentricity_m=40e-6, omega_rad_s=300.0)
X = np.array([0.05, -0.03, 0.2, -0.1])


def record(params: DeviceParams) -> dict:
    rom = GyroscopeROM(params)
    par = rom.par(34_700.0, 1.0)
    t = 1.3
    out = {"coeffs": rom.coeffs.to_dict(), "frequencies": linear_frequencies(params, rom),
           "rhs": rom.rhs(t, X, par).tolist(), "jac_x": rom.jac_x(t, X, par).tolist(),
           "jac_par": rom.jac_par(t, X, par).tolist(), "jac_t": rom.jac_t(t, X, par).tolist()}
    out["static"] = {}
    for v in (0.0, 10.0, 30.0, 45.0):
        st = static_equilibrium(rom.at_operating_point(v_dc_v=v))
        out["static"][f"{v:g}"] = {"pullin_voltage_v": st.pullin_voltage_v, "has_equilibrium": st.has_equilibrium,
                                   "sense_deflection_m": st.sense.deflection_m,
                                   "drive_deflection_m": st.drive.deflection_m,
                                   "sense_coordinate": st.sense.coordinate, "drive_coordinate": st.drive.coordinate}
    res = simulate_steady(rom, 34_600.0, 1.0, options=SimulationOptions(max_periods=3000))
    out["simulate"] = res.to_dict()
    return out


def main() -> None:
    data = {"default": record(DeviceParams())}
    curve = frequency_response(GyroscopeROM(DeviceParams()), 1.0, FrcOptions(freq_min_hz=34_550.0, freq_max_hz=34_760.0))
    data["default"]["frc_1v_folds"] = [{k: sp[k] for k in ("freq_hz", "p_max", "q_max", "q_min")} for sp in curve.folds()]
    data["default"]["frc_1v_points"] = len(curve.points)
    data["second"] = record(SECOND_DEVICE)
    path = Path(__file__).with_name("single_mode_reference.json")
    path.write_text(json.dumps(data, indent=1) + "\n")
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
