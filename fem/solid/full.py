"""The full 3D solid (docs/solid-model.md, "Full solid"): VectorH1 elements of order p on the
graded mesh, clamped on ``clamp``; stiffness K and mass M (SI, free DOFs), the first sense and
drive bending frequencies at Omega = 0, static deflection under a tip load, the electrostatic
statics with the local gap on each electrode patch and the static pull-in.

Electrostatics (docs/solid-model.md, eq. E1): on each patch the pressure
p = eps0 V^2 / (2 (g - u_n)^2) acts along the face normal n (+y sense, +z drive), u_n the
local normal displacement (tilt of the face included). With the patch quadrature (points x_i,
weights w_i) and B the sparse map from the free DOFs to u_n(x_i), the load is
f(u) = B^T (w * p(B u)); statics K u = f(u) is condensed exactly onto the patch points,
d = B u = S (w * p(d)) with S = B K^-1 B^T, and solved by Newton with the consistent tangent
I - S diag(w p'(d)), p' = eps0 V^2 / (g - d)^3. Pull-in: the largest V^2 on the branch
parametrised by one patch's mean deflection (the fold, where the tangent is singular).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from scipy.optimize import minimize_scalar
from scipy.sparse.linalg import LinearOperator, eigsh

from gyroval.rom.device import Device, OperatingPoint
from gyroval.rom.errors import NumericalFailure
from gyroval.rom.interface import Outcome

from . import _ngsolve
from .geometry import CLAMP, PATCHES, solid_layout, solid_mesh
from .material import energy_density, stiffness_voigt
from .settings import SolidSettings

PLANES = ("sense", "drive")
_AXIS = {"sense": 1, "drive": 2}
#: Newton tolerance on the patch deflections, fraction of the gap
NEWTON_TOL = 1e-13


@dataclass(frozen=True)
class SolidModes:
    """Eigenfrequencies at Omega = 0, V = 0 (Hz, ascending) and each mode's tip-body CoM
    displacement (y, z) (mass-normalised shape); sense/drive: the first y- / z-dominated mode."""

    freq_hz: np.ndarray
    com_yz: np.ndarray
    sense_hz: float
    drive_hz: float
    shapes: np.ndarray = field(repr=False)


@dataclass(frozen=True)
class SolidStatics:
    """Electrostatic equilibrium: CoM deflections toward each electrode (m, nan without one),
    the largest patch deflection / g, Newton iterations, the final step / g and the displacement
    on the free DOFs (m; None without an equilibrium)."""

    outcome: Outcome
    sense_deflection_m: float
    drive_deflection_m: float
    max_patch_fraction: float
    iterations: int
    step: float
    message: str = ""
    displacement: np.ndarray | None = field(default=None, repr=False)


@dataclass(frozen=True)
class PullIn:
    """Static pull-in along the ray of the operating point's biases: the larger bias at the fold
    (V; the common bias for equal biases), the plane that folds, its mean patch deflection / g
    and CoM deflection (m) there, and both electrode biases at the fold (V)."""

    voltage_v: float
    plane: str
    patch_mean_fraction: float
    com_deflection_m: float
    sense_bias_v: float = float("nan")
    drive_bias_v: float = float("nan")


class SolidFE:
    """The full solid of a Device (SI). ``K``, ``M``: scipy CSR on the free DOFs;
    ``free_dofs``: their indices in NGSolve's numbering; ``com``: (2, nfree) tip-body CoM
    (y, z) displacement functionals; ``patch_ops[plane]``: (B, w) patch operators."""

    def __init__(self, device: Device, settings: SolidSettings | None = None, mesh=None):
        ng = _ngsolve.ngsolve()
        self.device, self.settings = device, settings or SolidSettings()
        self.layout = solid_layout(device, self.settings)
        self.mesh = mesh if mesh is not None else solid_mesh(device, self.settings)
        p = self.settings.order
        self.fes = fes = ng.VectorH1(self.mesh, order=p, dirichlet=CLAMP)
        u, v = fes.TnT()
        C = stiffness_voigt(device, self.settings)
        k = ng.BilinearForm(fes, symmetric=True)
        k += energy_density(C, u, v) * ng.dx
        m = ng.BilinearForm(fes, symmetric=True)
        m += device.density_kg_m3 * u * v * ng.dx
        k.Assemble()
        m.Assemble()
        self._k = k
        mask = np.array(list(fes.FreeDofs()), dtype=bool)
        self.free_dofs = np.flatnonzero(mask)
        n = fes.ndof
        self.K = sp.csr_matrix(k.mat.CSR(), shape=(n, n))[mask][:, mask].tocsr()
        self.M = sp.csr_matrix(m.mat.CSR(), shape=(n, n))[mask][:, mask].tocsr()
        self._inv = k.mat.Inverse(fes.FreeDofs(), inverse="sparsecholesky")
        self._x, self._y = k.mat.CreateColVector(), k.mat.CreateColVector()
        tip_mass = device.density_kg_m3 * ng.Integrate(1.0, self.mesh, definedon=self.mesh.Materials("tip"))
        self.tip_mass_kg = tip_mass
        rows = []
        for axis in (1, 2):
            lf = ng.LinearForm(fes)
            lf += device.density_kg_m3 / tip_mass * v[axis] * ng.dx(definedon=self.mesh.Materials("tip"))
            lf.Assemble()
            rows.append(lf.vec.FV().NumPy()[mask].copy())
        self.com = np.array(rows)
        self.patch_ops = {plane: self._patch_operator(plane, mask) for plane in PLANES}
        self._flex = None

    # --- linear algebra -------------------------------------------------------------
    def _cholesky_solve(self, rhs: np.ndarray) -> np.ndarray:
        full = np.zeros(self.fes.ndof)
        full[self.free_dofs] = rhs
        self._x.FV().NumPy()[:] = full
        self._y.data = self._inv * self._x
        return self._y.FV().NumPy()[self.free_dofs].copy()

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        """K^-1 rhs on the free DOFs: sparse Cholesky and one step of iterative refinement
        (relative residual ~3e-8 -> ~7e-9 on the graded meshes)."""
        x = self._cholesky_solve(rhs)
        return x + self._cholesky_solve(rhs - self.K @ x)

    def _patch_operator(self, plane: str, mask: np.ndarray):
        ng = _ngsolve.ngsolve()
        from ngsolve.comp import IntegrationRuleSpaceSurface
        region = self.mesh.Boundaries(PATCHES[plane])
        irs = IntegrationRuleSpaceSurface(self.mesh, order=2 * self.settings.order + 4, definedon=region)
        rules = irs.GetIntegrationRules()
        u, q = self.fes.TrialFunction(), irs.TestFunction()
        b = ng.BilinearForm(trialspace=self.fes, testspace=irs)
        b += u[_AXIS[plane]] * q * ng.ds(definedon=region, intrules=rules)
        b.Assemble()
        w = ng.LinearForm(irs)
        w += q * ng.ds(definedon=region, intrules=rules)
        w.Assemble()
        wv = w.vec.FV().NumPy().copy()
        keep = wv > 0.0
        WB = sp.csr_matrix(b.mat.CSR(), shape=(irs.ndof, self.fes.ndof))[keep][:, mask]
        return (sp.diags(1.0 / wv[keep]) @ WB).tocsr(), wv[keep]

    # --- modes and linear statics ------------------------------------------------------
    def modes(self, n_modes: int = 4) -> SolidModes:
        """The first ``n_modes`` eigenpairs of K x = w^2 M x (shift-invert about 0)."""
        op = LinearOperator(self.K.shape, matvec=self.solve, dtype=float)
        vals, vecs = eigsh(self.K, k=n_modes, M=self.M, sigma=0.0, OPinv=op, which="LM", tol=1e-14)
        order = np.argsort(vals)
        vecs = vecs[:, order]
        # Rayleigh quotients with the assembled K and M: second order in the eigenvector error
        vals = np.einsum("ij,ij->j", vecs, self.K @ vecs) / np.einsum("ij,ij->j", vecs, self.M @ vecs)
        if np.any(vals <= 0.0):
            raise NumericalFailure(f"solid eigen solve: non-positive eigenvalue {vals.min()!r}")
        f = np.sqrt(vals) / (2.0 * np.pi)
        cyz = (self.com @ vecs).T
        sense = [i for i in range(n_modes) if abs(cyz[i, 0]) > abs(cyz[i, 1])]
        drive = [i for i in range(n_modes) if abs(cyz[i, 1]) > abs(cyz[i, 0])]
        if not sense or not drive:
            raise NumericalFailure(f"solid eigen solve: no sense or drive bending mode in the first {n_modes}")
        return SolidModes(freq_hz=f, com_yz=cyz, sense_hz=float(f[sense[0]]), drive_hz=float(f[drive[0]]),
                          shapes=vecs)

    def tip_load(self, force_n: float, plane: str) -> np.ndarray:
        """Static displacement (free DOFs) under the force ``force_n`` (N) at the tip-body CoM
        along y (sense) or z (drive), applied as a uniform body force over the tip box (no
        moment about the CoM)."""
        # the CoM row is (rho / M) int_tip v dV = (1 / V_tip) int_tip v dV: the load of a unit force
        return self.solve(force_n * self.com[_AXIS[plane] - 1])

    def com_deflection_m(self, u: np.ndarray) -> tuple[float, float]:
        """Tip-body CoM displacement (y, z), m."""
        y, z = self.com @ u
        return float(y), float(z)

    # --- electrostatics ----------------------------------------------------------------
    def _flexibility(self):
        """The patch system in the trace DOFs z (the free DOFs with a trace on a patch, n_t):
        Bc (points x n_t, d = Bc z), F = P K^-1 P^T (n_t x n_t), CY = c K^-1 P^T (2 x n_t)."""
        if self._flex is None:
            B = sp.vstack([self.patch_ops[p][0] for p in PLANES]).tocsr()
            cols = np.unique(B.indices)
            Bc = B[:, cols].toarray()
            F = np.empty((cols.size, cols.size))
            CY = np.empty((2, cols.size))
            for j, c in enumerate(cols):
                e = np.zeros(self.K.shape[0])
                e[c] = 1.0
                y = self.solve(e)
                F[:, j] = y[cols]
                CY[:, j] = self.com @ y
            self._flex = (Bc, 0.5 * (F + F.T), CY)
        return self._flex

    def _split(self):
        n_s = self.patch_ops["sense"][1].size
        w = np.concatenate([self.patch_ops[p][1] for p in PLANES])
        return n_s, w

    def _pressure(self, d: np.ndarray, vs: float, vd: float):
        """Pressure per patch point and its derivative in d (SI), eq. E1."""
        g, eps0 = self.device.gap_m, self.device.permittivity_f_m
        n_s, _ = self._split()
        v2 = np.empty_like(d)
        v2[:n_s], v2[n_s:] = vs * vs, vd * vd
        gap = g - d
        return eps0 * v2 / (2 * gap**2), eps0 * v2 / gap**3

    def patch_load(self, d: np.ndarray, vs: float, vd: float) -> np.ndarray:
        """The generalised load B^T (w p(d)) on the free DOFs (N) for the patch-point
        deflections d (sense points first, then drive; m)."""
        B = sp.vstack([self.patch_ops[p][0] for p in PLANES]).tocsr()
        _, w = self._split()
        return B.T @ (w * self._pressure(d, vs, vd)[0])

    def _residual(self, z: np.ndarray, vs: float, vd: float, lam: float = 1.0):
        """R(z) = z - lam F Bc^T (w p(Bc z)), its Jacobian, the load term F Bc^T w p and p."""
        Bc, F, _ = self._flexibility()
        _, w = self._split()
        p, dp = self._pressure(Bc @ z, vs, vd)
        load = F @ (Bc.T @ (w * p))
        J = np.eye(z.size) - lam * F @ (Bc.T @ ((w * dp)[:, None] * Bc))
        return z - lam * load, J, load, p

    def statics(self, op: OperatingPoint, max_iter: int = 60) -> SolidStatics:
        """Electrostatic equilibrium under the DC biases (sense on the sense patch, drive on the
        drive patch), Newton from u = 0; no equilibrium when Newton leaves the gap, stalls or
        ends on the unstable branch."""
        Bc, _, CY = self._flexibility()
        _, w = self._split()
        g = self.device.gap_m
        vs, vd = op.v_dc_sense_v, op.v_dc_drive_v
        z = np.zeros(Bc.shape[1])
        step = np.inf
        for it in range(1, max_iter + 1):
            R, J, _, _ = self._residual(z, vs, vd)
            delta = np.linalg.solve(J, -R)
            z = z + delta
            d = Bc @ z
            step = float(np.max(np.abs(Bc @ delta)) / g)
            if not np.all(np.isfinite(d)) or np.max(d) >= g:
                break
            if step < NEWTON_TOL:
                _, J, _, p = self._residual(z, vs, vd)
                if np.min(np.linalg.eigvals(J).real) <= 0.0:  # the unstable branch
                    break
                cy, cz = CY @ (Bc.T @ (w * p))
                u = self.solve(self.patch_load(d, vs, vd))
                return SolidStatics(Outcome.CONVERGED, float(cy), float(cz), float(np.max(d) / g), it, step,
                                    displacement=u)
        return SolidStatics(Outcome.NO_EQUILIBRIUM, np.nan, np.nan, np.nan, it, step,
                            message=f"no stable static equilibrium at V_s = {vs} V, V_d = {vd} V "
                                    "(Newton left the gap, stalled or reached the unstable branch)")

    def _branch(self, t: float, plane: str, ratio: tuple[float, float], z0: np.ndarray):
        """(lambda = V^2, z) on the static branch whose ``plane`` patch has mean deflection t*g
        (biases sqrt(lambda) * ratio); Newton on (z, lambda)."""
        Bc, _, _ = self._flexibility()
        n_s, w = self._split()
        g = self.device.gap_m
        sel = np.zeros(Bc.shape[0], dtype=bool)
        sel[:n_s] = plane == "sense"
        sel[n_s:] = plane == "drive"
        a = (np.where(sel, w, 0.0) / w[sel].sum()) @ Bc
        z, lam = z0.copy(), 0.0
        for _ in range(60):
            R, J, load, _ = self._residual(z, ratio[0], ratio[1], lam)
            A = np.zeros((z.size + 1, z.size + 1))
            A[:-1, :-1], A[:-1, -1], A[-1, :-1] = J, -load, a
            delta = np.linalg.solve(A, -np.concatenate([R, [a @ z - t * g]]))
            z, lam = z + delta[:-1], lam + delta[-1]
            if np.max(np.abs(Bc @ delta[:-1])) < NEWTON_TOL * g and abs(delta[-1]) <= 1e-13 * abs(lam):
                return lam, z
            if not np.isfinite(lam) or np.max(Bc @ z) >= g:
                break
        raise NumericalFailure(f"solid pull-in branch: Newton did not converge at mean {plane} deflection {t} g")

    def pull_in(self, op: OperatingPoint | None = None, plane: str | None = None) -> PullIn:
        """Static pull-in along the ray of ``op``'s biases (default equal biases): the fold of
        each plane's branch (bounded maximisation of V^2 over its mean patch deflection); the
        lower is the device's."""
        vs, vd = (1.0, 1.0) if op is None else (op.v_dc_sense_v, op.v_dc_drive_v)
        scale = max(abs(vs), abs(vd))
        ratio = (vs / scale, vd / scale)
        best, best_lam = None, np.inf
        for pl in (PLANES if plane is None else (plane,)):
            if ratio[PLANES.index(pl)] == 0.0:
                continue
            cache = {"d": np.zeros(self._flexibility()[0].shape[1])}

            def neg(t, pl=pl, cache=cache):
                lam, d = self._branch(t, pl, ratio, cache["d"])
                cache["d"], cache[t] = d, (lam, d)
                return -lam
            try:
                res = minimize_scalar(neg, bounds=(0.2, 0.6), method="bounded", options={"xatol": 1e-9})
            except NumericalFailure:
                continue  # the other plane folds first on this ray
            lam, z = cache[res.x]
            if lam < best_lam:
                Bc, _, CY = self._flexibility()
                _, w = self._split()
                cy, cz = lam * (CY @ (Bc.T @ (w * self._pressure(Bc @ z, ratio[0], ratio[1])[0])))
                best_lam = lam
                v = float(np.sqrt(lam))
                best = PullIn(voltage_v=v, plane=pl, patch_mean_fraction=float(res.x),
                              com_deflection_m=float(cy if pl == "sense" else cz),
                              sense_bias_v=v * ratio[0], drive_bias_v=v * ratio[1])
        if best is None:
            raise NumericalFailure("solid pull-in: no plane's branch could be followed to its fold")
        return best

    # --- export --------------------------------------------------------------------------
    def export(self) -> dict:
        """K, M (scipy CSR, free DOFs), the patch operators (B: points x free DOFs, w: weights,
        m^2), the CoM functionals, the free-DOF indices into NGSolve's numbering, each free
        DOF's displacement component (0, 1, 2 = x, y, z) and mesh vertex (-1: a higher-order
        DOF) and the vertex coordinates (what a reduced basis is built from)."""
        # VectorH1 numbering: three component blocks of ndof/3, each starting with the mesh's
        # vertices in mesh.vertices order (hierarchical basis: the vertex DOFs are nodal values)
        nb, nv = self.fes.ndof // 3, self.mesh.nv
        comp, local = self.free_dofs // nb, self.free_dofs % nb
        xyz = np.array([v.point for v in self.mesh.vertices])
        return {"K": self.K, "M": self.M, "com": self.com, "free_dofs": self.free_dofs,
                "component": comp, "vertex": np.where(local < nv, local, -1), "vertex_xyz_m": xyz,
                "patch_B": {p: self.patch_ops[p][0] for p in PLANES},
                "patch_w": {p: self.patch_ops[p][1] for p in PLANES}, "ndof": self.fes.ndof}
