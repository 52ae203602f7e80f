"""The N-mode ROM: modal orthogonality, exact linear frequencies, analytic Jacobians,
N-dimensional statics and pull-in converging to the closed-form Euler-Bernoulli beam."""

import numpy as np
import pytest
from scipy.optimize import brentq

from gyroval.rom.frequencies import gyroscopic_frequencies_om, linear_frequencies
from gyroval.rom.model import GyroscopeROM
from gyroval.rom.modes import first_frequencies_hz, sense_plane, drive_plane, static_flexibility
from gyroval.rom.params import DeviceParams
from gyroval.rom.statics import beam_pullin_voltage_v, static_equilibrium

DEFAULT = DeviceParams(omega_rad_s=0.0)
#: a second device with another tip body (longer, wider, CoM 40 um beyond the beam end)
SECOND = DeviceParams(omega_rad_s=0.0, tip_length_m=80e-6, tip_width_m=30e-6, eccentricity_m=40e-6)


@pytest.mark.parametrize("params", [DEFAULT, SECOND], ids=["default", "second"])
def test_modal_orthogonality_under_hybrid_mass_and_stiffness(params):
    # exact modes of a self-adjoint problem: off-diagonal entries vanish to quadrature and
    # root-solve rounding (measured <= 5e-15 of sqrt(X_ii X_jj)); bound 1e-10
    m = GyroscopeROM(params, n_modes=5).modal
    for x in (m.mass_s, m.mass_d, m.stiff_s, m.stiff_d):
        d = np.sqrt(np.outer(np.diag(x), np.diag(x)))
        off = np.abs(x - np.diag(np.diag(x))) / d
        assert off.max() < 1e-10


def test_linear_frequencies_at_zero_voltage_are_the_exact_ones():
    # Omega = 0, V = 0: the 2N frequencies of (F2) are the exact beam + tip-body frequencies of
    # both planes (rom.modes, root-solved); agreement to eigen-solve rounding (measured 1e-14)
    params = DEFAULT.replace(v_dc_v=0.0)
    rom = GyroscopeROM(params, n_modes=3)
    w = gyroscopic_frequencies_om(rom, rom.tangent_stiffness(np.zeros(6), 0.0, 0.0))
    exact = first_frequencies_hz(params, 3)
    np.testing.assert_allclose(rom.hz_from_om(w), np.sort(np.concatenate([exact["sense"], exact["drive"]])),
                               rtol=1e-10)


def test_general_eigen_solve_reproduces_the_single_mode_quartic():
    # the N-mode path (eigenvalues of the first-order system) at N = 1 against the closed form (F1)
    params = DeviceParams(omega_rad_s=2e4)  # spin large enough to split the pair visibly
    rom = GyroscopeROM(params)
    st = static_equilibrium(rom)
    kp, kq = rom.linear_stiffness(st.sense.coordinate, st.drive.coordinate, params.v_dc_v, params.v_dc_v)
    w = gyroscopic_frequencies_om(rom, rom.tangent_stiffness(st.coordinates(), params.v_dc_v, params.v_dc_v))
    np.testing.assert_allclose(w, sorted(rom.coupled_frequencies_om(kp, kq)), rtol=1e-12)


def test_first_frequencies_move_little_with_more_modes():
    # under V_DC the electrostatic stiffness couples the modes: the first pair drops by the
    # truncation of the static correction (measured -1.1e-6 from N = 1 to 2, -2.4e-8 from 2 to 3)
    f = [linear_frequencies(DeviceParams(), GyroscopeROM(DeviceParams(), n))["drive_hz"] for n in (1, 2, 3)]
    assert f[1] < f[0] and abs(f[1] / f[0] - 1) < 3e-6 and abs(f[2] / f[1] - 1) < 1e-7


def _central(fun, x0, h):
    cols = []
    for i in range(len(x0)):
        e = np.zeros(len(x0))
        e[i] = h[i]
        cols.append((fun(x0 + e) - fun(x0 - e)) / (2 * h[i]))
    return np.array(cols).T


def test_analytic_jacobians_against_central_differences():
    # central differences, step 1e-6 of each variable's scale: truncation ~h^2 |f'''| and
    # rounding ~1e-16/h, both < 1e-8 of the entries' scale
    rom = GyroscopeROM(DeviceParams(), n_modes=3)
    rng = np.random.default_rng(3)
    # beam-end deflections 0.15 g and 0.2 g, small higher-mode parts: CoM at 0.2-0.3 g
    x = np.concatenate([[0.15, 0.2], rng.uniform(-0.005, 0.005, 4), rng.uniform(-0.5, 0.5, 6)])
    assert max(rom.com_gap_fraction(x)) < 0.4
    par, t = rom.par(34_700.0, 1.0), 1.7
    scale = np.max(np.abs(rom.jac_x(t, x, par)))
    fd = _central(lambda y: rom.rhs(t, y, par), x, np.full(12, 1e-6))
    np.testing.assert_allclose(rom.jac_x(t, x, par), fd, rtol=0, atol=1e-8 * scale)
    fd_p = _central(lambda p: rom.rhs(t, x, p), par, 1e-6 * np.maximum(np.abs(par), 1.0))
    np.testing.assert_allclose(rom.jac_par(t, x, par), fd_p, rtol=0, atol=1e-8 * np.max(np.abs(fd_p)))
    fd_t = (rom.rhs(t + 1e-6, x, par) - rom.rhs(t - 1e-6, x, par)) / 2e-6
    np.testing.assert_allclose(rom.jac_t(t, x, par), fd_t, rtol=0, atol=1e-8 * np.max(np.abs(fd_t)))


def test_stacked_evaluation_equals_pointwise_n2():
    # collocation evaluates many points at once; numpy's vectorised cos may differ from the
    # scalar one by an ulp, which the drive-force term carries into every row: 1e-14
    rom = GyroscopeROM(DeviceParams(), n_modes=2)
    rng = np.random.default_rng(1)
    t = rng.uniform(0, 10, 5)
    X = rng.uniform(-0.1, 0.1, (8, 5))
    par = rom.par(34_900.0, 1.0)
    for fun, shape in ((rom.rhs, (8,)), (rom.jac_x, (8, 8)), (rom.jac_par, (8, len(par))), (rom.jac_t, (8,))):
        stacked = fun(t, X, par)
        assert stacked.shape == shape + (5,)
        for k in range(5):
            np.testing.assert_allclose(stacked[..., k], fun(t[k], X[:, k], par), rtol=1e-14, atol=1e-300)


def test_n_mode_static_state_solves_the_equations_and_folds_at_one_third():
    rom = GyroscopeROM(DeviceParams(), n_modes=3)
    st = static_equilibrium(rom.at_operating_point(v_dc_v=30.0))
    z = st.coordinates()
    rom30 = rom.at_operating_point(v_dc_v=30.0)   # the equations of motion at rest (R5, rom.rhs)
    res = rom30.rhs(0.0, np.concatenate([z, np.zeros(rom.n_dof)]), rom30.par(0.0, 0.0))[rom.n_dof:]
    assert np.max(np.abs(res)) < 1e-12 * np.max(np.abs(rom.system.acc_disp @ z))  # rounding
    assert st.sense.coordinate == pytest.approx(sum(st.sense.modal), rel=1e-15)   # p = sum of modes
    # fold: the tangent stiffness of the 2N-dimensional static problem becomes singular at V_PI
    v_pi = st.pullin_voltage_v
    for v, small in ((0.9 * v_pi, False), (v_pi * (1 - 1e-8), True)):
        s = static_equilibrium(rom.at_operating_point(v_dc_v=v))
        lam = np.linalg.eigvalsh(rom.tangent_stiffness(s.coordinates(), v, v))
        ratio = lam[0] / rom.coeffs.k_q
        # near the fold the lowest eigenvalue ~ sqrt(V_PI - V): 1e-4 at 1e-8 below (measured 2.7e-4)
        assert (abs(ratio) < 1e-3) if small else (ratio > 0.1)
    assert not static_equilibrium(rom.at_operating_point(v_dc_v=v_pi * (1 + 1e-9))).has_equilibrium


def _exact_com_deflection_m(params: DeviceParams, axis: str, v: float) -> float:
    """Closed-form Euler-Bernoulli beam + rigid tip body under the CoM force: u (1-u)^2 = nu h V^2,
    h the exact static CoM flexibility (rom.modes.static_flexibility) in ROM units."""
    plane, i_b = ((sense_plane(params), params.second_moment_z_m4) if axis == "sense"
                  else (drive_plane(params), params.second_moment_y_m4))
    h = static_flexibility(plane) * params.second_moment_y_m4 / i_b
    load = GyroscopeROM(params).coeffs.nu * h * v**2
    return params.gap_m * brentq(lambda u: u * (1 - u) ** 2 - load, 0.0, 1 / 3, xtol=1e-17)


@pytest.mark.parametrize("params, volts", [(DEFAULT, (10.0, 30.0)), (SECOND, (10.0, 25.0))],
                         ids=["default", "second"])
def test_statics_converge_to_the_closed_form_beam(params, volts):
    """Targets: CoM deflection and pull-in within 1e-4 at N = 2 and 1e-5 at N = 3.
    Measured (default device): pull-in +1.11e-3, +2.41e-5, +6.98e-7; deflection at 30 V
    -2.93e-3, -6.34e-5, -1.84e-6 for N = 1, 2, 3 (second device, 25 V: -5.3e-4, -5.4e-6, -4.7e-6)."""
    errors = {}
    for n in (1, 2, 3):
        rom = GyroscopeROM(params, n_modes=n)
        for axis in ("sense", "drive"):
            errs = [static_equilibrium(rom).__getattribute__(axis).pullin_voltage_v
                    / beam_pullin_voltage_v(params, axis) - 1]
            for v in volts:
                got = getattr(static_equilibrium(rom.at_operating_point(v_dc_v=v)), axis).deflection_m
                errs.append(got / _exact_com_deflection_m(params, axis, v) - 1)
            errors[n, axis] = np.array(errs)
            assert errs[0] > 0 and all(e < 0 for e in errs[1:])  # a Ritz model is stiffer: V_PI high
    for axis in ("sense", "drive"):
        assert np.max(np.abs(errors[2, axis])) < 1e-4
        assert np.max(np.abs(errors[3, axis])) < 1e-5
        assert np.all(np.abs(errors[3, axis]) < np.abs(errors[2, axis]))
        assert np.all(np.abs(errors[2, axis]) < np.abs(errors[1, axis]))


def test_modal_com_flexibility_rate():
    """The check: the modal sum of the static CoM flexibility, sum phiY_i^2 / k_i, is
    -2.2e-3, -4.8e-5, -1.4e-6 off the closed form for N = 1, 2, 3 (default device). Fitted
    geometric rate over N = 1..3: a factor ~40 per mode (the first two modes carry the tip body's
    translation and rocking); asserted in [30, 60]."""
    params = DEFAULT
    h_exact = static_flexibility(sense_plane(params)) * params.second_moment_y_m4 / params.second_moment_z_m4
    m = GyroscopeROM(params, n_modes=3).modal
    terms = m.com_s**2 / np.diag(m.stiff_s)   # orthogonal modes: c^T K^-1 c is this sum
    err = np.array([np.sum(terms[:n]) / h_exact - 1 for n in (1, 2, 3)])
    np.testing.assert_allclose(err, [-2.2e-3, -4.8e-5, -1.4e-6], rtol=0.03)  # the 2 digits
    factor = np.exp(-np.polyfit([1, 2, 3], np.log(-err), 1)[0])
    assert 30 < factor < 60


def test_mode_count_is_validated():
    for bad in (0, 9, 1.5, True):
        with pytest.raises(ValueError, match="n_modes"):
            GyroscopeROM(DeviceParams(), n_modes=bad)
