"""Rate response of the ROM: the sense amplitude against the base rate Omega, checked against the
linear closed form.

rom.rate.rate_response continues the periodic orbit in Omega from 0 to 1 rad/s at the drive
frequency of the gyroscopic drive resonance at Omega = 100 rad/s (docs/rom-derivation.md,
section 12). At v_ac = 1 mV the orbit is linear to
(amplitude)^2, so the sense CoM first harmonic must equal the closed form of (R1-R2) linearised
about the statics,

    [H_p, -i w G Om; i w G Om, H_q] (P, Q) = (0, F),   H = k_eff - w^2 m + i w c,
    P = i w G Om F / (H_p H_q - w^2 G^2 Om^2),   F = 2 nu psi_Z V_DC v_ac / (1 - psi_Z q0)^2,

within 5e-8 for the scale factor and 1e-7 at every rate (the electrostatic nonlinearity leaves
7.5e-9 in the scale factor at 1 mV, growing as v_ac^2).

    python examples/rate_response.py [--out DIR]
"""

import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from gyroval.rom.device import Device, OperatingPoint  # noqa: E402
from gyroval.rom.interface import RomModel  # noqa: E402
from gyroval.rom.rate import RateOptions, line_through_zero, rate_response  # noqa: E402
from gyroval.rom.statics import static_equilibrium  # noqa: E402

V_AC = 1e-3          # V: the linear limit
OMEGA_MAX = 1.0      # rad/s


def closed_form_sense_gap(rom0, freq_hz: float, v_ac: float, omega: float) -> complex:
    """Sense CoM first harmonic (gap units) of the linearised single-mode ROM (module docstring)."""
    rom = rom0.at_operating_point(omega_rad_s=omega)
    c, st = rom.coeffs, static_equilibrium(rom)
    p0, q0 = st.sense.coordinate, st.drive.coordinate
    kp, kq = rom.linear_stiffness(p0, q0, rom.params.v_dc_v, rom.params.v_dc_drive_v)
    w, g = float(rom.om_from_hz(freq_hz)), c.gyro * c.omega
    hp, hq = kp - w * w * c.m_p + 1j * w * c.c_p, kq - w * w * c.m_q + 1j * w * c.c_q
    f = 2 * c.nu * c.psi_com * rom.params.v_dc_v * v_ac / (1 - c.psi_com * q0) ** 2
    return c.phi_com * 1j * w * g * f / (hp * hq - w * w * g * g)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("examples-out"), help="output folder (default: examples-out)")
    args = ap.parse_args()

    op = OperatingPoint(10.0, v_ac_v=V_AC, omega_rad_s=100.0)  # drive resonance at 100 rad/s
    rom = RomModel(Device()).rom(op)                       # the GyroscopeROM at op
    res = rate_response(rom, RateOptions(v_ac_v=V_AC, omega_max_rad_s=OMEGA_MAX))
    om = res.array("omega_rad_s")
    amp = res.array("sense_amplitude_gap")
    cf = np.array([abs(closed_form_sense_gap(rom, res.freq_hz, V_AC, o)) for o in om])
    sf_cf = line_through_zero(om[1:], cf[1:]) * rom.params.gap_m
    worst = float(np.max(np.abs(amp[1:] / cf[1:] - 1)))
    print(f"drive frequency {res.freq_hz:.3f} Hz, v_ac = {V_AC} V, {len(om)} orbits over 0..{OMEGA_MAX} rad/s "
          f"({res.stop_reason})")
    print(f"scale factor: continuation {res.scale_factor_m_per_rad_s:.6e} m/(rad/s), "
          f"closed form {sf_cf:.6e} m/(rad/s), relative difference {res.scale_factor_m_per_rad_s / sf_cf - 1:+.1e}")
    print(f"sense amplitude, largest relative difference from the closed form: {worst:.1e} "
          "(source: the electrostatic nonlinearity, ~v_ac^2)")
    assert om[0] == 0.0 and om[-1] == OMEGA_MAX and len(om) >= 20, om
    assert abs(res.scale_factor_m_per_rad_s / sf_cf - 1) < 5e-8
    assert worst < 1e-7, worst

    args.out.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(5, 3.4))
    ax.plot(om, amp * rom.params.gap_m * 1e12, "o", ms=3, label="ROM, continuation in Omega")
    ax.plot(om, cf * rom.params.gap_m * 1e12, "-", lw=1, label="linear closed form")
    ax.set(xlabel="Omega (rad/s)", ylabel="sense CoM amplitude (pm)", title=f"rate response, v_ac = {V_AC} V")
    ax.legend()
    fig.tight_layout()
    fig.savefig(args.out / "rate_response.png", dpi=100)
    plt.close(fig)
    (args.out / "rate_response.json").write_text(json.dumps(
        {"freq_hz": res.freq_hz, "v_ac_v": V_AC, "omega_rad_s": om.tolist(), "sense_amplitude_m":
         res.array("sense_amplitude_m").tolist(), "closed_form_m": (cf * rom.params.gap_m).tolist(),
         "scale_factor_m_per_rad_s": res.scale_factor_m_per_rad_s, "closed_form_scale_factor_m_per_rad_s": sf_cf},
        indent=1))
    print(f"wrote {args.out / 'rate_response.png'}, {args.out / 'rate_response.json'}")


if __name__ == "__main__":
    main()
