"""FEM with a rectangular beam (a != b, fem.anisotropic) against exact Euler-Bernoulli values,
closed-form statics and the ROM, at a/b = 0.95 and 1.05."""

import math

import numpy as np
import pytest
import exudyn as exu
from exudyn.itemInterface import ObjectGenericODE2
from scipy.optimize import brentq

from gyroval import fem as an
from gyroval.fem import convergence as cv
from gyroval.fem.anisotropic import DrivePlaneCorrection, hermite_scalar_matrices
from gyroval.fem.orbit import periodic_orbit
from gyroval.rom.orbit import rom_periodic_orbit
from gyroval.fem.settings import Quiet, dynamic_settings
from gyroval.rom import modes
from gyroval.rom.frequencies import linear_frequencies
from gyroval.rom.params import DeviceParams

RATIOS = (0.95, 1.05)


def _device(ratio: float, **kw) -> DeviceParams:
    """a/b = ratio by the width a (along y, sense); b = 5 um as on the default device."""
    return DeviceParams(beam_width_m=5e-6 * ratio, **kw)


@pytest.fixture(scope="module", params=RATIOS)
def rows(request):
    p = _device(request.param)
    ref = cv.exact_reference(p.device)
    return request.param, [cv.evaluate(p.device, "cable", n, ref) for n in (2, 4, 8, 16)]


def test_first_frequencies_at_8_elements_against_exact(rows):
    # target <= 1e-6 at 8 elements; cubic Hermite in both planes (cable E I_z plus the
    # drive-plane correction on the same Hermite field): measured +8.6e-8 .. +1.09e-7, as the
    # square beam's +1.01e-7; 2e-7 leaves a 2x margin and still fails a wrong I_y (1e-3 error)
    ratio, r = rows
    r8 = r[2]
    assert abs(r8.sense_rel_error) < 2e-7 and abs(r8.drive_rel_error) < 2e-7
    assert r8.sense_rel_error > 0 and r8.drive_rel_error > 0  # consistent mass: bounds from above
    # the planes really differ: a/b = 1.05 stiffens the sense plane by ~5 % relative to drive
    assert (r8.sense_hz > r8.drive_hz) == (ratio > 1.0)


def test_both_planes_converge_at_fourth_order(rows):
    # theory 4 (cubic Hermite); measured 3.9-4.0 over 2..16 elements (errors above the 5e-8 floor)
    _, r = rows
    h = [x.h_m for x in r]
    for q in ("sense_rel_error", "drive_rel_error"):
        assert 3.7 < cv.observed_rate(h, [getattr(x, q) for x in r]) < 4.3


def test_static_flexibility_is_nodally_exact(rows):
    # Hermite elements are nodally exact for end loads; measured <= 2e-11 (round-off)
    _, r = rows
    for x in r:
        assert abs(x.static_y_rel_error) < 1e-9 and abs(x.static_z_rel_error) < 1e-9


@pytest.mark.parametrize("ratio", RATIOS)
def test_static_deflection_under_vdc_per_plane(ratio):
    # point force eps0 A V^2/(2 (g-d)^2) at the CoM with each plane's exact flexibility (E I_z
    # sense, E I_y drive); Newton's absolute tolerance bounds the error by 1e-5 (as the square
    # beam, measured 7e-9 there); the two planes differ by ~15 % at a/b = 1.05
    p = _device(ratio)
    E, L, g = p.youngs_modulus_pa, p.beam_length_m, p.gap_m
    c = p.permittivity_f_m * p.electrode_area_m2 / 2
    st = an.static_equilibrium(*p.parts, 8)
    assert st.has_equilibrium
    for plane, inertia, got in ((modes.sense_plane(p), p.second_moment_z_m4, st.sense_deflection_m),
                                (modes.drive_plane(p), p.second_moment_y_m4, st.drive_deflection_m)):
        flex = modes.static_flexibility(plane) * L**3 / (E * inertia)
        d = brentq(lambda d: d - flex * c * p.v_dc_v**2 / (g - d) ** 2, 0, g / 3, xtol=1e-24, rtol=1e-15)
        assert got == pytest.approx(d, rel=1e-5)


@pytest.mark.parametrize("ratio", RATIOS)
def test_modes_about_static_equilibrium_match_rom(ratio):
    # V_DC = 10 V, Omega = 0: FEM (8 elements) against the single-mode ROM; the square beam's
    # difference is 1.0e-6 (the ROM's mode-shape truncation), bounded by 5e-6 as there; the
    # split (~1.8 kHz) then agrees to 5e-6 x 35 kHz / 1.8 kHz ~ 1e-4 of itself
    p = _device(ratio, omega_rad_s=0.0)
    fem, rom = an.modes(*p.parts, 8), linear_frequencies(p)
    assert fem.sense_hz == pytest.approx(rom["sense_hz"], rel=5e-6)
    assert fem.drive_hz == pytest.approx(rom["drive_hz"], rel=5e-6)
    assert fem.sense_hz - fem.drive_hz == pytest.approx(rom["sense_hz"] - rom["drive_hz"], rel=2e-4)


def _system_jacobian(model, t: float, factors: tuple[float, float]) -> np.ndarray:
    """exudyn's Jacobian of the ODE2 right-hand side at a random state and time t (model units)."""
    mbs = model.mbs
    n = mbs.systemData.ODE2Size()
    solver = exu.MainSolverImplicitSecondOrder()
    solver.InitializeSolver(mbs, dynamic_settings(model.n_elements, 0.01, 10))
    rng = np.random.default_rng(1)
    mbs.systemData.SetODE2Coordinates(list(1e-3 * rng.standard_normal(n)), exu.ConfigurationType.Current)
    mbs.systemData.SetODE2Coordinates_t(list(1e-3 * rng.standard_normal(n)), exu.ConfigurationType.Current)
    mbs.systemData.SetTime(t, exu.ConfigurationType.Current)
    solver.ComputeJacobianODE2RHS(mbs, factors[0], factors[1], 1.0)
    return solver.GetSystemJacobian()[:n, :n]


def test_analytic_jacobian_equals_numerical(monkeypatch):
    # spinning (5e4 rad/s, base angle 1.5 rad at t = 30 us): the correction's jacobianUserFunction
    # against exudyn's own numerical differentiation of its force user function (built without
    # the Jacobian function); entries are up to 1.7e8, round-off of the differences ~1e-5
    p = _device(1.05)
    p, opts = p.replace(omega_rad_s=5e4), an.FemOptions(n_elements=2, electrostatics=False)
    analytic = an.build_model(*p.parts, opts)

    def add_without_jacobian(self, mbs, nodes):
        zero = np.zeros((self.n_coords, self.n_coords))
        return mbs.AddObject(ObjectGenericODE2(nodeNumbers=nodes[1:], massMatrix=zero, forceUserFunction=self.force,
                                               massMatrixUserFunction=self.mass_matrix))

    monkeypatch.setattr(DrivePlaneCorrection, "add_to", add_without_jacobian)
    numerical = an.build_model(*p.parts, opts)
    for factors in ((1.0, 0.0), (0.0, 1.0)):
        a, b = _system_jacobian(analytic, 30.0, factors), _system_jacobian(numerical, 30.0, factors)
        assert np.abs(a - b).max() < 1e-12 * np.abs(b).max()


def test_rotating_matrices_from_harmonics_equal_direct():
    # the cached X0 + X1 cos 2theta + X2 sin 2theta against the direct n n^T products (exact
    # algebra; round-off only)
    d = DrivePlaneCorrection(3, 300.0, 1.3, 0.7, 0.2, 0.003)
    for t in (0.0, 17.3, 1234.5):
        m, jq, jv = d.matrices_at(0.003 * t)
        direct = np.hstack([m, -jq, -jv])
        assert np.abs(direct - d.mass_and_jacobians_at(t)).max() < 1e-12 * np.abs(direct).max()


def test_hermite_matrices_integrate_polynomials_exactly():
    # K0 on the nodal values of x^3 (exactly representable): int (6x)^2 = 12 L^3; M0: int (3x^2)^2 = 9 L^5 / 5
    k0, m0 = hermite_scalar_matrices(3, 2.0)
    x = np.linspace(0.0, 2.0, 4)
    u = np.ravel(np.column_stack([x**3, 3 * x**2]))
    assert u @ k0 @ u == pytest.approx(12 * 2.0**3, rel=1e-12)
    assert u @ m0 @ u == pytest.approx(9 * 2.0**5 / 5, rel=1e-12)


def test_quality_factor_of_each_plane():
    # one beta per plane (beta_d E I_y through the correction): each first mode has Q = 200;
    # generalized-alpha (rho_inf 0.9) shifts it by < 1e-4 (measured 200.013 / 200.014); 1e-3
    # fails the square beam's shared beta (Q off by -+2.4 % at a/b = 1.05)
    r = an.ringdown(*(_device(1.05).replace(omega_rad_s=0.0, v_dc_v=0.0)).parts, 4, periods=50, steps_per_period=300)
    assert r.quality_factors == pytest.approx([200.0, 200.0], rel=1e-3)


def test_gyroscopic_frequencies_at_high_spin_match_rom():
    # Omega = 3000 rad/s turns the stiff axis by 2.7 rad over the record: a correction that did not
    # turn with the base would move the modes by the 5 % split. Ring-down (4 elements, 300 steps per
    # period, integrator correction to leading order) against the ROM's gyroscopic frequencies:
    # measured +1.5e-5 / +1.2e-5, the square beam's +1.1e-5 / +1.2e-5 at the same settings (mesh
    # 1.7e-6, the rest the record and the correction's leading order); bound 3e-5
    p = _device(1.05, omega_rad_s=3000.0, v_dc_v=0.0)
    rom = linear_frequencies(p)
    r = an.ringdown(*p.parts, 4, periods=60, steps_per_period=300)
    fn = r.frequencies_hz / np.sqrt(1 - r.damping_ratios**2) * (1 + (2 * math.pi / 300) ** 2 / 12)
    assert sorted(fn) == pytest.approx(sorted([rom["sense_hz"], rom["drive_hz"]]), rel=3e-5)


@pytest.mark.parametrize("ratio", RATIOS)
def test_frc_point_fem_orbit_matches_rom(ratio):
    # FRC point at the ROM's drive resonance (V_DC = 10 V, Omega = 100 rad/s), v_ac = 0.1 V: FEM
    # periodic orbit (2 elements, 300 steps per period) against the ROM's. Measured: q extrema
    # +4.7e-5 .. +4.1e-4, p extrema -3.6e-4 .. -5.4e-4 (the ROM's static single-mode truncation of
    # the beam-end deflection, -4.5e-4 on the square beam); bound 1e-3. Leading multiplier
    # modulus: measured 3e-6 apart, bound 2e-5.
    p = _device(ratio)
    f = linear_frequencies(p)["drive_hz"]
    rom = rom_periodic_orbit(*p.replace(v_ac_v=0.1).parts, f, start="rom-upper")
    with Quiet():
        fem = periodic_orbit(*p.replace(v_ac_v=0.1).parts, f, n_elements=2, start="rom-upper", steps_per_period=300)
    assert fem.outcome == "converged" and fem.residual < 1e-8
    for key in ("p_max", "p_min", "q_max", "q_min"):
        assert getattr(fem, key) == pytest.approx(getattr(rom, key), rel=1e-3)
    assert abs(fem.multipliers[0]) == pytest.approx(abs(rom.multipliers[0]), abs=2e-5)
