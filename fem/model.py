"""exudyn model of the gyroscope: ANCF cable beam, exactly attached rigid tip body,
clamp on a base spinning about x, electrostatic forces, material damping.

Formulation (choice and numbers: docs/fem-model.md):

* beam: ``ObjectANCFCable`` (3D Euler-Bernoulli ANCF cable, cubic Hermite position
  field, nodes ``NodePointSlope1`` with coordinates r, r' = dr/dx; Gerstmayr & Shabana,
  Nonlinear Dyn. 45 (2006) 109-130). Bending stiffness E I_z (isotropic), axial
  stiffness E A. Its first frequencies converge as h^4. A rectangular beam (a != b) gets
  the drive-plane difference E (I_y - I_z), rho (I_y - I_z) and its damping along the
  base-frame z axis, turning with the base (fem.anisotropic, eq. A1).
* beam rotary inertia (Rayleigh term, ``device.rotary_inertia``): the cable has none;
  it is added as the constant mass matrix rho I int S'^T S' dx of the slope field
  (kinetic energy rho I |d r'/dt|^2 / 2 in the inertial frame, exact to first order in
  the bending slopes) through ``ObjectGenericODE2`` on all beam nodes.
* tip body: ``ObjectRigidBody`` on a ``NodeRigidBodyRxyz`` (angles psi0, psi1, psi2,
  R = Rx(psi0) Ry(psi1) Rz(psi2)) whose reference point is the beam end; CoM at
  [e, 0, 0] in the body frame; inertia about the reference point from the box about
  its CoM plus the parallel-axis term M e^2. Attached exactly, in position and
  orientation, by constraints (the cable has no rotation field, so exudyn's rigid
  markers cannot be put on it):
    - r_body = r(L): three coordinate constraints;
    - body x-axis t = R e_x parallel to r'(L): (t x r')_y = (t x r')_z = 0, an
      ``ObjectConnectorCoordinateVector`` with a constraint user function and its
      analytic Jacobian;
    - no twist relative to the base: psi0 = Omega t (rotation about the spin axis),
      a coordinate constraint (velocity level, psi0' = Omega, for a spinning base).
* clamp: r(0) = 0, r'(0) = e_x. The clamp is on the spin axis and the cable has no
  torsion, so the spinning clamp imposes exactly these fixed values.
* electrostatics: an ``ObjectConnectorCartesianSpringDamper`` between a ground point
  at the CoM's reference position and the CoM, whose force is an exudyn symbolic user
  function (evaluated in C++): CoM displacement d in the base frame (rotated by
  -Omega t), forces eps0 A V^2 / (2 (g - d)^2) along base +y (V_DC) and base +z
  (V_DC + v_ac cos(Omega_e t)), rotated back to the inertial frame.
* damping: stiffness-proportional on strain rates (bendingDamping = beta E I,
  axialDamping = beta E A; frame-invariant, zero under rigid spin). beta = 1/(Q w)
  with w the geometric mean of the exact first sense and drive frequencies, so
  each first mode has Q within +-1.3e-4 relative of ``quality_factor``. A rectangular
  beam has one beta per plane (beta_s on the cable's bending, beta_d E I_y in the drive
  plane through fem.anisotropic): each first mode has Q = ``quality_factor``.

All internal values are in fem.units (um, us, ng); public methods take and return SI.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import exudyn as exu
from exudyn.advancedUtilities import CreateSymbolicUserFunction
from exudyn.itemInterface import (
    LoadForceVector, MarkerBodyPosition, MarkerNodeCoordinate, MarkerNodeCoordinates,
    NodePointGround, NodePointSlope1, NodeRigidBodyRxyz, ObjectANCFCable,
    ObjectConnectorCartesianSpringDamper, ObjectConnectorCoordinate,
    ObjectConnectorCoordinateVector, ObjectGenericODE2, ObjectGround, ObjectRigidBody,
)

from gyroval.rom import modes as rom_modes
from gyroval.rom.device import Device, OperatingPoint

from . import units as U
from .anisotropic import DrivePlaneCorrection, is_square

esym = exu.symbolic

#: Smallest electrode gap, as a fraction of g, used in the force law: keeps the force
#: finite when a Newton iterate crosses the electrode (the solver then fails or the
#: state is flagged as pull-in; no physical state gets there).
MIN_GAP_FRACTION = 1e-3


class FemModelError(ValueError):
    """The device or the options cannot be represented by this model."""


@dataclass(frozen=True)
class FemOptions:
    """Build options (SI). The operating point (spin, both electrode biases, v_ac) is the
    model's OperatingPoint; ``rotary_inertia`` None: the device's."""

    n_elements: int = 8
    drive_freq_hz: float = 0.0            # Omega_e / (2 pi); 0 with v_ac: constant V_DC + v_ac
    electrostatics: bool = True
    damping: bool = True
    rotary_inertia: bool | None = None
    tip_force_n: tuple[float, float, float] = (0.0, 0.0, 0.0)  # at the CoM, base frame
    # cable Gauss orders 7/3 instead of 9/5: order 3 integrates the bending energy of a cubic
    # exactly in the linear range (frequencies unchanged to 1e-10 at 2..16 elements)
    reduced_integration: bool = True

    def __post_init__(self) -> None:
        if not isinstance(self.n_elements, (int, np.integer)) or self.n_elements < 1:
            raise FemModelError(f"n_elements = {self.n_elements!r}: must be an integer >= 1")
        if not math.isfinite(self.drive_freq_hz):
            raise FemModelError(f"drive_freq_hz = {self.drive_freq_hz!r}: must be finite")
        if self.drive_freq_hz < 0:
            raise FemModelError(f"drive_freq_hz = {self.drive_freq_hz!r}: must be >= 0")


# The two functions below run in Python once per Newton residual (constraint and, for the
# reaction forces C_q^T lambda, its Jacobian), so they are written out flat (no helper
# calls, no unused derivatives).
# They stay Python because exudyn 1.13 offers no C++ form (docs/fem-model.md: a symbolic
# vector argument of >= 8 entries crashes on indexing, CreateSymbolicUserFunction rejects
# the bool argument of this user function, ObjectJointSliding's rotation constraints are
# not implemented, and the connector's quadratic term is element-wise squares only).
_cos, _sin = math.cos, math.sin


def _orientation_constraint(mbs, t, itemNumber, q, q_t, velocityLevel):
    """(t x r')_y, (t x r')_z; q = [r(L), r'(L), body position, psi] (12, with reference)."""
    c0, s0, c1, s1, c2, s2 = _cos(q[9]), _sin(q[9]), _cos(q[10]), _sin(q[10]), _cos(q[11]), _sin(q[11])
    tx, ty, tz = c1 * c2, c0 * s2 + s0 * s1 * c2, s0 * s2 - c0 * s1 * c2
    return [tz * q[3] - tx * q[5], tx * q[4] - ty * q[3]]


def _orientation_jacobian(mbs, t, itemNumber, q, q_t, velocityLevel):
    """d/dq of :func:`_orientation_constraint`; shape (2, 12). dt/dpsi0 = (0, -tz, ty)."""
    c0, s0, c1, s1, c2, s2 = _cos(q[9]), _sin(q[9]), _cos(q[10]), _sin(q[10]), _cos(q[11]), _sin(q[11])
    s1c2 = s1 * c2
    tx, ty, tz = c1 * c2, c0 * s2 + s0 * s1c2, s0 * s2 - c0 * s1c2
    rx, ry, rz = q[3], q[4], q[5]
    a1x, a1y, a1z = -s1c2, s0 * c1 * c2, -c0 * c1 * c2                                 # dt/dpsi1
    a2x, a2y, a2z = -c1 * s2, c0 * c2 - s0 * s1 * s2, s0 * c2 + c0 * s1 * s2           # dt/dpsi2
    return [[0.0, 0.0, 0.0, tz, 0.0, -tx, 0.0, 0.0, 0.0, rx * ty, rx * a1z - rz * a1x, rx * a2z - rz * a2x],
            [0.0, 0.0, 0.0, -ty, tx, 0.0, 0.0, 0.0, 0.0, rx * tz, ry * a1x - rx * a1y, ry * a2x - rx * a2y]]


def hermite_slope_mass(n_elements: int, length: float, rho_i: float, dim: int = 3) -> np.ndarray:
    """rho I int_0^L S'^T S' dx for a cubic-Hermite cable, all nodes; shape (2 dim (n+1))^2.

    Node coordinates per node: position (dim), slope (dim). Exact (5-point Gauss on a
    quartic integrand).
    """
    h = length / n_elements
    xg, wg = np.polynomial.legendre.leggauss(5)
    nd = 2 * dim * (n_elements + 1)
    m = np.zeros((nd, nd))
    eye = np.eye(dim)
    for i in range(n_elements):
        blocks = [(2 * dim * i, 0), (2 * dim * i, dim), (2 * dim * (i + 1), 0), (2 * dim * (i + 1), dim)]
        for xx, ww in zip(xg, wg):
            xi = 0.5 * (xx + 1.0)
            dn = ((-6 * xi + 6 * xi**2) / h, 1 - 4 * xi + 3 * xi**2, (6 * xi - 6 * xi**2) / h, -2 * xi + 3 * xi**2)
            s = np.zeros((dim, nd))
            for k, (base, off) in enumerate(blocks):
                s[:, base + off:base + off + dim] += dn[k] * eye
            m += rho_i * 0.5 * h * ww * s.T @ s
    return m


def damping_beta_s(device: Device) -> float:
    """Stiffness-proportional damping factor beta (s): 1/(Q sqrt(w_sense w_drive))."""
    f = rom_modes.first_frequencies_hz(device, 1)
    w = 2.0 * math.pi * math.sqrt(f["sense"][0] * f["drive"][0])
    return 1.0 / (device.quality_factor * w)


def plane_betas_s(device: Device) -> tuple[float, float]:
    """(beta_sense, beta_drive) (s): 1/(Q w) with each plane's exact first frequency."""
    f = rom_modes.first_frequencies_hz(device, 1)
    return tuple(1.0 / (device.quality_factor * 2.0 * math.pi * f[k][0]) for k in ("sense", "drive"))


class FemModel:
    """A self-contained exudyn SystemContainer of the device at an operating point (built by
    :func:`build_model`)."""

    def __init__(self, device: Device, op: OperatingPoint, options: FemOptions) -> None:
        self.device, self.op = device, op
        self.options = options
        o = options
        self.omega_rad_s = op.omega_rad_s
        self.v_dc_v = self.v_dc_sense_v = op.v_dc_sense_v
        self.v_dc_drive_v, self.v_ac_v = op.v_dc_drive_v, op.v_ac_v
        self.rotary_inertia = device.rotary_inertia if o.rotary_inertia is None else bool(o.rotary_inertia)
        self.n_elements = int(o.n_elements)
        self._keep: list = []  # symbolic functions must outlive the system
        self.sc = exu.SystemContainer()
        self.mbs = self.sc.AddSystem()
        self._build()

    # --- construction -------------------------------------------------------------------
    def _build(self) -> None:
        p, mbs = self.device, self.mbs
        L = U.to_model(p.beam_length_m, "length")
        e = U.to_model(p.eccentricity_m, "length")
        M = U.to_model(p.tip_mass_kg, "mass")
        J11, J22, J33 = (U.to_model(j, "inertia") for j in p.tip_inertia_kg_m2)
        omega = U.to_model(self.omega_rad_s, "rate")
        self.length, self.ecc, self.gap = L, e, U.to_model(p.gap_m, "length")
        self.beta = U.to_model(damping_beta_s(p), "time") if self.options.damping else 0.0

        n_ground = mbs.AddNode(NodePointGround())
        m_ground = mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=n_ground, coordinate=0))
        self._add_beam(m_ground, omega)

        # tip body: reference point at the beam end, CoM at [e, 0, 0]
        self.tip_node = mbs.AddNode(NodeRigidBodyRxyz(referenceCoordinates=[L, 0, 0, 0, 0, 0],
                                                      initialVelocities=[0, 0, 0, omega, 0, 0]))
        self.tip_body = mbs.AddObject(ObjectRigidBody(
            nodeNumber=self.tip_node, mass=M, centerOfMass=[e, 0, 0],
            inertia=[J11, J22 + M * e**2, J33 + M * e**2, 0, 0, 0]))
        end = self.beam_nodes[-1]
        for c in range(3):
            m0 = mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=end, coordinate=c))
            m1 = mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=self.tip_node, coordinate=c))
            mbs.AddObject(ObjectConnectorCoordinate(markerNumbers=[m0, m1]))
        m_psi0 = mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=self.tip_node, coordinate=3))
        if omega == 0.0:
            mbs.AddObject(ObjectConnectorCoordinate(markerNumbers=[m_ground, m_psi0]))
        else:
            mbs.AddObject(ObjectConnectorCoordinate(markerNumbers=[m_ground, m_psi0], velocityLevel=True,
                                                    offset=omega))
        mq0 = mbs.AddMarker(MarkerNodeCoordinates(nodeNumber=end))
        mq1 = mbs.AddMarker(MarkerNodeCoordinates(nodeNumber=self.tip_node))
        mbs.AddObject(ObjectConnectorCoordinateVector(
            markerNumbers=[mq0, mq1], scalingMarker0=np.zeros((2, 1)),
            constraintUserFunction=_orientation_constraint, jacobianUserFunction=_orientation_jacobian))

        self.com_marker = mbs.AddMarker(MarkerBodyPosition(bodyNumber=self.tip_body, localPosition=[e, 0, 0]))
        if self.options.electrostatics:
            self._add_electrostatics(omega)
        f = np.asarray(self.options.tip_force_n, dtype=float)
        if np.any(f != 0.0):
            if omega != 0.0:
                raise FemModelError("tip_force_n needs omega_rad_s = 0 (it is a fixed inertial force)")
            mbs.AddLoad(LoadForceVector(markerNumber=self.com_marker, loadVector=list(U.to_model(f, "force"))))
        mbs.Assemble()

    def _add_beam(self, m_ground: int, omega: float) -> None:
        """Cable elements, clamp, rotary inertia, and for a != b the drive-plane correction."""
        p, mbs, n = self.device, self.mbs, self.n_elements
        L, h = self.length, self.length / n
        a, b = U.to_model(p.beam_width_m, "length"), U.to_model(p.beam_thickness_m, "length")
        E = U.to_model(p.youngs_modulus_pa, "pressure")
        rho = U.to_model(p.density_kg_m3, "density")
        A, I, Iy = a * b, b * a**3 / 12.0, a * b**3 / 12.0      # I = I_z: sense-plane bending
        square = is_square(p.beam_width_m, p.beam_thickness_m)
        beta_s, beta_d = ((self.beta, self.beta) if square or not self.options.damping else
                          tuple(U.to_model(x, "time") for x in plane_betas_s(p)))
        self.beam_nodes = [mbs.AddNode(NodePointSlope1(referenceCoordinates=[i * h, 0, 0, 1, 0, 0]))
                           for i in range(n + 1)]
        self.beam_elements = [
            mbs.AddObject(ObjectANCFCable(
                nodeNumbers=[self.beam_nodes[i], self.beam_nodes[i + 1]], length=h, massPerLength=rho * A,
                bendingStiffness=E * I, axialStiffness=E * A,
                bendingDamping=beta_s * E * I, axialDamping=self.beta * E * A,
                useReducedOrderIntegration=self.options.reduced_integration,
                visualization={"show": False, "radius": 0.0, "color": [-1.0] * 4}))
            for i in range(n)]
        for c in range(6):  # clamp on the spin axis: r(0) = 0, r'(0) = e_x
            mc = mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=self.beam_nodes[0], coordinate=c))
            mbs.AddObject(ObjectConnectorCoordinate(markerNumbers=[m_ground, mc]))
        if self.rotary_inertia:
            # one 12x12 mass-only object per element: exudyn differentiates an ObjectGenericODE2
            # without jacobianUserFunction numerically over all its coordinates, and a single
            # object over all nodes (with zero K, D) makes each Jacobian ~2x as expensive and
            # the per-residual mass-matrix assembly ~20 % of a step (docs/fem-model.md)
            me = hermite_slope_mass(1, h, rho * I)
            for i in range(n):
                mbs.AddObject(ObjectGenericODE2(nodeNumbers=self.beam_nodes[i:i + 2], massMatrix=me))
        self.drive_correction = None
        if not square:  # drive plane: E I_y, rho I_y, beta_d E I_y (fem.anisotropic, eq. A1)
            self.drive_correction = DrivePlaneCorrection(
                n, L, E * (Iy - I), rho * (Iy - I) if self.rotary_inertia else 0.0,
                beta_d * E * Iy - beta_s * E * I, omega)
            self.drive_correction.add_to(mbs, self.beam_nodes)

    def _add_electrostatics(self, omega: float) -> None:
        p, mbs = self.device, self.mbs
        ground = mbs.AddObject(ObjectGround(referencePosition=[self.length + self.ecc, 0, 0]))
        m0 = mbs.AddMarker(MarkerBodyPosition(bodyNumber=ground, localPosition=[0, 0, 0]))
        area = U.to_model(p.electrode_area_m2, "area")
        eps = U.to_model(p.permittivity_f_m, "permittivity")
        # named symbolic variables: changed by set_voltages() without rebuilding
        self._sym = {
            "k": esym.Real("kElectro", 0.5 * eps * area), "g": esym.Real("gap", self.gap),
            "gmin": esym.Real("gapMin", MIN_GAP_FRACTION * self.gap), "om": esym.Real("omega", omega),
            "vdcs": esym.Real("vdcSense", self.v_dc_sense_v), "vdcd": esym.Real("vdcDrive", self.v_dc_drive_v),
            "vac": esym.Real("vac", self.v_ac_v),
            "we": esym.Real("omegaE", U.to_model(2 * math.pi * self.options.drive_freq_hz, "rate")),
        }
        s = self._sym

        def electrostatic_force(mbs, t, itemNumber, displacement, velocity, stiffness, damping, offset):
            c, sn = esym.cos(s["om"] * t), esym.sin(s["om"] * t)
            dy = c * displacement[1] + sn * displacement[2]     # base-frame CoM deflection
            dz = -sn * displacement[1] + c * displacement[2]
            gy, gz = esym.max(s["g"] - dy, s["gmin"]), esym.max(s["g"] - dz, s["gmin"])
            # sense electrode (y): its own bias; drive electrode (z): its bias + v_ac cos
            vd = s["vdcd"] + s["vac"] * esym.cos(s["we"] * t)
            fy = s["k"] * s["vdcs"] * s["vdcs"] / (gy * gy)
            fz = s["k"] * vd * vd / (gz * gz)
            # connector force acts as -f on marker 1 (the CoM)
            return [0.0 * dy, -(c * fy - sn * fz), -(sn * fy + c * fz)]

        uf = CreateSymbolicUserFunction(mbs, electrostatic_force, "springForceUserFunction",
                                        itemTypeName="ObjectConnectorCartesianSpringDamper")
        self._keep += [uf, electrostatic_force]
        self.electro_connector = mbs.AddObject(ObjectConnectorCartesianSpringDamper(
            markerNumbers=[m0, self.com_marker], springForceUserFunction=uf))

    # --- parameters that change without rebuilding ----------------------------------
    def set_voltages(self, v_dc_sense_v: float, v_dc_drive_v: float) -> None:
        """Change the two electrode biases (V) of the electrostatic forces in place."""
        if not self.options.electrostatics:
            raise FemModelError("model built without electrostatics")
        self.v_dc_v = self.v_dc_sense_v = float(v_dc_sense_v)
        self.v_dc_drive_v = float(v_dc_drive_v)
        self._sym["vdcs"].SetValue(self.v_dc_sense_v)
        self._sym["vdcd"].SetValue(self.v_dc_drive_v)

    # --- outputs (SI) ------------------------------------------------------------------
    def base_angle(self, time_model: float | None = None) -> float:
        """Base rotation angle Omega t (rad) at model time (default: current)."""
        t = self.mbs.systemData.GetTime() if time_model is None else time_model
        return U.to_model(self.omega_rad_s, "rate") * t

    def to_base(self, vec_global: np.ndarray, time_model: float | None = None) -> np.ndarray:
        """Rotate a global vector (3,) into the base frame at model time."""
        th = self.base_angle(time_model)
        c, s = math.cos(th), math.sin(th)
        x, y, z = vec_global
        return np.array([x, c * y + s * z, -s * y + c * z])

    def beam_end_displacement_m(self) -> np.ndarray:
        """Beam-end displacement (3,) in the base frame, m (current state)."""
        u = self.mbs.GetNodeOutput(self.beam_nodes[-1], exu.OutputVariableType.Displacement)
        return U.to_si(self.to_base(np.asarray(u)), "length")

    def com_displacement_m(self) -> np.ndarray:
        """Tip-body CoM displacement (3,) in the base frame, m (current state)."""
        u = self.mbs.GetObjectOutputBody(self.tip_body, exu.OutputVariableType.Displacement,
                                         localPosition=[self.ecc, 0, 0])
        return U.to_si(self.to_base(np.asarray(u)), "length")

    def pq(self) -> tuple[float, float]:
        """ROM coordinates p = v(L)/g, q = w(L)/g (current state)."""
        d = self.beam_end_displacement_m()
        return float(d[1] / self.device.gap_m), float(d[2] / self.device.gap_m)


def build_model(device: Device, op: OperatingPoint, options: FemOptions | None = None, **kwargs) -> FemModel:
    """Build a self-contained exudyn model of ``device`` at ``op`` (spin, both electrode
    biases, v_ac); ``kwargs`` are FemOptions fields."""
    if options is None:
        options = FemOptions(**kwargs)
    elif kwargs:
        raise TypeError("give either options or keyword fields, not both")
    return FemModel(device, op, options)
