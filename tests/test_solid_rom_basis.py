"""The solid's reduced basis and its exudyn body (fem/solid/reduced.py, body.py; docs/solid-model.md):
mass invariants against closed forms, the reduced frequencies and statics against the full solid
on the same mesh, the electrostatic force against the ROM's in the rigid-patch limit, and
exudyn's floating-frame terms against the rotating-frame equations written from the full FE
matrices."""

import math

import numpy as np
import pytest

from gyroval.rom.device import Device
from gyroval.fem.solid.settings import SolidSettings

ngs = pytest.importorskip("ngsolve")

from gyroval.fem.solid.body import MIN_GAP_FRACTION, ElectrostaticLoad, SolidBody  # noqa: E402
from gyroval.fem.solid.geometry import PATCHES, solid_mesh  # noqa: E402
from gyroval.fem.solid.material import energy_density, stiffness_voigt  # noqa: E402
from gyroval.fem.solid.reduced import cross_columns, device_basis  # noqa: E402
from gyroval.fem.solid.statics import equilibrium  # noqa: E402

DEVICE = Device()
#: a coarse, ungraded mesh: the checks compare two models on the same mesh
SETTINGS = SolidSettings(mesh_size_m=5e-6, order=2, grading_levels=0, solid_modes=4)


@pytest.fixture(scope="module")
def mesh():
    return solid_mesh(DEVICE, SETTINGS)


@pytest.fixture(scope="module")
def basis(mesh):
    return device_basis(DEVICE, SETTINGS, mesh=mesh)


def test_invariants_match_the_composite_box(basis):
    """Mass, CoM and inertia about the clamp centre of the beam + tip box, from the FE rigid
    fields, equal the closed forms to round-off (1e-12): the floating-frame invariants are
    built from exact interpolants of the rigid motions, for any element order."""
    d = DEVICE
    rho, L, a, b = d.density_kg_m3, d.beam_length_m, d.beam_width_m, d.beam_thickness_m
    lm, am, bm, xc = d.tip_length_m, d.tip_width_m, d.tip_thickness_m, L + d.eccentricity_m
    mb, mt = rho * L * a * b, rho * lm * am * bm
    inv = basis.invariants
    assert inv["mass"] == pytest.approx(mb + mt, rel=1e-12)
    com = inv["centerOfMass"]
    assert com[0] == pytest.approx((mb * L / 2 + mt * xc) / (mb + mt), rel=1e-12)
    assert np.all(np.abs(com[1:]) < 1e-12 * L)
    # inertia about the origin (exudyn's inertiaLocal = int rho xtilde^T xtilde)
    ixx = mb * (a**2 + b**2) / 12 + mt * (am**2 + bm**2) / 12
    iyy = mb * (L**2 / 3 + b**2 / 12) + mt * (lm**2 / 12 + bm**2 / 12 + xc**2)
    izz = mb * (L**2 / 3 + a**2 / 12) + mt * (lm**2 / 12 + am**2 / 12 + xc**2)
    np.testing.assert_allclose(np.diag(inv["inertia"]), [ixx, iyy, izz], rtol=1e-12)
    assert np.max(np.abs(inv["inertia"] - np.diag(np.diag(inv["inertia"])))) < 1e-12 * izz


def test_patches_have_the_rom_area(basis):
    """Each patch's quadrature weights sum to the ROM's electrode area A = e h (1e-13)."""
    for name in PATCHES.values():
        assert basis.patches[name].area_m2 == pytest.approx(DEVICE.electrode_area_m2, rel=1e-13)


def test_reduced_frequencies_equal_the_clamped_solid(basis):
    """Without load the reduced (K, M) holds the full solid's clamped eigenvectors, so its
    first frequencies are the full solid's to the eigen solver's accuracy (target 1e-7)."""
    f = basis.frequencies_hz()[:2]
    np.testing.assert_allclose(f, basis.clamped_hz[:2], rtol=1e-8)


def _full_static_and_frequencies(mesh, v):
    """The full solid under the pressure eps0 V^2/(2 (g - u.n)^2) on both patches (NGSolve
    Newton on the energy, NGSolve's own surface integration), and the two first frequencies of
    its tangent stiffness (shift-invert Lanczos on the full matrices)."""
    import scipy.sparse as sp
    import scipy.sparse.linalg as sla

    d = DEVICE
    fes = ngs.VectorH1(mesh, order=SETTINGS.order, dirichlet="clamp")
    u = fes.TrialFunction()
    k = 0.5 * d.permittivity_f_m * v * v
    a = ngs.BilinearForm(fes, symmetric=True)
    a += ngs.Variation(0.5 * energy_density(stiffness_voigt(d, SETTINGS), u, u) * ngs.dx)
    for name, n in ((PATCHES["sense"], (0, 1, 0)), (PATCHES["drive"], (0, 0, 1))):
        a += ngs.Variation(-k / (d.gap_m - ngs.InnerProduct(u, ngs.CF(n))) * ngs.ds(name))
    gfu = ngs.GridFunction(fes)
    res = gfu.vec.CreateVector()
    for _ in range(12):
        a.AssembleLinearization(gfu.vec)
        a.Apply(gfu.vec, res)
        du = a.mat.Inverse(fes.FreeDofs(), "sparsecholesky") * res
        gfu.vec.data -= du
        if ngs.Norm(du) < 1e-12 * d.gap_m:
            break
    tip = mesh.Materials("tip")
    com = np.array([ngs.Integrate(gfu[k], mesh, definedon=tip) for k in range(3)]) / ngs.Integrate(1.0, mesh,
                                                                                                   definedon=tip)
    a.AssembleLinearization(gfu.vec)
    m = ngs.BilinearForm(d.density_kg_m3 * ngs.InnerProduct(fes.TrialFunction(), fes.TestFunction()) * ngs.dx)
    m.Assemble()
    free = np.array(list(fes.FreeDofs()), dtype=bool)
    kt = sp.csr_matrix(a.mat.CSR(), copy=True)[free][:, free]
    mm = sp.csr_matrix(m.mat.CSR(), copy=True)[free][:, free]
    w2 = sla.eigsh(kt.tocsc(), k=2, M=mm, sigma=0.0, which="LM", return_eigenvectors=False)
    return com, np.sort(np.sqrt(w2)) / (2 * math.pi)


def test_reduced_statics_and_frequencies_at_10v_equal_the_full_solid(mesh, basis):
    """At V_DC = 10 V on both electrodes the reduced model (4 clamped + 2 static modes, eq. S4)
    and the full solid under the same pressure agree: CoM (tip-mean) deflections to 1e-7
    against an NGSolve Newton solve and against fem.solid.full.SolidFE.statics (the surface
    quadratures and Newton tolerances differ), first frequencies about the static state to
    1e-7 (the target)."""
    import scipy.linalg as sl

    com, f_full = _full_static_and_frequencies(mesh, 10.0)
    st = equilibrium(basis, PATCHES, DEVICE.gap_m, DEVICE.permittivity_f_m, 10.0, 10.0)
    assert st.stable
    np.testing.assert_allclose(st.com_m[1:], com[1:], rtol=1e-7)
    from gyroval.fem.solid.full import SolidFE
    from gyroval.rom.device import OperatingPoint

    fe = SolidFE(DEVICE, SETTINGS, mesh=mesh).statics(OperatingPoint(10.0))
    np.testing.assert_allclose(st.com_m[1:], [fe.sense_deflection_m, fe.drive_deflection_m], rtol=1e-7)
    w2 = sl.eigh(st.tangent, basis.mass, eigvals_only=True)[:2]
    np.testing.assert_allclose(np.sqrt(w2) / (2 * math.pi), f_full, rtol=1e-7)


def test_rigid_untilted_patch_force_equals_the_rom_force(basis):
    """A rigid, untilted patch displaced by d toward its electrode (u_n = d at every point)
    carries exactly the ROM's force at the CoM gap g - d: both are eps0 A V^2 / (2 (g - d)^2),
    the ROM's through its coefficient nu = eps0 A L^3 / (2 E I_y g^3) (rom.model, R5) scaled
    back by E I_y g / L^3, the patch's through its quadrature weights (summing to A). Round-off
    only (a few ulps in nu's products and the sum): 1e-13."""
    from gyroval.rom.interface import RomModel
    from gyroval.rom.device import OperatingPoint

    d = DEVICE
    rom = RomModel(d).rom(OperatingPoint(10.0))
    scale = d.youngs_modulus_pa * d.second_moment_y_m4 * d.gap_m / d.beam_length_m**3
    for name in PATCHES.values():
        pq = basis.patches[name]
        load = ElectrostaticLoad(np.ones((len(pq.weights_m2), 1)), pq.weights_m2, np.zeros(len(pq.weights_m2)),
                                 d.gap_m, d.permittivity_f_m, 10.0, 10.0, 0.0, 0.0)
        for u in (0.0, 0.1, 0.3):
            f_solid = load.force(np.array([u * d.gap_m]), 0.0)[0]
            f_rom = rom.coeffs.nu * 10.0**2 / (1.0 - u) ** 2 * scale
            assert f_solid == pytest.approx(f_rom, rel=1e-13)


def test_load_force_and_jacobian_are_the_per_point_sums():
    """ElectrostaticLoad's force (points grouped by electrode, sense bias folded in) equals the
    per-point sum Phi^T (eps0 w V^2 / (2 gap^2)) of (S3) for interleaved electrodes, at a drive
    phase with v_ac on, to round-off (1e-14); its analytic Jacobian equals that sum's,
    Phi^T diag(2 p / gap) Phi with the floored points left out (1e-14), and the central
    difference of the force (1e-7: the difference's truncation at step 1e-6 of the gap), also
    with a point on the floor."""
    rng = np.random.default_rng(7)
    n_qp, n, gap, eps0 = 200, 5, 2.0, 8.854e-6
    phi, w = rng.normal(size=(n_qp, n)) * 0.3, rng.random(n_qp) * 1e-2
    electrode = rng.integers(0, 2, n_qp)
    load = ElectrostaticLoad(phi, w, electrode, gap, eps0, 9.0, 11.0, 1.5, 0.7)
    for t, zeta in ((0.0, rng.normal(size=n) * 0.5), (2.1, rng.normal(size=n) * 0.5)):
        v2 = np.where(electrode == 1, (11.0 + 1.5 * math.cos(0.7 * t)) ** 2, 81.0)
        g = gap - phi @ zeta
        f_ref = phi.T @ (0.5 * eps0 * w * v2 / g**2)
        k_ref = phi.T @ ((eps0 * w * v2 / g**3)[:, None] * phi)
        np.testing.assert_allclose(load.force(zeta, t), f_ref, rtol=0, atol=1e-14 * np.abs(f_ref).max())
        np.testing.assert_allclose(load.stiffness(zeta, t), k_ref, rtol=0, atol=1e-14 * np.abs(k_ref).max())
    zeta = np.linalg.lstsq(phi[:1], [gap * (1 - 0.5 * MIN_GAP_FRACTION)], rcond=None)[0]   # point 0 floored
    assert load.local_gaps(zeta)[0] == load.gmin
    k = load.stiffness(zeta, 0.3)
    e = 1e-6 * gap
    fd = np.column_stack([(load.force(zeta + e * u, 0.3) - load.force(zeta - e * u, 0.3)) / (2 * e) for u in np.eye(n)])
    np.testing.assert_allclose(k, fd, rtol=0, atol=1e-7 * np.abs(k).max())


def test_real_patch_force_against_the_rom_force_at_10v(basis):
    """On the real static state at 10 V the patch is neither rigid nor untilted: the solid's
    resultant differs from the ROM's force at the CoM gap by the patch's bending and tilt
    (second order in the gap variation over the patch: u_n varies by 1.1e-3 g over it), measured
    +3.2e-7 (sense) and +1.8e-7 (drive); bound 2e-6."""
    d = DEVICE
    st = equilibrium(basis, PATCHES, d.gap_m, d.permittivity_f_m, 10.0, 10.0)
    for role, name in PATCHES.items():
        pq = basis.patches[name]
        phi = basis.patch_shapes[name]
        load = ElectrostaticLoad(phi, pq.weights_m2, np.zeros(len(pq.weights_m2)), d.gap_m,
                                 d.permittivity_f_m, 10.0, 10.0, 0.0, 0.0)
        f_solid = load.point_forces(st.zeta, 0.0).sum()
        u_com = st.com_m[1 if role == "sense" else 2]
        f_rom = d.permittivity_f_m * d.electrode_area_m2 * 100.0 / (2 * (d.gap_m - u_com) ** 2)
        assert abs(f_solid / f_rom - 1) < 2e-6


def test_exudyn_floating_frame_equals_the_rotating_frame_equations(mesh, basis):
    """exudyn's ObjectFFRFreducedOrder on the frame spinning at Omega = 3000 rad/s about x,
    linearised (ComputeLinearizedSystem), against the rotating-frame equations written directly
    from the full FE mass matrix and the basis (M zeta'' + 2 Psi^T M (w x Psi) zeta' +
    (K + Psi^T M (w x (w x Psi))) zeta = ...): stiffness (with centrifugal softening), the
    gyroscopic matrix and the first four gyroscopic frequencies agree to 1e-10."""
    import exudyn as exu

    om = 3000.0
    body = SolidBody(basis, PATCHES, DEVICE.gap_m, DEVICE.permittivity_f_m, 200.0, om, 0.0, 0.0,
                     damping=False, electrostatics=False)
    mx, kx, dx = (np.asarray(x) for x in body.mbs.ComputeLinearizedSystem(exu.SimulationSettings()))
    s = slice(body.modal_index, body.modal_index + body.n)
    m, k, d = mx[s, s], kx[s, s], dx[s, s]
    # the same from the full matrices (SI -> model units: mass 1e12, time 1e6, stiffness 1)
    fes = ngs.VectorH1(mesh, order=SETTINGS.order, dirichlet="clamp")
    assert fes.ndof == basis.psi.shape[0]
    from gyroval.fem.solid.reduced import assemble

    _, mass, _ = assemble(fes.mesh, fes, stiffness_voigt(DEVICE, SETTINGS), DEVICE.density_kg_m3)
    psi = basis.psi
    w_psi = -om * cross_columns(fes, psi)[:, 0::3]            # (Omega e_x) x psi
    ww_psi = -om * cross_columns(fes, w_psi)[:, 0::3]
    gyro = 2.0 * psi.T @ (mass @ w_psi) * 1e6                  # kg/s -> ng/us
    cent = psi.T @ (mass @ ww_psi)                             # N/m
    np.testing.assert_allclose(m, basis.mass * 1e12, rtol=1e-12)
    np.testing.assert_allclose(k, basis.stiffness + cent, rtol=0, atol=1e-10 * np.abs(basis.stiffness).max())
    np.testing.assert_allclose(d, gyro, rtol=0, atol=1e-10 * np.abs(gyro).max())

    def freqs(mm, kk, dd):
        n = len(mm)
        a = np.block([[np.zeros((n, n)), np.eye(n)], [-np.linalg.solve(mm, kk), -np.linalg.solve(mm, dd)]])
        return np.sort(np.abs(np.linalg.eigvals(a).imag))[::2][:4]

    np.testing.assert_allclose(freqs(m, k, d), freqs(basis.mass * 1e12, basis.stiffness + cent, gyro), rtol=1e-10)
