"""FEM natural frequencies and static flexibility against exact Euler-Bernoulli values."""

import pytest

from gyroval import fem as an
from gyroval.fem import convergence as cv
from gyroval.rom.frequencies import linear_frequencies
from gyroval.rom.params import DeviceParams

P = DeviceParams()


@pytest.fixture(scope="module")
def cable_rows():
    return [cv.evaluate(P.device, "cable", n) for n in (2, 4, 8, 16)]


def test_cable_frequencies_at_8_elements(cable_rows):
    # cubic Hermite: error C h^4; measured +1.01e-7 at 8 elements; 2e-7 leaves a 2x margin
    r = cable_rows[2]
    assert abs(r.sense_rel_error) < 2e-7 and abs(r.drive_rel_error) < 2e-7
    assert r.sense_rel_error > 0 and r.drive_rel_error > 0  # consistent-mass FE bounds from above


def test_cable_rate_is_fourth_order(cable_rows):
    # theory 4 for cubic Hermite elements (2(p+1-m) with p = 3, m = 2); measured 3.92 over 2..16
    h = [r.h_m for r in cable_rows]
    for q in ("sense_rel_error", "drive_rel_error"):
        rate = cv.observed_rate(h, [getattr(r, q) for r in cable_rows])
        assert 3.7 < rate < 4.3


def test_cable_static_deflection_is_nodally_exact(cable_rows):
    # Hermite elements reproduce Euler-Bernoulli statics under end loads exactly; what is
    # left is round-off of the linear solve (measured <= 4e-12 up to 16 elements)
    for r in cable_rows:
        assert abs(r.static_y_rel_error) < 1e-9 and abs(r.static_z_rel_error) < 1e-9


def test_planar_cable_agrees_with_constrained_3d_cable():
    # independent exudyn element (ANCFCable2D + planar rigid body via a generic joint):
    # same Hermite interpolation, so both differ from exact by the same h^4 term; the
    # difference measured at 8 elements is 1e-10, bounded here by 1e-9
    a, b = cv.evaluate(P.device, "cable", 8), cv.evaluate(P.device, "cable2d", 8)
    assert abs(a.sense_hz / b.sense_hz - 1) < 1e-9


@pytest.mark.parametrize("form", ["ancf_beam", "ge_beam"])
def test_shear_deformable_elements_are_second_order(form):
    # linear-interpolation shear beams: h^2 (measured 1.97 over 2..16 with the shear
    # offset -9e-5 negligible there); the band 1.8..2.3 excludes first and fourth order
    rows = [cv.evaluate(P.device, form, n) for n in (2, 4, 8, 16)]
    rate = cv.observed_rate([r.h_m for r in rows], [r.sense_rel_error for r in rows])
    assert 1.8 < rate < 2.3


def test_modes_about_static_equilibrium_match_rom():
    # V_DC = 10 V softens both modes by ~1 %; FEM (8 elements, mesh error 1e-7) and the
    # single-mode ROM agree to 1.0e-6 (measured), the ROM's mode-shape truncation; 5e-6
    # is far below the 1e-2 softening being checked
    p0 = P.replace(omega_rad_s=0.0)
    fem = an.modes(*p0.parts, 8)
    rom = linear_frequencies(p0)
    assert fem.sense_hz == pytest.approx(rom["sense_hz"], rel=5e-6)
    assert fem.drive_hz == pytest.approx(rom["drive_hz"], rel=5e-6)
    assert fem.sense_hz < 0.995 * rom["sense_mechanical_hz"]
