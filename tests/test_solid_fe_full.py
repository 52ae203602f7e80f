"""The full solid (fem/solid/full.py) on a coarse mesh (p = 2, 5 um, one grading layer):
physical values against the exact beam (rom.modes) with tolerances that hold the coarse
mesh's discretisation error plus the beam's model-form error (~2e-4); the electrostatic
load against the ROM's parallel-plate force in the rigid untilted limit; the Newton tangent
against finite differences; pull-in bracketed by the statics."""

import numpy as np
import pytest

ng = pytest.importorskip("ngsolve")

from gyroval.rom.device import Device, OperatingPoint  # noqa: E402
from gyroval.rom.interface import Outcome  # noqa: E402
from gyroval.rom.params import DeviceParams  # noqa: E402
from gyroval.rom.modes import first_frequencies_hz  # noqa: E402
from gyroval.fem.solid.full import SolidFE  # noqa: E402
from gyroval.fem.solid.settings import SolidSettings  # noqa: E402


@pytest.fixture(scope="module")
def fe():
    return SolidFE(Device(), SolidSettings(mesh_size_m=5e-6, order=2, grading_levels=1))


def test_first_frequencies_identify_sense_and_drive(fe):
    """Sense (y) and drive (z) first modes within 2e-3 of the exact Rayleigh beam (35179.04 /
    35187.69 Hz; p = 2 is stiff by ~1e-3), each mode's CoM motion along its own axis."""
    m = fe.modes(4)
    exact = first_frequencies_hz(DeviceParams())
    assert m.sense_hz == pytest.approx(exact["sense"][0], rel=2e-3)
    assert m.drive_hz == pytest.approx(exact["drive"][0], rel=2e-3)
    assert m.sense_hz < m.drive_hz  # the tip body's larger J33 makes sense the lower
    i = int(np.argmin(abs(m.freq_hz - m.sense_hz)))
    # the exact solid is symmetric in y and z, so the modes are pure; the unstructured mesh's
    # asymmetry (~1e-5) mixes the 2.5e-4-split pair by a few percent
    assert abs(m.com_yz[i, 1]) < 0.1 * abs(m.com_yz[i, 0])


def test_tip_load_matches_euler_bernoulli_flexibility(fe):
    """CoM flexibility under a CoM force: Euler-Bernoulli closed form 1.3725 m/N (rom.modes.
    static_flexibility) within 2e-3 (shear and tip-body flexibility are ~3e-4)."""
    for plane, k in (("sense", 0), ("drive", 1)):
        u = fe.tip_load(1e-6, plane)
        assert fe.com_deflection_m(u)[k] / 1e-6 == pytest.approx(1.3725, rel=2e-3)
        # zero by symmetry; the unstructured mesh's asymmetry leaves ~1e-5
        assert abs(fe.com_deflection_m(u)[1 - k]) < 1e-4 * abs(fe.com_deflection_m(u)[k])


def test_patch_load_is_the_rom_force_for_a_rigid_untilted_patch(fe):
    """With one deflection d on every patch point the load is eps0 A V^2 / (2 (g - d)^2), A = e*h
    (the ROM's force, docs/rom-derivation.md section 2), to rounding (1e-12)."""
    d = Device()
    for plane in ("sense", "drive"):
        B, w = fe.patch_ops[plane]
        assert w.sum() == pytest.approx(d.electrode_area_m2, rel=1e-12)
    n_s, w = fe._split()
    dd = np.full(w.size, 0.3 * d.gap_m)
    p, _ = fe._pressure(dd, 10.0, 7.0)
    f_rom = lambda v: d.permittivity_f_m * d.electrode_area_m2 * v**2 / (2 * (0.7 * d.gap_m)**2)  # noqa: E731
    assert (w[:n_s] * p[:n_s]).sum() == pytest.approx(f_rom(10.0), rel=1e-12)
    assert (w[n_s:] * p[n_s:]).sum() == pytest.approx(f_rom(7.0), rel=1e-12)


def test_newton_tangent_is_consistent(fe):
    """The Jacobian of the condensed residual against central differences (1e-6 relative)."""
    Bc, F, _ = fe._flexibility()
    rng = np.random.default_rng(0)
    z = 1e-8 * rng.standard_normal(Bc.shape[1])
    _, J, _, _ = fe._residual(z, 30.0, 25.0)
    v = rng.standard_normal(z.size)
    h = 1e-12
    fd = (fe._residual(z + h * v, 30.0, 25.0)[0] - fe._residual(z - h * v, 30.0, 25.0)[0]) / (2 * h)
    assert np.linalg.norm(fd - J @ v) <= 1e-6 * np.linalg.norm(J @ v)


def test_statics_and_pull_in(fe):
    """10 V: CoM deflections near the rigid-patch estimate F flex / (1 - u)^2 (3e-3); pull-in
    within 3e-3 of the exact beam's 39.5027 V (model form ~1e-3 plus mesh); the statics
    converge 0.1 % below it and find no equilibrium 0.1 % above."""
    d = Device()
    st = fe.statics(OperatingPoint(10.0))
    assert st.outcome is Outcome.CONVERGED
    f0 = d.permittivity_f_m * d.electrode_area_m2 * 100.0 / (2 * d.gap_m**2)
    for defl in (st.sense_deflection_m, st.drive_deflection_m):
        u = defl / d.gap_m
        assert u == pytest.approx(f0 * 1.3725 / d.gap_m / (1 - u)**2, rel=3e-3)
    # the condensed solution is the full one: K u = f(u) with the returned displacement
    u = st.displacement
    assert fe.com_deflection_m(u)[0] == pytest.approx(st.sense_deflection_m, rel=1e-9)
    d_pts = np.concatenate([fe.patch_ops[p][0] @ u for p in ("sense", "drive")])
    r = fe.K @ u - fe.patch_load(d_pts, 10.0, 10.0)
    assert np.linalg.norm(r) <= 1e-7 * np.linalg.norm(fe.K @ u)
    pi = fe.pull_in()
    assert pi.voltage_v == pytest.approx(39.5027, rel=3e-3)
    assert pi.patch_mean_fraction == pytest.approx(1 / 3, rel=0.05)
    assert fe.statics(OperatingPoint(0.999 * pi.voltage_v)).outcome is Outcome.CONVERGED
    assert fe.statics(OperatingPoint(1.001 * pi.voltage_v)).outcome is Outcome.NO_EQUILIBRIUM
    assert pi.sense_bias_v == pi.drive_bias_v == pi.voltage_v
    # one electrode biased: that plane folds; the sense plane alone is the stiffer (higher V)
    only_s = fe.pull_in(OperatingPoint(v_dc_sense_v=1.0, v_dc_drive_v=0.0))
    only_d = fe.pull_in(OperatingPoint(v_dc_sense_v=0.0, v_dc_drive_v=1.0))
    assert (only_s.plane, only_d.plane) == ("sense", "drive")
    assert only_s.drive_bias_v == 0.0 and only_d.voltage_v == pytest.approx(pi.voltage_v, rel=1e-4)
    assert only_s.voltage_v > only_d.voltage_v


@pytest.mark.parametrize("direction", ["100", "110"])
def test_cubic_silicon_scales_the_frequencies_by_the_axial_modulus(direction):
    """Cubic silicon along <100>/<110>: bending is governed by the axial modulus E_x (130.13 /
    169.10 GPa), so the first frequencies are the exact beam's times sqrt(E_x / 160 GPa), within
    3e-3 (p = 2 discretisation, ~1e-3, plus shear and clamp terms of the anisotropic solid)."""
    from gyroval.fem.solid.material import cubic_directional_modulus_pa, beam_frame
    s = SolidSettings(mesh_size_m=5e-6, order=2, grading_levels=1, material="cubic", crystal_direction=direction)
    m = SolidFE(Device(), s).modes(4)
    ex = cubic_directional_modulus_pa(s.c11_pa, s.c12_pa, s.c44_pa, beam_frame(direction)[0])
    exact = first_frequencies_hz(DeviceParams())
    assert m.sense_hz == pytest.approx(exact["sense"][0] * np.sqrt(ex / 160e9), rel=3e-3)
    assert m.drive_hz == pytest.approx(exact["drive"][0] * np.sqrt(ex / 160e9), rel=3e-3)


def test_export_dof_maps(fe):
    """The exported maps describe the DOFs: a unit y translation set on the free y vertex DOFs
    moves the tip CoM by (1, 0) and every sense-patch point by 1 (the hierarchical basis holds a
    constant in its vertex DOFs), to rounding (1e-12)."""
    ex = fe.export()
    u = np.where((ex["component"] == 1) & (ex["vertex"] >= 0), 1.0, 0.0)
    cy, cz = fe.com_deflection_m(u)
    assert cy == pytest.approx(1.0, abs=1e-12) and abs(cz) < 1e-12
    np.testing.assert_allclose(ex["patch_B"]["sense"] @ u, 1.0, atol=1e-12)
    np.testing.assert_allclose(ex["patch_B"]["drive"] @ u, 0.0, atol=1e-12)
    clamp_x = ex["vertex_xyz_m"][ex["vertex"][ex["vertex"] >= 0], 0]
    assert clamp_x.min() > 0.0  # no free vertex DOF on the clamped face x = 0
    assert ex["K"].shape == ex["M"].shape == (ex["free_dofs"].size,) * 2
