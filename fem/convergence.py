"""Beam-element convergence study: first frequencies (both planes) and static CoM
deflection under a CoM force, against the exact Euler-Bernoulli values of ``rom.modes``.

Formulations, each cantilever + the eccentric rigid tip body, Omega = 0, no electrostatics:

* ``cable``      - the production model (fem.model): 3D ANCF cable, tip body attached
                   by exact constraints, beam rotary inertia as a slope mass matrix;
* ``cable2d``    - ObjectANCFCable2D in the sense plane with a planar rigid tip body
                   (ObjectRigidBody2D, joined by ObjectJointGeneric to the end node);
* ``ancf_beam``  - ObjectANCFBeam (3D, shear deformable, NodePointSlope23; Nachbagauer,
                   Gruber & Gerstmayr, J. Comput. Nonlinear Dyn. 8 (2013) 021004), tip
                   body by ObjectJointGeneric on node rigid markers;
* ``ge_beam``    - ObjectBeamGeometricallyExact (3D, shear deformable, SE(3)), same tip.

The shear-deformable elements converge to a Timoshenko beam; the Poisson ratio they
need is not a device parameter and is fixed at POISSON_RATIO, shear factor k for a
rectangle (Cowper 1966). Static deflections come from the linearised system in the
constraint null space (no Newton tolerance, no geometric nonlinearity in the error).
The observed rate is the least-squares slope of log|error| on log h (the approach of
scikit-fem's convergence tests), over meshes whose error is above ERROR_FLOOR.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sl
import exudyn as exu
from exudyn.itemInterface import (
    MarkerBodyRigid, MarkerNodeCoordinate, MarkerNodeRigid, NodePoint2DSlope1, NodePointGround,
    NodePointSlope23, NodeRigidBody2D, NodeRigidBodyRotVecLG, NodeRigidBodyRxyz, ObjectANCFBeam,
    ObjectANCFCable2D, ObjectBeamGeometricallyExact, ObjectConnectorCoordinate, ObjectGenericODE2,
    ObjectJointGeneric, ObjectRigidBody, ObjectRigidBody2D,
)

from gyroval.rom import modes as rom_modes
from gyroval.rom.device import Device, OperatingPoint

from . import units as U
from .interrupt import Interruptible
from .model import FemOptions, build_model, hermite_slope_mass

FORMULATIONS = ("cable", "cable2d", "ancf_beam", "ge_beam")
DEFAULT_ELEMENTS = (2, 4, 8, 16, 32, 64)
#: Poisson ratio for the shear-deformable elements only (not a device parameter).
POISSON_RATIO = 0.22
#: Relative errors below this are round-off and are left out of the rate fit: the
#: eigen solve of the cable scatters by ~2e-8 from 32 elements on (axial eigenvalues
#: are ~1e7 times the bending ones), and its static deflection is nodally exact.
ERROR_FLOOR = 5e-8


@dataclass(frozen=True)
class ConvergenceRow:
    formulation: str
    n_elements: int
    h_m: float
    sense_hz: float
    drive_hz: float          # nan for cable2d (one plane)
    sense_rel_error: float
    drive_rel_error: float
    static_y_rel_error: float   # CoM deflection under a CoM force along y
    static_z_rel_error: float
    wall_s: float


def exact_reference(device: Device) -> dict[str, float]:
    """Exact first frequencies (Hz) and static CoM flexibilities (m/N) of both planes."""
    f = rom_modes.first_frequencies_hz(device, 1)
    E, L = device.youngs_modulus_pa, device.beam_length_m
    flex_y = rom_modes.static_flexibility(rom_modes.sense_plane(device)) * L**3 / (E * device.second_moment_z_m4)
    flex_z = rom_modes.static_flexibility(rom_modes.drive_plane(device)) * L**3 / (E * device.second_moment_y_m4)
    return {"sense_hz": float(f["sense"][0]), "drive_hz": float(f["drive"][0]),
            "flex_y_m_n": float(flex_y), "flex_z_m_n": float(flex_z)}


# --- generic linear analysis ------------------------------------------------------------
def _linear(mbs) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    ss = exu.SimulationSettings()
    with Interruptible():
        mm, kk, _, _, nn = mbs.ComputeLinearizedSystem(ss, projectIntoConstraintNullspace=True,
                                                       returnConstraintJacobian=True, returnConstraintNullspace=True)
    return mm, 0.5 * (kk + kk.T), nn


def _frequencies_hz(mm: np.ndarray, kk: np.ndarray, n: int = 4) -> np.ndarray:
    """Finite positive eigenfrequencies; general solver since M may be singular (ANCF beam)."""
    w2 = sl.eig(kk, mm, right=False)
    w2 = w2[np.isfinite(w2)]
    w2 = np.sort(w2.real[(np.abs(w2.imag) <= 1e-8 * np.abs(w2)) & (w2.real > 1e-12 * np.abs(w2).max())])
    return np.sqrt(w2[:n]) / (2 * math.pi) * U.RATE_1_S


def _static_flex(mbs, kk: np.ndarray, nn: np.ndarray, dof: int, axis: int) -> float:
    """CoM (or beam-end node) deflection per unit force along ``axis`` applied at ODE2 ``dof``."""
    f = np.zeros(nn.shape[1])
    f[dof + axis] = 1.0
    u = nn.T @ np.linalg.solve(kk, nn @ f)
    return float(u[dof + axis])


# --- models for the other formulations ----------------------------------------------------
class _Dev:
    """Device data in model units."""

    def __init__(self, p: Device):
        self.L = U.to_model(p.beam_length_m, "length")
        a = U.to_model(p.beam_width_m, "length")
        b = U.to_model(p.beam_thickness_m, "length")
        self.E = U.to_model(p.youngs_modulus_pa, "pressure")
        self.rho = U.to_model(p.density_kg_m3, "density")
        self.A = a * b
        self.Iy, self.Iz = a * b**3 / 12.0, b * a**3 / 12.0
        self.Jt = _torsion_constant(a, b)
        self.e = U.to_model(p.eccentricity_m, "length")
        self.M = U.to_model(p.tip_mass_kg, "mass")
        self.J = [U.to_model(j, "inertia") for j in p.tip_inertia_kg_m2]
        self.rot = p.rotary_inertia


def _torsion_constant(a: float, b: float) -> float:
    """Saint-Venant torsion constant of an a x b rectangle (series, Timoshenko & Goodier)."""
    lo, hi = min(a, b), max(a, b)
    s = sum(math.tanh(k * math.pi * hi / (2 * lo)) / k**5 for k in range(1, 40, 2))
    return hi * lo**3 / 3.0 * (1.0 - 192.0 * lo / (math.pi**5 * hi) * s)


def _section(d: _Dev) -> exu.BeamSection:
    nu = POISSON_RATIO
    G = d.E / (2 * (1 + nu))
    ks = 10 * (1 + nu) / (12 + 11 * nu)
    s = exu.BeamSection()
    s.stiffnessMatrix = np.diag([d.E * d.A, ks * G * d.A, ks * G * d.A, G * d.Jt, d.E * d.Iy, d.E * d.Iz])
    r = 1.0 if d.rot else 1e-12  # rotary inertia off: a negligible value keeps the section regular
    s.inertia = np.diag([d.rho * (d.Iy + d.Iz), r * d.rho * d.Iy, r * d.rho * d.Iz])
    s.massPerLength = d.rho * d.A
    return s


def _tip_body_3d(mbs, d: _Dev):
    n_r = mbs.AddNode(NodeRigidBodyRxyz(referenceCoordinates=[d.L, 0, 0, 0, 0, 0]))
    mbs.AddObject(ObjectRigidBody(nodeNumber=n_r, mass=d.M, centerOfMass=[d.e, 0, 0],
                                  inertia=[d.J[0], d.J[1] + d.M * d.e**2, d.J[2] + d.M * d.e**2, 0, 0, 0]))
    return n_r


def _shear_beam(d: _Dev, n: int, kind: str):
    sc = exu.SystemContainer()
    mbs = sc.AddSystem()
    ng = mbs.AddNode(NodePointGround())
    mg = mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=ng, coordinate=0))
    h, sec = d.L / n, _section(d)
    if kind == "ancf_beam":
        nodes = [mbs.AddNode(NodePointSlope23(referenceCoordinates=[i * h, 0, 0, 0, 1, 0, 0, 0, 1]))
                 for i in range(n + 1)]
        for i in range(n):
            mbs.AddObject(ObjectANCFBeam(nodeNumbers=[nodes[i], nodes[i + 1]], length=h, sectionData=sec))
        nc = 9
    else:
        nodes = [mbs.AddNode(NodeRigidBodyRotVecLG(referenceCoordinates=[i * h, 0, 0, 0, 0, 0]))
                 for i in range(n + 1)]
        for i in range(n):
            mbs.AddObject(ObjectBeamGeometricallyExact(nodeNumbers=[nodes[i], nodes[i + 1]], length=h,
                                                       sectionData=sec))
        nc = 6
    for c in range(nc):
        mc = mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=nodes[0], coordinate=c))
        mbs.AddObject(ObjectConnectorCoordinate(markerNumbers=[mg, mc]))
    n_r = _tip_body_3d(mbs, d)
    m0 = mbs.AddMarker(MarkerNodeRigid(nodeNumber=nodes[-1]))
    m1 = mbs.AddMarker(MarkerNodeRigid(nodeNumber=n_r))
    mbs.AddObject(ObjectJointGeneric(markerNumbers=[m0, m1], constrainedAxes=[1] * 6))
    mbs.Assemble()
    return sc, mbs, n_r


def _cable2d(d: _Dev, n: int):
    sc = exu.SystemContainer()
    mbs = sc.AddSystem()
    ng = mbs.AddNode(NodePointGround())
    mg = mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=ng, coordinate=0))
    h = d.L / n
    nodes = [mbs.AddNode(NodePoint2DSlope1(referenceCoordinates=[i * h, 0, 1, 0])) for i in range(n + 1)]
    for i in range(n):
        mbs.AddObject(ObjectANCFCable2D(nodeNumbers=[nodes[i], nodes[i + 1]], length=h,
                                        massPerLength=d.rho * d.A, bendingStiffness=d.E * d.Iz,
                                        axialStiffness=d.E * d.A))
    for c in range(4):
        mc = mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=nodes[0], coordinate=c))
        mbs.AddObject(ObjectConnectorCoordinate(markerNumbers=[mg, mc]))
    if d.rot:
        mr = hermite_slope_mass(n, d.L, d.rho * d.Iz, dim=2)
        mbs.AddObject(ObjectGenericODE2(nodeNumbers=nodes, massMatrix=mr, stiffnessMatrix=0 * mr,
                                        dampingMatrix=0 * mr))
    n_r = mbs.AddNode(NodeRigidBody2D(referenceCoordinates=[d.L + d.e, 0, 0]))  # node at the CoM
    o_r = mbs.AddObject(ObjectRigidBody2D(nodeNumber=n_r, mass=d.M, inertia=d.J[2]))
    m0 = mbs.AddMarker(MarkerNodeRigid(nodeNumber=nodes[-1]))
    m1 = mbs.AddMarker(MarkerBodyRigid(bodyNumber=o_r, localPosition=[-d.e, 0, 0]))
    mbs.AddObject(ObjectJointGeneric(markerNumbers=[m0, m1], constrainedAxes=[1, 1, 0, 0, 0, 1]))
    mbs.Assemble()
    return sc, mbs, n_r


# --- the study ------------------------------------------------------------------------------
def evaluate(device: Device, formulation: str, n_elements: int,
             reference: dict[str, float] | None = None) -> ConvergenceRow:
    """One mesh of one formulation."""
    ref = exact_reference(device) if reference is None else reference
    d = _Dev(device)
    t0 = time.perf_counter()
    if formulation == "cable":
        model = build_model(device, OperatingPoint(0.0, v_ac_v=0.0, omega_rad_s=0.0),
                            FemOptions(n_elements=n_elements, electrostatics=False, damping=False))
        mbs, n_r, com = model.mbs, model.tip_node, True
        keep = model
    elif formulation in ("ancf_beam", "ge_beam"):
        keep, mbs, n_r = _shear_beam(d, n_elements, formulation)
        com = True
    elif formulation == "cable2d":
        keep, mbs, n_r = _cable2d(d, n_elements)
        com = False  # node already at the CoM
    else:
        raise ValueError(f"formulation = {formulation!r}: must be one of {', '.join(FORMULATIONS)}")
    mm, kk, nn = _linear(mbs)
    f = _frequencies_hz(mm, kk)
    dof = mbs.GetNodeODE2Index(n_r)
    if com:
        # a CoM force F on a body whose reference point is the beam end = F at the reference
        # point plus the moment e x F; deflection of the CoM = u_ref + e * rotation
        flex = []
        for axis in (1, 2):
            fvec = np.zeros(nn.shape[1])
            fvec[dof + axis] = 1.0
            rot_idx, sign = (5, 1.0) if axis == 1 else (4, -1.0)  # Rz turns x into +y, Ry into -z
            fvec[dof + rot_idx] = sign * d.e
            u = nn.T @ np.linalg.solve(kk, nn @ fvec)
            flex.append(float(u[dof + axis] + sign * d.e * u[dof + rot_idx]))
    else:
        flex = [_static_flex(mbs, kk, nn, dof, 1), math.nan]
    flex_si = [x * U.LENGTH_M / U.FORCE_N for x in flex]  # um/uN -> m/N
    wall = time.perf_counter() - t0
    del keep
    if formulation == "cable2d":
        sense, drive = float(f[0]), math.nan
    else:
        sense, drive = _pick_planes(f[:2], ref)
    return ConvergenceRow(
        formulation, n_elements, device.beam_length_m / n_elements, sense, drive,
        sense / ref["sense_hz"] - 1.0, drive / ref["drive_hz"] - 1.0,
        flex_si[0] / ref["flex_y_m_n"] - 1.0, flex_si[1] / ref["flex_z_m_n"] - 1.0, wall)


def _pick_planes(f2: np.ndarray, ref: dict[str, float]) -> tuple[float, float]:
    """The lower of the first two is the sense mode when the exact sense is the lower."""
    lo, hi = float(min(f2)), float(max(f2))
    return (lo, hi) if ref["sense_hz"] <= ref["drive_hz"] else (hi, lo)


def run_study(device: Device, elements=DEFAULT_ELEMENTS, formulations=FORMULATIONS) -> list[ConvergenceRow]:
    ref = exact_reference(device)
    return [evaluate(device, form, n, ref) for form in formulations for n in elements]


def observed_rate(h: np.ndarray, err: np.ndarray, floor: float = ERROR_FLOOR) -> float:
    """Least-squares slope of log|err| on log h, over entries with floor < |err|; nan if < 2."""
    h, err = np.asarray(h, float), np.abs(np.asarray(err, float))
    ok = np.isfinite(err) & (err > floor)
    if ok.sum() < 2:
        return math.nan
    return float(np.polyfit(np.log(h[ok]), np.log(err[ok]), 1)[0])


def limit_fit(h: np.ndarray, err: np.ndarray) -> tuple[float, float]:
    """Fit err(h) = s + C h^r (least squares, relative to |err|); returns (s, r).

    s is the mesh-converged offset from Euler-Bernoulli (shear for the Timoshenko-type
    elements, ~0 for the cable), r the rate towards it. Needs >= 4 meshes.
    """
    from scipy.optimize import least_squares
    h, err = np.asarray(h, float), np.asarray(err, float)
    ok = np.isfinite(err)
    h, err = h[ok], err[ok]
    if len(h) < 4:
        return math.nan, math.nan
    x = h / h.max()
    scale = np.abs(err).max()
    res = least_squares(lambda z: (z[0] + z[1] * x ** z[2] - err / scale), x0=[0.0, err[np.argmax(h)] / scale, 2.0])
    return float(res.x[0] * scale), float(res.x[2])


def rates(rows: list[ConvergenceRow]) -> dict[str, dict[str, float]]:
    """Per formulation: observed rate (log-log slope) of each error, and for the first
    frequency the fitted limit offset and rate of err = s + C h^r."""
    out: dict[str, dict[str, float]] = {}
    for form in sorted({r.formulation for r in rows}):
        rs = [r for r in rows if r.formulation == form]
        h = np.array([r.h_m for r in rs])
        out[form] = {q: observed_rate(h, [getattr(r, q) for r in rs])
                     for q in ("sense_rel_error", "drive_rel_error", "static_y_rel_error", "static_z_rel_error")}
        s, r = limit_fit(h, [x.sense_rel_error for x in rs])
        out[form]["sense_limit_rel_error"], out[form]["sense_limit_rate"] = s, r
    return out
