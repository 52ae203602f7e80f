"""Statics and static pull-in of the ROM."""

import numpy as np
import pytest
from scipy.optimize import fsolve

from gyroval.rom.model import PAR_INDEX, GyroscopeROM
from gyroval.rom.modes import sense_plane, static_flexibility
from gyroval.rom.params import DeviceParams
from gyroval.rom.statics import static_equilibrium

ROM = GyroscopeROM(DeviceParams())


def static_residual(rom: GyroscopeROM, z, v_dc_v: float) -> np.ndarray:
    """Accelerations of the equations of motion (R5, rom.rhs) at rest at z (2N,), v_ac = 0, both
    electrodes at v_dc_v: the static residual by the product's right-hand side (second method)."""
    x = np.concatenate([np.asarray(z, dtype=float), np.zeros(rom.n_dof)])
    par = rom.par(0.0, 0.0)
    par[PAR_INDEX["v_dc"]], par[PAR_INDEX["dv_drive"]] = v_dc_v, 0.0
    return rom.rhs(0.0, x, par)[rom.n_dof:]


def test_equilibrium_satisfies_the_equations_of_motion():
    st = static_equilibrium(ROM)
    res = static_residual(ROM, [st.sense.coordinate, st.drive.coordinate], 10.0)
    assert np.max(np.abs(res)) < 1e-13  # residual of (R1-R2) at rest, O(1) terms cancel to rounding
    assert st.sense.deflection_m == pytest.approx(st.sense.coordinate * ROM.coeffs.phi_com * 2e-6, rel=1e-14)


def test_pullin_is_the_fold_of_the_static_branch():
    # Second method: continue the static solution in V by Newton (fsolve) and bisect on the
    # existence of a stable equilibrium; the last V with a solution approaches V_PI from below.
    c = ROM.coeffs
    v_pi = static_equilibrium(ROM).sense.pullin_voltage_v

    def solvable(v):
        p, info, ier, _ = fsolve(lambda p: static_residual(ROM, [p[0], 0.0], v)[:1], [0.05], full_output=True)
        u = c.phi_com * p[0]
        return ier == 1 and 0 <= u < 1 / 3 + 1e-9 and abs(static_residual(ROM, [p[0], 0.0], v)[0]) < 1e-12
    lo, hi = 30.0, 45.0
    assert solvable(lo) and not solvable(hi)
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if solvable(mid) else (lo, mid)
    assert lo == pytest.approx(v_pi, rel=1e-5)  # Newton struggles near the fold (sqrt singularity)
    # at the fold the tangent stiffness vanishes and u = 1/3 (closed form of u (1-u)^2)
    p_fold = (1 / 3) / c.phi_com
    kp, _ = ROM.linear_stiffness(p_fold, 0.0, v_pi, v_pi)
    assert abs(kp) < 1e-12 * c.k_p


def test_pullin_voltage_parallel_plate_formula():
    # Lumped parallel-plate actuator: V_PI = sqrt(8 k g^3 / (27 eps A)) with k the ROM's static stiffness
    # at the CoM in SI: k_p E I_y / (L^3 phiY^2) (spin softening at 100 rad/s is 1e-8 relative).
    p = DeviceParams()
    c = ROM.coeffs
    k_si = (c.k_p - c.omega**2 * c.s_p) * p.youngs_modulus_pa * p.second_moment_y_m4 / (p.beam_length_m**3 * c.phi_com**2)
    v_ref = np.sqrt(8 * k_si * p.gap_m**3 / (27 * p.permittivity_f_m * p.electrode_area_m2))
    assert static_equilibrium(ROM).sense.pullin_voltage_v == pytest.approx(v_ref, rel=1e-12)


def test_single_mode_statics_close_to_exact_beam_statics():
    # Exact Euler-Bernoulli statics (closed-form CoM flexibility) versus the single dynamic mode:
    # Galerkin with one mode is stiffer (Ritz bound); for this tip-heavy beam the mode is near static.
    p = DeviceParams(omega_rad_s=0.0, rotary_inertia=False)
    rom = GyroscopeROM(p)
    c = rom.coeffs
    k_exact = 1.0 / static_flexibility(sense_plane(p))  # units E I / L^3 at the CoM
    k_rom = c.k_p / c.phi_com**2
    assert k_rom > k_exact
    # measured 2.23e-3: the single-mode static pull-in voltage is 0.11 % above the exact beam's
    assert k_rom / k_exact - 1 < 3e-3


def test_no_equilibrium_is_a_result_not_a_crash():
    st = static_equilibrium(ROM.at_operating_point(v_dc_v=45.0))
    assert not st.has_equilibrium
    assert "no static equilibrium" in st.sense.reason
    assert np.isnan(st.sense.deflection_m)
    assert st.pullin_voltage_v == pytest.approx(39.5467, rel=1e-4)


def test_spin_softening_lowers_pullin():
    fast = GyroscopeROM(DeviceParams(omega_rad_s=5e4))
    assert static_equilibrium(fast).pullin_voltage_v < static_equilibrium(ROM).pullin_voltage_v


def test_beam_pullin_vs_rom_pullin():
    from gyroval.rom.statics import beam_pullin_voltage_v
    p = DeviceParams(omega_rad_s=0.0)
    v_beam = beam_pullin_voltage_v(p, "sense")
    v_rom = static_equilibrium(GyroscopeROM(p)).sense.pullin_voltage_v
    # V_PI ~ sqrt(k): the ROM's CoM stiffness is 0.223 % above the exact one -> V_PI +0.111 %
    assert v_rom / v_beam - 1 == pytest.approx(np.sqrt(1.00223) - 1, abs=1e-5)
