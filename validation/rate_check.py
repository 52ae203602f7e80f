"""The ROM's rate response (rom.rate) checked against FEM periodic orbits (fem.orbit) at a few
rates of the ROM branch: sense and drive half peak-to-peak beam-end amplitudes (p_max - p_min)/2,
(q_max - q_min)/2 (gap units and m), and the scale factor through zero of each model's points.

The measure is the one both models give directly (the FEM orbit's per-period extrema); the
ROM's value at each checked rate is its branch point's, so the FEM runs at exactly that Omega.
"""

from __future__ import annotations

import numpy as np

from gyroval.fem.orbit import periodic_orbit
from gyroval.fem.settings import STEPS_PER_PERIOD, Quiet
from gyroval.rom.params import DeviceParams
from gyroval.rom.rate import RateResponse, line_through_zero


def check_indices(rate: RateResponse, n_rates: int) -> list[int]:
    """Indices of ``n_rates`` branch points spread over 0 < Omega <= max (the last included)."""
    om = rate.array("omega_rad_s")
    cand = np.nonzero(om > 0)[0]
    if len(cand) == 0 or n_rates < 1:
        return []
    picks = np.linspace(0, len(cand) - 1, n_rates + 1)[1:] if n_rates < len(cand) else np.arange(len(cand))
    return sorted({int(cand[int(round(k))]) for k in picks})


def fem_rate_checks(params: DeviceParams, rate: RateResponse, n_rates: int = 3, n_elements: int = 4,
                    steps_per_period: int = STEPS_PER_PERIOD) -> dict:
    """FEM periodic orbits (``n_elements``, started from the ROM's orbit at each rate) at
    ``n_rates`` rates of ``rate``; per rate the two models' half peak-to-peak amplitudes and
    their relative difference, and both scale factors (m per rad/s, beam end)."""
    g = params.gap_m
    rows = []
    for k in check_indices(rate, n_rates):
        pt = rate.points[k]
        dev = params.replace(omega_rad_s=pt.omega_rad_s, v_ac_v=rate.v_ac_v)
        with Quiet():
            fem = periodic_orbit(dev, rate.freq_hz, rate.v_ac_v, model="fem", n_elements=n_elements,
                                 start="rom-upper", steps_per_period=steps_per_period)
        rom_s, rom_d = (pt.p_max - pt.p_min) / 2, (pt.q_max - pt.q_min) / 2
        fem_s, fem_d = (fem.p_max - fem.p_min) / 2, (fem.q_max - fem.q_min) / 2
        rows.append({"omega_rad_s": pt.omega_rad_s, "outcome": fem.outcome, "residual": fem.residual,
                     "periods_integrated": fem.periods_integrated, "wall_s": fem.wall_s,
                     "rom_sense_half_pp_m": rom_s * g, "fem_sense_half_pp_m": fem_s * g,
                     "sense_rel_diff": fem_s / rom_s - 1.0,
                     "rom_drive_half_pp_m": rom_d * g, "fem_drive_half_pp_m": fem_d * g,
                     "drive_rel_diff": fem_d / rom_d - 1.0, "fem_stable": fem.stable, "rom_stable": pt.stable})
    ok = [r for r in rows if r["outcome"] == "converged"]
    out = {"v_ac_v": rate.v_ac_v, "freq_hz": rate.freq_hz, "elements": n_elements,
           "steps_per_period": steps_per_period, "rates": rows}
    if ok:
        om = np.array([r["omega_rad_s"] for r in ok])
        sf_rom = line_through_zero(om, np.array([r["rom_sense_half_pp_m"] for r in ok]))
        sf_fem = line_through_zero(om, np.array([r["fem_sense_half_pp_m"] for r in ok]))
        out.update(rom_scale_factor_m_per_rad_s=sf_rom, fem_scale_factor_m_per_rad_s=sf_fem,
                   scale_factor_rel_diff=sf_fem / sf_rom - 1.0, max_fem_residual=max(r["residual"] for r in ok))
    return out
