"""Elasticity tensors of the solid (fem/solid/material.py): the cubic law reduces to the
isotropic one when C11 - C12 = 2 C44; the rotated silicon tensor's directional Young's
modulus matches the closed form (130.13 GPa along [100], 169.10 GPa along [110]; Hopcroft et
al. 2010 quote 130 / 169 GPa)."""

import numpy as np
import pytest

from gyroval.rom.device import Device
from gyroval.fem.solid.material import (beam_frame, cubic_directional_modulus_pa, cubic_voigt,
                                        directional_modulus_pa, isotropic_voigt, rotate, stiffness_voigt)
from gyroval.fem.solid.settings import SolidSettings

SI = (165.7e9, 63.9e9, 79.6e9)


def test_cubic_with_zener_ratio_one_is_isotropic():
    """lambda = C12, mu = C44 with C11 = C12 + 2 C44: the same 6 x 6 matrix, unchanged by any
    rotation (isotropy), E and nu recovered (rounding, 1e-14)."""
    lam, mu = 60e9, 50e9
    C = cubic_voigt(lam + 2 * mu, lam, mu)
    E, nu = mu * (3 * lam + 2 * mu) / (lam + mu), lam / (2 * (lam + mu))
    np.testing.assert_allclose(C, isotropic_voigt(E, nu), rtol=1e-14, atol=1e-14 * E)
    R = np.linalg.qr(np.random.default_rng(3).normal(size=(3, 3)))[0]
    np.testing.assert_allclose(rotate(C, R), C, rtol=0, atol=1e-12 * E)
    assert directional_modulus_pa(C, [1, 2, 3]) == pytest.approx(E, rel=1e-13)


@pytest.mark.parametrize("direction, expected_gpa", [("100", 130.13), ("110", 169.10)])
def test_silicon_directional_modulus(direction, expected_gpa):
    """E along the beam axis (x) of the rotated tensor = the closed form along <100>/<110>
    (1e-12), and 130.13 / 169.10 GPa (0.01 GPa; Hopcroft et al. quote 130 / 169)."""
    C = stiffness_voigt(Device(), SolidSettings(material="cubic", crystal_direction=direction))
    n = beam_frame(direction)[0]
    closed = cubic_directional_modulus_pa(*SI, n)
    assert directional_modulus_pa(C, [1, 0, 0]) == pytest.approx(closed, rel=1e-12)
    assert closed / 1e9 == pytest.approx(expected_gpa, abs=0.01)
    # the beam's transverse axes: y = <-110> (110 case) has E = E_110, z = [001] has E_100
    assert directional_modulus_pa(C, [0, 0, 1]) == pytest.approx(cubic_directional_modulus_pa(*SI, [0, 0, 1]),
                                                                 rel=1e-12)


def test_isotropic_from_device():
    C = stiffness_voigt(Device(poissons_ratio=0.3), SolidSettings())
    assert directional_modulus_pa(C, [0, 1, 1]) == pytest.approx(160e9, rel=1e-13)
    # Poisson's ratio: -S12/S11
    S = np.linalg.inv(C)
    assert -S[0, 1] / S[0, 0] == pytest.approx(0.3, rel=1e-13)


def test_energy_density_cf_matches_voigt():
    """The CoefficientFunction energy density equals gamma^T C gamma for a linear field (1e-12)."""
    ng = pytest.importorskip("ngsolve")
    from gyroval.fem.solid.material import energy_density
    from netgen.csg import unit_cube
    mesh = ng.Mesh(unit_cube.GenerateMesh(maxh=0.5))
    C = stiffness_voigt(Device(), SolidSettings(material="cubic", crystal_direction="110"))
    G = np.array([[1.0, 2.0, -0.5], [0.3, -1.0, 0.7], [0.2, 0.4, 0.9]])
    gf = ng.GridFunction(ng.VectorH1(mesh, order=1))
    gf.Set(ng.CoefficientFunction(tuple(G[i, 0] * ng.x + G[i, 1] * ng.y + G[i, 2] * ng.z for i in range(3))))
    w = ng.Integrate(energy_density(C, gf, gf, scale=1e9), mesh)
    e = 0.5 * (G + G.T)
    g = np.array([e[0, 0], e[1, 1], e[2, 2], 2 * e[1, 2], 2 * e[0, 2], 2 * e[0, 1]])
    assert w == pytest.approx(g @ C @ g / 1e9, rel=1e-12)
