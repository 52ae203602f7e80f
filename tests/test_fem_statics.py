"""FEM statics under V_DC and static pull-in against the closed form."""

import math

import pytest
from scipy.optimize import brentq

from gyroval import fem as an
from gyroval.rom import modes
from gyroval.rom.params import DeviceParams

P = DeviceParams()


def _exact():
    """Point force eps0 A V^2/(2 (g-d)^2) at the CoM of a cantilever + rigid body:
    d = flex F (linear beam), fold of u (1-u)^2 = flex c / g^3 at u = 1/3."""
    E, L = P.youngs_modulus_pa, P.beam_length_m
    flex = modes.static_flexibility(modes.sense_plane(P)) * L**3 / (E * P.second_moment_z_m4)
    c = P.permittivity_f_m * P.electrode_area_m2 / 2
    g = P.gap_m
    d = brentq(lambda d: d - flex * c * P.v_dc_v**2 / (g - d) ** 2, 0, g / 3, xtol=1e-24, rtol=1e-15)
    v_pi = math.sqrt(4 * g**3 / (27 * flex * c))
    return d, v_pi


def test_static_deflection_under_vdc():
    # Hermite statics are exact; the Newton absolute tolerance (1.5e-7 uN on a 0.73 uN/um
    # stiffness) bounds the error by 1e-5 of the 0.019 um deflection (measured 7e-9)
    d, _ = _exact()
    st = an.static_equilibrium(*P.parts, 8)
    assert st.has_equilibrium
    assert st.sense_deflection_m == pytest.approx(d, rel=1e-5)
    assert st.drive_deflection_m == pytest.approx(d, rel=1e-5)
    assert st.p == pytest.approx(st.q, rel=1e-9)  # square beam: both axes alike


def test_static_pullin_within_half_percent():
    # required 0.5 %; measured +8.9e-6 (geometric stiffening at 0.67 um deflection ~ (d/L)^2)
    _, v_pi = _exact()
    res = an.static_pullin(P.device, 8, rtol=1e-4)
    assert res.pullin_voltage_v == pytest.approx(v_pi, rel=5e-3)
    # the last stable state sits at the fold, CoM deflection g/3 (to the bracket width)
    assert res.sense_deflection_m == pytest.approx(P.gap_m / 3, rel=2e-2)


def test_above_pullin_no_equilibrium():
    st = an.static_equilibrium(*P.replace(v_dc_v=45.0).parts, 4)
    assert not st.has_equilibrium
    assert "no static equilibrium" in st.reason and math.isnan(st.sense_deflection_m)
