"""ROM coefficients and right-hand side against closed-form limits and second methods."""

import numpy as np
import pytest

from gyroval.rom.frequencies import linear_frequencies
from gyroval.rom.model import GyroscopeROM
from gyroval.rom.modes import PlaneBeam
from gyroval.rom.params import DeviceParams

ROM = GyroscopeROM(DeviceParams())


def _fd(fun, x, h):
    cols = []
    for i in range(len(x)):
        dx = np.zeros_like(x)
        dx[i] = h[i]
        cols.append((fun(x + dx) - fun(x - dx)) / (2 * h[i]))
    return np.array(cols).T


@pytest.mark.parametrize("t", [0.0, 0.37, 5.1])
def test_jacobians_against_central_differences(t):
    x = np.array([0.12, -0.31, 0.05, -0.2])
    par = ROM.at_operating_point(v_dc_v=11.0).par(35_000.0, 0.8)
    jx = _fd(lambda y: ROM.rhs(t, y, par), x, np.full(4, 1e-6))
    np.testing.assert_allclose(ROM.jac_x(t, x, par), jx, rtol=1e-7, atol=1e-10)  # O(h^2) FD error
    jp = _fd(lambda pp: ROM.rhs(t, x, pp), par, np.full(len(par), 1e-6))
    np.testing.assert_allclose(ROM.jac_par(t, x, par), jp, rtol=1e-7, atol=1e-10)
    jt = (ROM.rhs(t + 1e-6, x, par) - ROM.rhs(t - 1e-6, x, par)) / 2e-6
    np.testing.assert_allclose(ROM.jac_t(t, x, par), jt, rtol=1e-7, atol=1e-10)


def test_bare_cantilever_coefficients():
    # No tip body, no rotary inertia: m = int phi^2 = 1/4, k = int phi''^2 = lam^4/4 (closed form).
    p = DeviceParams(tip_length_m=1e-15, eccentricity_m=0.0, rotary_inertia=False, omega_rad_s=0.0)
    c = GyroscopeROM(p).coeffs
    lam4 = 1.8751040687119611**4
    assert c.m_p == pytest.approx(0.25, rel=1e-9)  # tip mass 1.3e-11 of the beam's
    assert c.k_p == pytest.approx(lam4 / 4, rel=1e-9)
    assert c.gyro == pytest.approx(2 * 0.25, rel=1e-9)  # G = 2 Pi, Pi = Lambda for phi = psi


def test_single_mode_frequency_is_the_exact_one():
    # The ROM uses the exact mode, so its Rayleigh quotient k/m is the exact lam^4 of each plane.
    f = linear_frequencies(DeviceParams(omega_rad_s=0.0, v_dc_v=0.0))
    from gyroval.rom.modes import first_frequencies_hz
    ex = first_frequencies_hz(DeviceParams())
    assert f["sense_hz"] == pytest.approx(ex["sense"][0], rel=1e-12)
    assert f["drive_hz"] == pytest.approx(ex["drive"][0], rel=1e-12)


def _axisymmetric(omega_rad_s, rotary, j11_zero):
    # square beam, square tip body (J22 = J33); J11 -> 0 by a vanishing tip cross-section is not
    # possible with a box, so the J11 = 0 case scales the tip width/thickness down and length up.
    if j11_zero:
        return DeviceParams(tip_width_m=1e-9, tip_thickness_m=1e-9, tip_length_m=50e-6 * 1e8,
                            eccentricity_m=25e-6, rotary_inertia=rotary, omega_rad_s=omega_rad_s, v_dc_v=0.0)
    return DeviceParams(tip_width_m=20e-6, tip_thickness_m=20e-6, tip_length_m=50e-6,
                        rotary_inertia=rotary, omega_rad_s=omega_rad_s, v_dc_v=0.0)


@pytest.mark.parametrize("rotary,j11_zero", [(False, True), (True, False), (False, False)])
def test_axisymmetric_rotor_whirl_frequencies(rotary, j11_zero):
    """An axisymmetric beam + tip body spinning about its axis, seen from the inertial frame, is the
    classical rotor m z'' - i Om J_p z' + k z = 0 (z = v + i w), J_p = J11 phi'(1)^2 + 2 alpha Lambda'
    (polar inertia of tip body and beam): inertial whirl frequencies w = (Om J_p +- sqrt((Om J_p)^2
    + 4 m k)) / (2 m); the rotating frame sees |w - Om|. Checks every Omega term of (R1-R2) at once
    (centrifugal, rotary, (J11 - J22), gyroscopic), and that the gyroscopic term is linear in Omega."""
    rom0 = GyroscopeROM(_axisymmetric(0.0, rotary, j11_zero))
    om_hat = 0.2  # large spin so that every Omega-term matters
    omega = om_hat / rom0.kappa_s
    rom = GyroscopeROM(_axisymmetric(omega, rotary, j11_zero))
    c = rom.coeffs
    assert c.m_p == pytest.approx(c.m_q, rel=1e-12) and c.k_p == pytest.approx(c.k_q, rel=1e-12)
    phi = rom.sense_mode
    j11 = rom.params.tip_inertia_kg_m2[0] / (rom.params.density_kg_m3 * rom.params.beam_area_m2
                                             * rom.params.beam_length_m**3)
    jp = j11 * phi.tip(1) ** 2 + 2 * phi.plane.alpha * phi.integral(1)
    om = c.omega
    root = np.sqrt((om * jp) ** 2 + 4 * c.m_p * c.k_p)
    w_fwd, w_bwd = (om * jp + root) / (2 * c.m_p), (om * jp - root) / (2 * c.m_p)
    expected = sorted([abs(w_fwd - om), abs(w_bwd - om)])
    kp, kq = rom.linear_stiffness(0.0, 0.0, 0.0, 0.0)
    got = sorted(rom.coupled_frequencies_om(kp, kq))
    np.testing.assert_allclose(got, expected, rtol=1e-12)  # same quadratic, solved two ways
    if j11_zero and not rotary:
        # no polar inertia: rotating-frame frequencies are exactly w0 +- Omega
        w0 = np.sqrt(c.k_p / c.m_p)
        np.testing.assert_allclose(got, [w0 - om, w0 + om], rtol=1e-12)


def test_coupled_frequencies_match_eigenvalues_of_linearised_system():
    # Second method: eigenvalues of the 4x4 Jacobian at the static state, damping removed (Q huge).
    p = DeviceParams(quality_factor=1e12, omega_rad_s=3000.0)
    rom = GyroscopeROM(p)
    f = linear_frequencies(p, rom)
    from gyroval.rom.statics import static_equilibrium
    st = static_equilibrium(rom)
    x = np.array([st.sense.coordinate, st.drive.coordinate, 0, 0])
    ev = np.linalg.eigvals(rom.jac_x(0.0, x, rom.par(0.0, 0.0)))
    hz = np.sort(np.unique(np.round(np.abs(ev.imag), 12))) / (2 * np.pi * rom.kappa_s)
    np.testing.assert_allclose(sorted([f["sense_hz"], f["drive_hz"]]), hz, rtol=1e-10)


def test_electrostatic_softening_small_voltage_limit():
    # Lumped parallel-plate spring: k_eff = k - 2 nu phiY^2 V^2 (1 - u)^-3 -> f^2 drops linearly in V^2
    # for small V (first-order perturbation); slope from the coefficients.
    rom = GyroscopeROM(DeviceParams(omega_rad_s=0.0, v_dc_v=0.0))
    c = rom.coeffs
    f0 = linear_frequencies(DeviceParams(omega_rad_s=0.0, v_dc_v=0.0))["sense_hz"]
    v = 0.5
    f = linear_frequencies(DeviceParams(omega_rad_s=0.0, v_dc_v=v))["sense_hz"]
    slope = 2 * c.nu * c.phi_com**2 / c.k_p  # relative drop of f^2 per V^2
    assert (1 - (f / f0) ** 2) / v**2 == pytest.approx(slope, rel=1e-3)  # O(V^2) correction ~ 3e-4


def test_gyroscopic_term_is_linear_in_omega():
    # The seed's eq. 4 multiplies the e^2 and J terms by Omega^2; derived, they are linear in Omega:
    # the coefficient G does not depend on the spin rate.
    g1 = GyroscopeROM(DeviceParams(omega_rad_s=10.0)).coeffs.gyro
    g2 = GyroscopeROM(DeviceParams(omega_rad_s=1e4)).coeffs.gyro
    assert g1 == g2


def test_plane_beam_rejects_negative_data():
    with pytest.raises(ValueError, match="PlaneBeam.mass"):
        PlaneBeam(0.0, -1.0, 0.0, 0.0)


def test_stacked_evaluation_equals_pointwise():
    # collocation evaluates many points at once: stacked calls must equal column-by-column ones
    rng = np.random.default_rng(1)
    t = rng.uniform(0, 10, 7)
    X = rng.uniform(-0.3, 0.3, (4, 7))
    par = ROM.par(34_900.0, 1.0)
    for fun, shape in ((ROM.rhs, (4,)), (ROM.jac_x, (4, 4)), (ROM.jac_par, (4, len(par))), (ROM.jac_t, (4,))):
        stacked = fun(t, X, par)
        assert stacked.shape == shape + (7,)
        for k in range(7):
            np.testing.assert_array_equal(stacked[..., k], fun(t[k], X[:, k], par))


def test_operating_point_copy_keeps_coefficients_and_matches_fresh_rom():
    other = ROM.at_operating_point(omega_rad_s=500.0, v_dc_v=3.0)
    fresh = GyroscopeROM(DeviceParams(omega_rad_s=500.0, v_dc_v=3.0))
    assert other.coeffs == fresh.coeffs  # modes do not depend on the operating point
    bumped = ROM.with_coefficients(k_q=ROM.coeffs.k_q * 1.001)
    assert bumped.at_operating_point(omega_rad_s=0.0).coeffs.k_q == ROM.coeffs.k_q * 1.001
    with pytest.raises(ValueError, match="operating-point"):
        ROM.at_operating_point(gap_m=1e-6)
