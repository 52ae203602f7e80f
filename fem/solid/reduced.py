"""The solid's reduced basis: clamped eigenmodes plus static modes of the electrode loads,
projected from the full-solid NGSolve matrices (docs/solid-model.md, "The reduced model").

Basis (ndof, n) in the coefficient space of the NGSolve space ``fes`` (any order, clamp at
x = 0 as its Dirichlet set):

* ``n_modes`` clamped eigenmodes K phi = w^2 M phi on the free dofs (shift-invert Lanczos,
  scipy ``eigsh`` with one sparse LU of K_ff);
* one static mode per electrode patch, s = K_ff^-1 f_e with f_e the patch's unit normal
  pressure, M-orthogonalised against the eigenmodes and the previous static modes (so the
  reduced M, K are block diagonal: M-orthogonality to an eigenvector is K-orthogonality).

Every basis vector is scaled to psi^T M psi = m (the body's mass): a coordinate is a
mass-weighted RMS displacement (m). ``patch_shapes`` hold the normal displacement per unit
coordinate at each patch's quadrature points (eq. (S3) of docs/solid-model.md), the
electrostatic load's only geometric input; ``invariants`` the floating-frame integrals of
ObjectFFRFreducedOrder (eq. (S1)), computed from the FE fields themselves (rigid translation
and rotation interpolated in ``fes``), so they hold for any element order.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as sla


@dataclass(frozen=True)
class PatchQuadrature:
    """Quadrature of one electrode patch (a named boundary region, flat): points (n_qp, 3) m,
    weights (n_qp,) m^2 (sum = patch area), unit normal (3,) toward its electrode."""

    name: str
    points_m: np.ndarray
    weights_m2: np.ndarray
    normal: np.ndarray

    @property
    def area_m2(self) -> float:
        return float(np.sum(self.weights_m2))


def patch_quadrature(mesh, region: str, normal, order: int = 6) -> PatchQuadrature:
    """NGSolve's rule of ``order`` on every surface element of boundary ``region`` (flat
    triangles: weight = rule weight x 2 x area; flat quadrilaterals: the bilinear map's
    Jacobian at each point). ValueError if the region is empty."""
    import ngsolve as ngs

    rules = {}
    for et in (ngs.TRIG, ngs.QUAD):
        ir = ngs.IntegrationRule(et, int(order))
        rules[et] = (np.array([p[0] for p in ir.points]), np.array([p[1] for p in ir.points]),
                     np.array(list(ir.weights)))
    pts, wts = [], []
    for el in mesh.Elements(ngs.BND):
        if el.mat != region:
            continue
        v = np.array([mesh[vv].point for vv in el.vertices], dtype=float)
        if len(v) == 3:
            xi, eta, w = rules[ngs.TRIG]
            e1, e2 = v[1] - v[0], v[2] - v[0]
            pts.append(v[0] + np.outer(xi, e1) + np.outer(eta, e2))
            wts.append(w * float(np.linalg.norm(np.cross(e1, e2))))
        elif len(v) == 4:   # bilinear map of [0,1]^2 onto v0 v1 v2 v3
            xi, eta, w = rules[ngs.QUAD]
            n = [(1 - xi) * (1 - eta), xi * (1 - eta), xi * eta, (1 - xi) * eta]
            pts.append(sum(np.outer(n[k], v[k]) for k in range(4)))
            dxi = np.outer(1 - eta, v[1] - v[0]) + np.outer(eta, v[2] - v[3])
            deta = np.outer(1 - xi, v[3] - v[0]) + np.outer(xi, v[2] - v[1])
            wts.append(w * np.linalg.norm(np.cross(dxi, deta), axis=1))
        else:
            raise ValueError(f"patch region {region!r}: surface element with {len(v)} vertices")
    if not pts:
        raise ValueError(f"patch region {region!r}: no surface elements in the mesh "
                         f"(boundaries: {sorted(set(mesh.GetBoundaries()))})")
    n = np.asarray(normal, dtype=float)
    return PatchQuadrature(region, np.concatenate(pts), np.concatenate(wts), n / np.linalg.norm(n))


def assemble(mesh, fes, stiffness_voigt: np.ndarray, density_kg_m3: float):
    """(K, M, solve) of linear elasticity on ``fes`` (SI): K, M copies of NGSolve's matrices on
    all dofs (int gamma(v)^T C gamma(u) dx, int rho u.v dx; fem.solid.material), ``solve(rhs)``
    K_ff^-1 rhs on the free dofs by NGSolve's sparse Cholesky with one refinement step (as
    fem.solid.full.SolidFE.solve)."""
    import ngsolve as ngs

    from .material import energy_density

    u, v = fes.TnT()
    a = ngs.BilinearForm(fes, symmetric=True)
    a += energy_density(stiffness_voigt, u, v) * ngs.dx
    m = ngs.BilinearForm(fes, symmetric=True)
    m += float(density_kg_m3) * ngs.InnerProduct(u, v) * ngs.dx
    with ngs.TaskManager():
        a.Assemble()
        m.Assemble()
    k_full = _symmetric_csr(a.mat, fes.ndof)
    m_full = _symmetric_csr(m.mat, fes.ndof)
    inv = a.mat.Inverse(fes.FreeDofs(), inverse="sparsecholesky")
    idx = np.flatnonzero(_free_mask(fes))
    kff = k_full[idx][:, idx].tocsr()
    x, y = a.mat.CreateColVector(), a.mat.CreateColVector()

    def chol(rhs):
        full = np.zeros(fes.ndof)
        full[idx] = rhs
        x.FV().NumPy()[:] = full
        y.data = inv * x
        return y.FV().NumPy()[idx].copy()

    def solve(rhs):
        sol = chol(rhs)
        return sol + chol(rhs - kff @ sol)

    solve.keep = (a, m, inv, x, y)   # the NGSolve objects must outlive the function
    return k_full, m_full, solve


def _symmetric_csr(mat, n: int) -> sp.csr_matrix:
    """A full scipy CSR copy of an NGSolve matrix assembled with symmetric=True (stored as its
    lower triangle): L + L^T - diag."""
    low = sp.csr_matrix(mat.CSR(), shape=(n, n), copy=True)
    if sp.triu(low, 1).nnz:        # stored in full
        return low
    return (low + low.T - sp.diags(low.diagonal())).tocsr()


def tip_mean_rows(mesh, fes, density_kg_m3: float) -> np.ndarray:
    """(3, ndof): the tip body's mass-weighted mean displacement (x, y, z), its CoM's motion
    (the definition of fem.solid.full.SolidFE.com)."""
    import ngsolve as ngs

    v = fes.TestFunction()
    tip = mesh.Materials("tip")
    mass = density_kg_m3 * ngs.Integrate(1.0, mesh, definedon=tip)
    rows = []
    for axis in range(3):
        lf = ngs.LinearForm(fes)
        lf += density_kg_m3 / mass * v[axis] * ngs.dx(definedon=tip)
        lf.Assemble()
        rows.append(lf.vec.FV().NumPy().copy())
    return np.array(rows)


def field_values(mesh, fes, vectors: np.ndarray, points_m: np.ndarray) -> np.ndarray:
    """Displacement of each coefficient vector (ndof, n) at points (k, 3): shape (k, 3, n)."""
    import ngsolve as ngs

    gf = ngs.GridFunction(fes)
    mips = mesh(points_m[:, 0], points_m[:, 1], points_m[:, 2])
    out = np.empty((len(points_m), 3, vectors.shape[1]))
    for j in range(vectors.shape[1]):
        gf.vec.FV().NumPy()[:] = vectors[:, j]
        out[:, :, j] = np.asarray(gf(mips)).reshape(len(points_m), 3)
    return out


def rigid_fields(fes) -> tuple[np.ndarray, np.ndarray]:
    """(T, X): the translations e_x, e_y, e_z as coefficient vectors (ndof, 3) and the position
    field x (ndof,), interpolated in ``fes`` (exact: polynomials of degree <= 1)."""
    import ngsolve as ngs

    gf = ngs.GridFunction(fes)
    t = np.empty((fes.ndof, 3))
    for k, cf in enumerate(((1, 0, 0), (0, 1, 0), (0, 0, 1))):
        gf.Set(ngs.CF(cf))
        t[:, k] = gf.vec.FV().NumPy()
    gf.Set(ngs.CF((ngs.x, ngs.y, ngs.z)))
    return t, gf.vec.FV().NumPy().copy()


def cross_columns(fes, vectors: np.ndarray) -> np.ndarray:
    """exudyn's ComputeSkewMatrix in FE coefficients: columns 3 j + k = (field j) x e_k;
    valid for a product space (components in one scalar space, blocks x | y | z)."""
    ndof = vectors.shape[0]
    ns = ndof // 3
    vx, vy, vz = vectors[:ns], vectors[ns:2 * ns], vectors[2 * ns:]
    out = np.zeros((ndof, 3 * vectors.shape[1]))
    zero = np.zeros_like(vx)
    for k, (cx, cy, cz) in enumerate(((zero, vz, -vy), (-vz, zero, vx), (vy, -vx, zero))):  # v x e_k
        out[:ns, k::3], out[ns:2 * ns, k::3], out[2 * ns:, k::3] = cx, cy, cz
    return out


def ffrf_invariants(fes, mass: sp.spmatrix, psi: np.ndarray) -> dict[str, np.ndarray]:
    """The mass integrals of ObjectFFRFreducedOrder (exudyn.FEM.ObjectFFRFreducedOrderInterface's
    definitions with its nodal Phit, xRef replaced by the FE rigid fields), SI."""
    t, x = rigid_fields(fes)
    xt = cross_columns(fes, x[:, None])            # (ndof, 3)
    pt = cross_columns(fes, psi)                   # (ndof, 3 n)
    mt, mx, mp, mpt = mass @ t, mass @ xt, mass @ psi, mass @ pt
    m_tt = t.T @ mt
    total = float(m_tt[0, 0])
    return {"mass": total, "Mtt": m_tt, "centerOfMass": (mt.T @ x) / total, "inertia": xt.T @ mx,
            "mPsiTildePsi": pt.T @ mp, "mPsiTildePsiTilde": pt.T @ mpt, "mPhitTPsi": t.T @ mp,
            "mPhitTPsiTilde": t.T @ mpt, "mXRefTildePsi": xt.T @ mp, "mXRefTildePsiTilde": xt.T @ mpt}


@dataclass(frozen=True)
class ReducedBasis:
    """Reduced basis and its matrices (SI). ``psi`` (ndof, n): columns = eigenmodes then static
    modes; ``clamped_hz`` (n_modes,): the full solid's clamped eigenfrequencies (Omega = 0,
    no load); ``stiffness``, ``mass`` (n, n): psi^T K psi, psi^T M psi; ``patch_shapes``: per
    patch name (n_qp, n) normal displacement per unit coordinate; ``points``: named points'
    displacement (3, n) per unit coordinate; ``static_dropped``: static modes left out as
    already in the span (relative norm after orthogonalisation < 1e-10)."""

    n_modes: int
    psi: np.ndarray
    clamped_hz: np.ndarray
    stiffness: np.ndarray
    mass: np.ndarray
    patches: dict[str, PatchQuadrature]
    patch_shapes: dict[str, np.ndarray]
    points: dict[str, np.ndarray]
    invariants: dict[str, np.ndarray]
    static_dropped: tuple[str, ...] = ()
    eigen_residual: float = math.nan   # max ||K phi - w^2 M phi|| / ||K phi|| of the eigenmodes
    info: dict = field(default_factory=dict)

    @property
    def size(self) -> int:
        return self.psi.shape[1]

    def frequencies_hz(self) -> np.ndarray:
        """Eigenfrequencies of the reduced (K, M), Hz, ascending (Omega = 0, no load)."""
        import scipy.linalg as sl

        w2 = sl.eigh(self.stiffness, self.mass, eigvals_only=True)
        return np.sqrt(np.maximum(w2, 0.0)) / (2 * math.pi)


def _free_mask(fes) -> np.ndarray:
    return np.array(list(fes.FreeDofs()), dtype=bool)


def reduced_basis(mesh, fes, stiffness: sp.spmatrix, mass: sp.spmatrix, n_modes: int,
                  patches: list[PatchQuadrature], points_m: dict[str, tuple[float, float, float]] | None = None,
                  static_modes: bool = True, solve=None, functionals: dict[str, np.ndarray] | None = None
                  ) -> ReducedBasis:
    """The basis of the module docstring from the full-solid K, M (SI, all dofs of ``fes``;
    the free dofs are fes.FreeDofs(), the clamp its Dirichlet set). ``solve``: K_ff^-1 on the
    free dofs (default: scipy's sparse LU); ``functionals``: named (3, ndof) displacement
    functionals (e.g. the tip's mean, tip_mean_rows) reported in ``points`` beside the
    point evaluations of ``points_m``."""
    if isinstance(n_modes, bool) or not isinstance(n_modes, (int, np.integer)) or n_modes < 1:
        raise ValueError(f"solid_modes = {n_modes!r}: must be an integer >= 1")
    free = _free_mask(fes)
    idx = np.flatnonzero(free)
    kff = sp.csc_matrix(stiffness)[idx][:, idx]
    mff = sp.csr_matrix(mass)[idx][:, idx]
    if solve is None:
        solve = sla.splu(kff).solve
    op = sla.LinearOperator(kff.shape, matvec=solve, dtype=float)
    w2, vec = sla.eigsh(kff, k=int(n_modes), M=mff, sigma=0.0, OPinv=op, which="LM", tol=0.0)
    order = np.argsort(w2)
    vec = vec[:, order]
    kv = kff @ vec
    w2 = np.einsum("ij,ij->j", vec, kv) / np.einsum("ij,ij->j", vec, mff @ vec)   # Rayleigh quotients
    resid = float(np.max(np.linalg.norm(kv - (mff @ vec) * w2, axis=0) / np.linalg.norm(kv, axis=0)))
    cols = [vec[:, j] for j in range(vec.shape[1])]
    dropped = []
    if static_modes:
        import ngsolve as ngs

        v = fes.TestFunction()
        for pq in patches:
            lf = ngs.LinearForm(fes)
            lf += ngs.InnerProduct(ngs.CF(tuple(pq.normal)), v) * ngs.ds(pq.name)
            lf.Assemble()
            s = solve(lf.vec.FV().NumPy()[idx].copy())
            norm0 = math.sqrt(s @ (mff @ s))
            for _ in range(2):                        # M-Gram-Schmidt, twice (round-off)
                for c in cols:
                    s = s - c * ((c @ (mff @ s)) / (c @ (mff @ c)))
            if math.sqrt(max(s @ (mff @ s), 0.0)) < 1e-10 * norm0:
                dropped.append(pq.name)
                continue
            cols.append(s)
    psi = np.zeros((fes.ndof, len(cols)))
    psi[idx] = np.column_stack(cols)
    t, _ = rigid_fields(fes)
    total = float(t[:, 0] @ (mass @ t[:, 0]))       # the body's mass, kg
    mp = mass @ psi
    psi = psi * np.sqrt(total / np.einsum("ij,ij->j", psi, mp))
    kr, mr = psi.T @ (stiffness @ psi), psi.T @ (mass @ psi)
    kr, mr = 0.5 * (kr + kr.T), 0.5 * (mr + mr.T)
    shapes = {}
    for pq in patches:
        vals = field_values(mesh, fes, psi, pq.points_m)           # (n_qp, 3, n)
        shapes[pq.name] = np.einsum("k,qkn->qn", pq.normal, vals)
    pts = {}
    for name, p in (points_m or {}).items():
        pts[name] = field_values(mesh, fes, psi, np.array([p], dtype=float))[0]
    for name, rows in (functionals or {}).items():
        pts[name] = rows @ psi
    inv = ffrf_invariants(fes, mass, psi)
    return ReducedBasis(int(n_modes), psi, np.sqrt(w2) / (2 * math.pi), kr, mr, {p.name: p for p in patches},
                        shapes, pts, inv, tuple(dropped), resid,
                        {"ndof": int(fes.ndof), "free_dofs": int(len(idx)),
                         "point_positions_m": {k: tuple(map(float, p)) for k, p in (points_m or {}).items()}})


#: named outputs of the reduced solid: the beam end's centre (a point) and the tip-body CoM
#: (the tip's mass-weighted mean displacement, as fem.solid.full)
POINTS = ("beam_end", "com")
#: quadrature order on the electrode patches (triangle rule; the pressure is smooth on a patch)
PATCH_ORDER = 6


def device_basis(device, settings, mesh=None) -> ReducedBasis:
    """The reduced basis of ``device`` with ``settings`` (fem.solid.settings.SolidSettings):
    its graded mesh (fem.solid.geometry.solid_mesh, or ``mesh``), VectorH1 of settings.order
    clamped on 'clamp', ``settings.solid_modes`` clamped modes and the two patch static modes."""
    from . import _ngsolve
    from .geometry import PATCHES, solid_layout, solid_mesh
    from .material import stiffness_voigt

    ngs = _ngsolve.ngsolve()
    lay = solid_layout(device, settings)
    mesh = mesh if mesh is not None else solid_mesh(device, settings)
    fes = ngs.VectorH1(mesh, order=settings.order, dirichlet="clamp")
    k, m, solve = assemble(mesh, fes, stiffness_voigt(device, settings), device.density_kg_m3)
    patches = [patch_quadrature(mesh, PATCHES["sense"], (0.0, 1.0, 0.0), PATCH_ORDER),
               patch_quadrature(mesh, PATCHES["drive"], (0.0, 0.0, 1.0), PATCH_ORDER)]
    points = {"beam_end": (lay.beam_end_x_m, 0.0, 0.0)}
    basis = reduced_basis(mesh, fes, k, m, settings.solid_modes, patches, points, solve=solve,
                          functionals={"com": tip_mean_rows(mesh, fes, device.density_kg_m3)})
    basis.info["point_positions_m"]["com"] = (lay.com_x_m, 0.0, 0.0)
    basis.info.update({"mesh_elements": int(mesh.ne), "order": int(settings.order)})
    return basis
