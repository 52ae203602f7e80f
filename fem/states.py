"""States of the exudyn gyroscope model: the ROM state (p, q, the higher modal coordinates of
an N-mode ROM and rates), the full FEM state at a drive-period boundary, the ROM -> beam map
(the ROM's N exact modes of each plane, docs/rom-derivation.md section 10) and the rigid
rotation about the spin axis that re-expresses a state at base angle 0."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import exudyn as exu

from gyroval.rom.errors import UsageError
from gyroval.rom import modes as rom_modes

from . import units as U
from .model import FemModel


@dataclass(frozen=True)
class RomState:
    """A ROM state: p = v(L)/g, q = w(L)/g and their time derivatives (1/s), rotating frame.
    ``higher``: the N-mode ROM's further coordinates (rom.model, R5), (a_2..a_N, b_2..b_N,
    da_2/dt..da_N/dt, db_2/dt..db_N/dt), rates in 1/s, modes normalised to phi_i(1) = 1 so
    a_1 = p - sum a_i; empty: the single-mode state (a_1 = p, b_1 = q)."""

    p: float
    q: float
    dp_dt: float = 0.0
    dq_dt: float = 0.0
    higher: tuple = ()

    def __post_init__(self) -> None:
        if len(self.higher) % 4:
            raise UsageError(f"RomState.higher has {len(self.higher)} entries: must be 4 (N - 1) for N modes")

    @property
    def n_modes(self) -> int:
        return 1 + len(self.higher) // 4

    @classmethod
    def from_rom(cls, x, kappa_s: float) -> "RomState":
        """From an N-mode ROM state x = (z, dz/dt_hat) (4N,), z = (p, q, a_2.., b_2..) (rom.model)
        and its time scale kappa_s (s): rates / kappa_s in 1/s."""
        x = np.asarray(x, dtype=float)
        nd = len(x) // 2
        z, dz = x[:nd], x[nd:] / kappa_s
        return cls(float(z[0]), float(z[1]), float(dz[0]), float(dz[1]),
                   tuple(float(v) for v in (*z[2:], *dz[2:])))

    def modal(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(a, b, da/dt, db/dt), each (N,): modal amplitudes of the sense and drive modes."""
        k = self.n_modes - 1
        h = np.asarray(self.higher, dtype=float).reshape(4, k) if k else np.zeros((4, 0))

        def full(first: float, rest: np.ndarray) -> np.ndarray:
            return np.concatenate([[first - rest.sum()], rest])
        return full(self.p, h[0]), full(self.q, h[1]), full(self.dp_dt, h[2]), full(self.dq_dt, h[3])


@dataclass(frozen=True)
class FemState:
    """The model's full state at the start of a drive period (model units, ODE2 coordinates
    q and velocities q_t, shape (n,)), expressed with the base frame at angle 0 and the drive
    at phase 0: a later :func:`simulate` continues from it at t = 0 (a frequency sweep's
    hand-off from step to step). Valid for a model with the same ``n_elements`` and
    rotary-inertia setting."""

    n_elements: int
    q: tuple
    q_t: tuple

    def to_dict(self) -> dict:
        return {"n_elements": self.n_elements, "q": list(self.q), "q_t": list(self.q_t)}

    @classmethod
    def from_dict(cls, d: dict) -> "FemState":
        return cls(int(d["n_elements"]), tuple(float(x) for x in d["q"]), tuple(float(x) for x in d["q_t"]))


def rotated_about_spin_axis(model: FemModel, q: np.ndarray, q_t: np.ndarray,
                            theta: float) -> tuple[np.ndarray, np.ndarray]:
    """The state (q, q_t) rotated rigidly by -theta about the spin axis x: a state reached at
    base angle theta re-expressed at base angle 0. The model is invariant under rotations
    about x (clamp on the axis, electrodes in the base frame), so the rotated state evolves
    as the original one does, with the base frame and the drive restarted at t = 0.

    Beam nodes (NodePointSlope1, reference on the axis): the y, z parts of position and
    slope displacements and of their rates rotate. Tip node (NodeRigidBodyRxyz,
    R = Rx(psi0) Ry(psi1) Rz(psi2)): Rx(-theta) R only shifts psi0 by -theta, the angle
    rates are unchanged; its position displacement rotates."""
    c, s = math.cos(theta), math.sin(theta)
    q, q_t = np.array(q, dtype=float), np.array(q_t, dtype=float)
    mbs = model.mbs

    def rot(v: np.ndarray, i: int) -> None:
        y, z = v[i], v[i + 1]
        v[i], v[i + 1] = c * y + s * z, -s * y + c * z

    for node in model.beam_nodes:
        j = mbs.GetNodeODE2Index(node)
        for v in (q, q_t):
            rot(v, j + 1)
            rot(v, j + 4)
    j = mbs.GetNodeODE2Index(model.tip_node)
    rot(q, j + 1)
    rot(q_t, j + 1)
    q[j + 3] -= theta
    return q, q_t


def set_initial_from_fem(model: FemModel, state: FemState) -> None:
    """Set the model's initial coordinates and velocities to ``state`` (see FemState)."""
    mbs = model.mbs
    n = len(mbs.systemData.GetODE2Coordinates(exu.ConfigurationType.Initial))
    if state.n_elements != model.n_elements or len(state.q) != n or len(state.q_t) != n:
        raise UsageError(f"FemState of {state.n_elements} elements ({len(state.q)} coordinates) does not fit "
                         f"a model of {model.n_elements} elements ({n} coordinates)")
    mbs.systemData.SetODE2Coordinates(list(state.q), exu.ConfigurationType.Initial)
    mbs.systemData.SetODE2Coordinates_t(list(state.q_t), exu.ConfigurationType.Initial)


def set_initial_from_rom(model: FemModel, state: RomState) -> None:
    """Set the model's initial coordinates and velocities (t = 0, base frame = inertial frame)
    to v = g sum_i a_i phi_i(x/L), w = g sum_j b_j psi_j(x/L) with the state's N exact modes of
    each plane (docs/rom-derivation.md section 10; N = 1: v = g p phi_1) at the beam nodes
    (positions and slopes); the inertial velocities add the base spin Omega x r."""
    p = model.device
    g, L = p.gap_m, p.beam_length_m
    nm = state.n_modes
    phis, psis = rom_modes.sense_plane(p).modes(nm), rom_modes.drive_plane(p).modes(nm)
    a, b, da, db = state.modal()
    om = model.omega_rad_s
    mbs = model.mbs
    n = model.n_elements
    xi = np.linspace(0.0, 1.0, n + 1)

    def field(modes, amp, order: int) -> np.ndarray:
        """g sum_i amp_i d^order mode_i / dx^order at the nodes, m (order 0) or 1 (order 1)."""
        # (g c) m: for N = 1 the same rounding as g p phi(xi), the single-mode map's
        return sum((g * c) * m(xi, order) for c, m in zip(amp, modes)) / L**order
    v, dv, w, dw = field(phis, a, 0), field(phis, a, 1), field(psis, b, 0), field(psis, b, 1)
    vt, dvt, wt, dwt = field(phis, da, 0), field(phis, da, 1), field(psis, db, 0), field(psis, db, 1)
    q0 = np.array(mbs.systemData.GetODE2Coordinates(exu.ConfigurationType.Initial)) * 0.0
    u0 = q0.copy()
    lm, vm = U.to_model(1.0, "length"), U.to_model(1.0, "velocity")
    for i, node in enumerate(model.beam_nodes):
        j = mbs.GetNodeODE2Index(node)
        q0[j:j + 6] = [0.0, v[i] * lm, w[i] * lm, 0.0, dv[i], dw[i]]
        # inertial velocity: rotating-frame rate + Omega e_x x (.)
        u0[j:j + 6] = [0.0, (vt[i] - om * w[i]) * vm, (wt[i] + om * v[i]) * vm,
                       0.0, U.to_si(dvt[i] - om * dw[i], "time"), U.to_si(dwt[i] + om * dv[i], "time")]
    j = mbs.GetNodeODE2Index(model.tip_node)
    jb = mbs.GetNodeODE2Index(model.beam_nodes[-1])
    q0[j:j + 3] = q0[jb:jb + 3]
    u0[j:j + 3] = u0[jb:jb + 3]

    def angles(sy: float, sz: float) -> tuple[float, float]:
        """(psi1, psi2) with Ry(psi1) Rz(psi2) e_x parallel to (1, sy, sz)."""
        nrm = math.sqrt(1.0 + sy * sy + sz * sz)
        psi2 = math.asin(sy / nrm)
        psi1 = -math.asin(sz / (nrm * math.cos(psi2)))
        return psi1, psi2

    a1, a2 = angles(dv[-1], dw[-1])
    eps = 1e-7
    j11, j21 = [(x - y) / (2 * eps) for x, y in zip(angles(dv[-1] + eps, dw[-1]), angles(dv[-1] - eps, dw[-1]))]
    j12, j22 = [(x - y) / (2 * eps) for x, y in zip(angles(dv[-1], dw[-1] + eps), angles(dv[-1], dw[-1] - eps))]
    q0[j + 3:j + 6] = [0.0, a1, a2]
    u0[j + 3:j + 6] = [U.to_si(om, "time"), U.to_si(j11 * dvt[-1] + j12 * dwt[-1], "time"),
                       U.to_si(j21 * dvt[-1] + j22 * dwt[-1], "time")]
    mbs.systemData.SetODE2Coordinates(q0, exu.ConfigurationType.Initial)
    mbs.systemData.SetODE2Coordinates_t(u0, exu.ConfigurationType.Initial)
