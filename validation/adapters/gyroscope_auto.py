"""The N-mode gyroscope ROM (docs/rom-derivation.md, R5) as an AUTO-07p system.

The equations are generated from the ROM's one definition, its system matrices
(rom.model.SystemMatrices): for every coordinate z_i of z = (p, q, a_2.., b_2..)

    z_i'' = sum_j A_ij z_j + sum_j B_ij z_j' + f_s,i nu V_s^2 / (1 - u_s)^2 + f_d,i nu V_d^2 / (1 - u_d)^2,

A = -M^-1 (K - Om^2 S), B = -M^-1 (C - Om Gy), f = M^-1 e, u_s = e_s . z, u_d = e_d . z,
V_s = v_dc, V_d = v_dc + v_ac cos(om_e t): the same numbers :meth:`GyroscopeROM.rhs` uses,
as float constants (exact zeros left out). Parameters as in rom.model.PAR_NAMES.
"""

from __future__ import annotations

import numpy as np

from gyroval.rom.errors import UsageError
from gyroval.rom.frc import default_range_hz
from gyroval.rom.model import GyroscopeROM

from gyroval.validation.adapters.auto07p import ForcedODE


def coordinate_names(n_modes: int) -> list[str]:
    """Names of z = (p, q, a2..aN, b2..bN) followed by their rates (dp, dq, da2, ...)."""
    z = ["p", "q"] + [f"a{i}" for i in range(2, n_modes + 1)] + [f"b{i}" for i in range(2, n_modes + 1)]
    return z + ["d" + name for name in z]


def _linear_form(coefs: np.ndarray, names: list[str], prefix: str, consts: dict) -> list[str]:
    terms = []
    for j, c in enumerate(coefs):
        if c != 0.0:
            key = f"{prefix}_{j}"
            consts[key] = float(c)
            terms.append(f"{key}*{names[j]}")
    return terms


def rom_equations(rom: GyroscopeROM) -> tuple[list[str], list[str], dict[str, float], dict[str, str]]:
    """(state names, right-hand sides, constants, auxiliaries) of (R5) for ForcedODE."""
    s, n = rom.system, rom.n_dof
    names = coordinate_names(rom.n_modes)
    z, dz = names[:n], names[n:]
    consts: dict[str, float] = {"nu": float(rom.coeffs.nu)}
    aux = {"V": "v_dc + v_ac*cos(om_e*t)",
           "u_s": " + ".join(_linear_form(s.e_s, z, "e_s", consts)) or "0",
           "u_d": " + ".join(_linear_form(s.e_d, z, "e_d", consts)) or "0"}
    aux["g_s"] = "nu*v_dc**2/(1 - u_s)**2"
    aux["g_d"] = "nu*V**2/(1 - u_d)**2"
    exprs = list(dz)
    for i in range(n):
        terms = (_linear_form(s.acc_disp[i], z, f"A{i}", consts) + _linear_form(s.acc_vel[i], dz, f"B{i}", consts))
        for vec, force in ((s.f_s, "g_s"), (s.f_d, "g_d")):
            if vec[i] != 0.0:
                consts[f"f{force[-1]}_{i}"] = float(vec[i])
                terms.append(f"f{force[-1]}_{i}*{force}")
        exprs.append(" + ".join(terms) or "0")
    return names, exprs, consts, aux


def auto_system(rom: GyroscopeROM, v_ac_v: float) -> ForcedODE:
    """The ROM as an AUTO-07p ForcedODE (optional extra 'auto'); om_e starts at the lower end
    of the default FRC range, v_ac at ``v_ac_v`` (V), v_dc the ROM's (one bias on both
    electrodes: UsageError for a ROM whose params give the drive electrode its own)."""
    if not rom.params.equal_biases:
        raise UsageError(f"v_dc_v = {rom.params.v_dc_v!r} != v_dc_drive_v = {rom.params.v_dc_drive_v!r}: the "
                         "AUTO-07p system has one V_DC on both electrodes")
    names, exprs, consts, aux = rom_equations(rom)
    return ForcedODE.from_expressions(
        names, exprs,
        parameters={"om_e": float(rom.om_from_hz(default_range_hz(rom)[0])),
                    "v_ac": float(v_ac_v),
                    "v_dc": rom.params.v_dc_v},
        constants=consts, auxiliaries=aux, frequency="om_e")
