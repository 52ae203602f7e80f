"""The reduced solid as an exudyn flexible body on the spinning base (docs/solid-model.md,
"The spinning frame", "Damping", "Electrode loads").

* ``ObjectFFRFreducedOrder`` (floating frame of reference, modal coordinates; Zwoelfer &
  Gerstmayr, Acta Mech. 2020) with the reduced K, M of fem.solid.reduced and its mass
  invariants (eq. (S1)); exudyn computes the frame's inertia terms (centrifugal, gyroscopic,
  Euler) itself (``computeFFRFterms``).
* The frame is the base: a ``NodeRigidBodyRxyz`` held at the origin, psi1 = psi2 = 0 and
  psi0 = Omega t at position level (coordinate constraints; the clamp face is fixed in the
  frame because every basis vector vanishes on it).
* Damping: modal, in the reduced coordinates, D = M V diag(w_k / Q) V^T M with V the
  M-normalised eigenvectors of the reduced (K, M) (eq. (S2)): every reduced mode, the first
  sense and drive modes included, has exactly the device's Q at Omega = 0 without load.
* Electrostatics (eq. (S3)): the pressure eps0 V^2 / (2 (g - u_n)^2) at every quadrature
  point of each electrode patch, u_n = Phi zeta the local normal displacement (tilt
  included), summed into generalized forces Phi^T (w p) on the modal coordinates; DC on the
  sense patch, DC + v_ac cos(Omega_e t) on the drive patch; an ``ObjectGenericODE2`` on the
  modal node with the force and its analytic Jacobian.

Internal units: fem.units (um, us, ng); public values SI.
"""

from __future__ import annotations

import math

import numpy as np
import exudyn as exu
from exudyn.itemInterface import (MarkerNodeCoordinate, NodeGenericODE2, NodePointGround, NodeRigidBodyRxyz,
                                  ObjectConnectorCoordinate, ObjectFFRFreducedOrder, ObjectGenericODE2)

from gyroval.fem import units as U

from .reduced import ReducedBasis

#: smallest local gap in the force law (fraction of g), as the beam model's MIN_GAP_FRACTION
MIN_GAP_FRACTION = 1e-3

#: model-unit scale of each invariant (mass x length^k)
_INV_SCALE = {"mass": 1, "Mtt": 1, "centerOfMass": "L", "inertia": "LL", "mPsiTildePsi": 1,
              "mPsiTildePsiTilde": 1, "mPhitTPsi": 1, "mPhitTPsiTilde": 1, "mXRefTildePsi": "L",
              "mXRefTildePsiTilde": "L"}


def modal_damping(stiffness: np.ndarray, mass: np.ndarray, quality_factor: float) -> np.ndarray:
    """D = M V diag(w_k / Q) V^T M (eq. (S2)): each eigenmode of (K, M) gets damping ratio
    1 / (2 Q); shapes (n, n), any consistent units."""
    import scipy.linalg as sl

    w2, v = sl.eigh(stiffness, mass)
    mv = mass @ v
    return (mv * (np.sqrt(np.maximum(w2, 0.0)) / quality_factor)) @ mv.T


class ElectrostaticLoad:
    """Generalized electrostatic forces on the modal coordinates (eq. (S3)), model units.

    ``phi`` (n_qp, n): normal displacement per unit coordinate at all patch quadrature points
    (the electrodes' patches stacked), ``weights`` (n_qp,), ``electrode`` (n_qp,): 0 sense,
    1 drive. ``force(zeta, t)`` (n,), ``stiffness(zeta, t)`` = d force / d zeta (n, n).

    ``force`` runs at every Newton residual of a period (~1800 per period): seven numpy calls,
    on the points grouped by electrode, F = W_s (V_s^2 / gap_s^2) + V_d(t)^2 W_d (1 / gap_d^2)
    with W_e = phi_e^T diag(eps0 w / 2) (the sense voltage folded into W_s), into one buffer."""

    def __init__(self, phi: np.ndarray, weights: np.ndarray, electrode: np.ndarray, gap: float, eps0: float,
                 v_dc_sense_v: float, v_dc_drive_v: float, v_ac_v: float, omega_e: float):
        self.phi = np.ascontiguousarray(phi, dtype=float)
        self.phi_t = np.ascontiguousarray(self.phi.T)
        half_eps_w = 0.5 * eps0 * np.asarray(weights, float)
        drive = np.asarray(electrode) == 1
        self.drive = drive
        self.c_sense, self.c_drive = np.where(drive, 0.0, half_eps_w), np.where(drive, half_eps_w, 0.0)
        self.gap, self.gmin = float(gap), MIN_GAP_FRACTION * float(gap)
        self.v_dc_sense_v, self.v_dc_drive_v = float(v_dc_sense_v), float(v_dc_drive_v)
        self.v_ac_v, self.omega_e = float(v_ac_v), float(omega_e)
        self.points = None   # quadrature points (n_qp, 3), set by electrostatic_load
        # the points grouped by electrode (sense first) for force and stiffness
        group = np.argsort(drive, kind="stable")
        self._ns = int(np.count_nonzero(~drive))
        self._phi_g = np.ascontiguousarray(self.phi[group])
        w_g = (self._phi_g * half_eps_w[group][:, None]).T
        w_g[:, :self._ns] *= self.v_dc_sense_v * self.v_dc_sense_v
        self._w_g = np.ascontiguousarray(w_g)            # (n, n_qp): W_s V_s^2 | W_d
        self._buf = np.empty(len(group))

    def coefficients(self, t: float) -> np.ndarray:
        """eps0 w V(t)^2 / 2 per quadrature point (n_qp,): the force at unit gap."""
        vd = self.v_dc_drive_v + self.v_ac_v * math.cos(self.omega_e * t)
        return self.c_sense * (self.v_dc_sense_v * self.v_dc_sense_v) + self.c_drive * (vd * vd)

    def local_gaps(self, zeta) -> np.ndarray:
        """g - u_n at each quadrature point, floored at MIN_GAP_FRACTION g (n_qp,)."""
        gap = self.gap - self.phi @ zeta
        return gap if gap.min() > self.gmin else np.maximum(gap, self.gmin)

    def point_forces(self, zeta, t: float) -> np.ndarray:
        """Force at each quadrature point along its patch normal (n_qp,)."""
        gap = self.local_gaps(zeta)
        return self.coefficients(t) / (gap * gap)

    def _drive_v2(self, t: float) -> float:
        vd = self.v_dc_drive_v + self.v_ac_v * math.cos(self.omega_e * t)
        return vd * vd

    def force(self, zeta, t: float) -> np.ndarray:
        r = np.dot(self._phi_g, np.asarray(zeta, dtype=float), out=self._buf)   # u_n
        np.subtract(self.gap, r, out=r)
        np.maximum(r, self.gmin, out=r)                  # the floored local gap
        np.multiply(r, r, out=r)
        np.reciprocal(r, out=r)
        r[self._ns:] *= self._drive_v2(t)
        return self._w_g @ r

    def stiffness(self, zeta, t: float) -> np.ndarray:
        gap = self.gap - self._phi_g @ np.asarray(zeta, dtype=float)
        d = 2.0 * (gap > self.gmin) / np.maximum(gap, self.gmin) ** 3
        d[self._ns:] *= self._drive_v2(t)
        return (self._w_g * d) @ self._phi_g

    def max_normal_displacement(self, zeta) -> float:
        """Largest u_n over the patch points / g (the dynamic pull-in measure)."""
        return float(np.max(self.phi @ np.asarray(zeta, float)) / self.gap)


def electrostatic_load(basis: ReducedBasis, electrodes: dict[str, str], gap_m: float, permittivity_f_m: float,
                       v_dc_sense_v: float, v_dc_drive_v: float, v_ac_v: float, drive_freq_hz: float,
                       scale: float = 1.0) -> ElectrostaticLoad:
    """The load of ``electrodes`` ({'sense': region, 'drive': region}); ``scale``: coordinates
    and lengths in units of ``scale`` m (1: SI; 1e-6: model units, time then in us)."""
    rows, w, sel = [], [], []
    for k, role in enumerate(("sense", "drive")):
        name = electrodes[role]
        rows.append(basis.patch_shapes[name])
        w.append(basis.patches[name].weights_m2 / scale**2)
        sel.append(np.full(len(w[-1]), k))
    eps0 = permittivity_f_m / (U.FORCE_N if scale != 1.0 else 1.0)
    omega_e = 2 * math.pi * drive_freq_hz * (U.TIME_S if scale != 1.0 else 1.0)
    load = ElectrostaticLoad(np.vstack(rows), np.concatenate(w), np.concatenate(sel), gap_m / scale, eps0,
                             v_dc_sense_v, v_dc_drive_v, v_ac_v, omega_e)
    load.points = np.vstack([basis.patches[electrodes[r]].points_m for r in ("sense", "drive")]) / scale
    return load


class SolidBody:
    """A self-contained exudyn system of the reduced solid on the spinning base.

    ``electrodes``: the patch region of each electrode ({'sense': ..., 'drive': ...}); the
    operating values (SI): ``omega_rad_s``, the two biases, ``v_ac_v``, ``drive_freq_hz``."""

    def __init__(self, basis: ReducedBasis, electrodes: dict[str, str], gap_m: float, permittivity_f_m: float,
                 quality_factor: float, omega_rad_s: float, v_dc_sense_v: float, v_dc_drive_v: float,
                 v_ac_v: float = 0.0, drive_freq_hz: float = 0.0, damping: bool = True, electrostatics: bool = True):
        self.basis, self.electrodes = basis, dict(electrodes)
        self.omega_rad_s, self.quality_factor = float(omega_rad_s), float(quality_factor)
        self.n = basis.size
        L, ms = U.LENGTH_M, U.MASS_KG
        self.mass_model = basis.mass / ms
        self.stiffness_model = basis.stiffness / U.STIFFNESS_N_M
        self.damping_model = (modal_damping(self.stiffness_model, self.mass_model, quality_factor) if damping
                              else np.zeros((self.n, self.n)))
        self.load = (electrostatic_load(basis, electrodes, gap_m, permittivity_f_m, v_dc_sense_v, v_dc_drive_v,
                                        v_ac_v, drive_freq_hz, scale=L) if electrostatics else None)
        self.gap = gap_m / L
        self.point_names = tuple(basis.points)
        self.point_shapes = np.stack([basis.points[k] for k in self.point_names])   # (k, 3, n), m per m
        self._build()

    def _invariants(self) -> dict:
        out = {}
        for k, v in self.basis.invariants.items():
            s = _INV_SCALE[k]
            f = U.MASS_KG * (U.LENGTH_M**len(s) if isinstance(s, str) else 1.0)
            out[k] = np.asarray(v) / f
        return out

    def _build(self) -> None:
        self.sc = exu.SystemContainer()
        mbs = self.mbs = self.sc.AddSystem()
        om = U.to_model(self.omega_rad_s, "rate")
        self.omega_model = om
        self.rigid_node = mbs.AddNode(NodeRigidBodyRxyz(referenceCoordinates=[0.0] * 6,
                                                        initialVelocities=[0, 0, 0, om, 0, 0]))
        self.modal_node = mbs.AddNode(NodeGenericODE2(numberOfODE2Coordinates=self.n,
                                                      referenceCoordinates=[0.0] * self.n,
                                                      initialCoordinates=[0.0] * self.n,
                                                      initialCoordinates_t=[0.0] * self.n))
        inv = self._invariants()
        mc = lambda a: self._container(a)  # noqa: E731
        pts = np.array([[0.0, 0.0, 0.0]] * len(self.point_names)) if self.point_names else np.zeros((0, 3))
        for i, k in enumerate(self.point_names):
            pts[i] = np.asarray(self.basis.info.get("point_positions_m", {}).get(k, (0, 0, 0))) / U.LENGTH_M
        basis_rows = self.point_shapes.reshape(-1, self.n) if self.point_names else np.zeros((0, self.n))
        self.body = mbs.AddObject(ObjectFFRFreducedOrder(
            nodeNumbers=[self.rigid_node, self.modal_node], massMatrixReduced=mc(self.mass_model),
            stiffnessMatrixReduced=mc(self.stiffness_model), dampingMatrixReduced=mc(self.damping_model),
            modeBasis=basis_rows, referencePositions=pts.flatten(), mass=float(inv["mass"]),
            inertia=inv["inertia"], centerOfMass=list(inv["centerOfMass"]), mPsiTildePsi=inv["mPsiTildePsi"],
            mPsiTildePsiTilde=inv["mPsiTildePsiTilde"], mPhitTPsi=inv["mPhitTPsi"],
            mPhitTPsiTilde=inv["mPhitTPsiTilde"], mXRefTildePsi=inv["mXRefTildePsi"],
            mXRefTildePsiTilde=inv["mXRefTildePsiTilde"], computeFFRFterms=True))
        ground = mbs.AddNode(NodePointGround())
        mg = mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=ground, coordinate=0))
        for c in (0, 1, 2, 4, 5):
            m = mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=self.rigid_node, coordinate=c))
            mbs.AddObject(ObjectConnectorCoordinate(markerNumbers=[mg, m]))
        m0 = mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=self.rigid_node, coordinate=3))
        # psi0 = Omega t: velocity level psi0' = Omega (C++, no user function); every run starts
        # at psi0 = 0, and generalized-alpha integrates a constant rate exactly
        mbs.AddObject(ObjectConnectorCoordinate(markerNumbers=[mg, m0], velocityLevel=om != 0.0, offset=om))
        if self.load is not None:
            self.load_object = mbs.AddObject(ObjectGenericODE2(
                nodeNumbers=[self.modal_node], massMatrix=np.zeros((self.n, self.n)),
                forceUserFunction=self._force, jacobianUserFunction=self._jacobian))
        mbs.Assemble()
        self.modal_index = mbs.GetNodeODE2Index(self.modal_node)
        self.rigid_index = mbs.GetNodeODE2Index(self.rigid_node)

    @staticmethod
    def _container(a: np.ndarray):
        c = exu.MatrixContainer()
        c.SetWithDenseMatrix(np.asarray(a, float), useDenseMatrix=True)
        return c

    def _force(self, mbs, t, itemNumber, q, q_t):
        return self.load.force(q, t)

    def _jacobian(self, mbs, t, itemNumber, q, q_t, fODE2, fODE2_t):
        return -fODE2 * self.load.stiffness(q, t)

    # --- outputs (SI) -------------------------------------------------------------------
    def point_displacements_m(self, zeta_model: np.ndarray) -> dict[str, np.ndarray]:
        """Base-frame displacement (3,) of each named point, m, for modal coordinates (model units)."""
        z = np.asarray(zeta_model, float) * U.LENGTH_M
        return {k: self.point_shapes[i] @ z for i, k in enumerate(self.point_names)}
