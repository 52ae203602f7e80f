"""ROM accuracy against mode count, the report's way (issue 12, item 3): the N-mode ROM for each
N re-scored against one and the same set of FEM results of a report run (validation.report_sections):
the FEM periodic orbits at the FRC check points (0.1 V and 1 V: extrema at equal excitation
frequency and at equal detuning), the FEM folds, the FEM statics and eigenfrequencies. The FEM
does not depend on N, so it runs once; only the ROM side is recomputed per N (seconds), by
:func:`per_mode` from the results alone, which is how `gyroval regress` recomputes it from a
baseline's stored reference.

Floors (what a ROM-FEM difference cannot resolve): the FEM orbits' own residual
||P(z) - z|| / ||z|| at the check points, the fold fit's own error on ROM orbits (compare.
fold_from_orbits; the report's frc.fold<i>_fit_method_error_hz) for folds, and the FEM's mesh
residual (first frequencies vs exact) for all. Definitions: docs/validation.md, "ROM accuracy
against mode count".
"""

from __future__ import annotations

import math

import numpy as np

from gyroval.rom.continuation import periodic_orbit
from gyroval.rom.frc import frequency_response, gyroscope_problem
from gyroval.rom.interface import RomModel
from gyroval.rom.model import GyroscopeROM
from gyroval.rom.params import DeviceParams
from gyroval.rom.simulate import orbit_extrema

from . import compare
from .compare import rel_diff

_DONE = ("steady", "converged")


def embed_state(x, n_modes: int) -> np.ndarray:
    """A ROM state x (4M,) = (p, q, a_2..a_M, b_2..b_M, rates) as an n_modes state (4 n_modes,):
    higher coordinates it lacks are 0, ones beyond n_modes dropped (rom.model's layout)."""
    x = np.asarray(x, dtype=float)
    m = len(x) // 4
    out = np.zeros(4 * n_modes)
    k = min(m, n_modes) - 1
    for half in (0, 1):   # positions, then rates
        src, dst = x[2 * m * half:2 * m * (half + 1)], out[2 * n_modes * half:2 * n_modes * (half + 1)]
        dst[:2] = src[:2]
        dst[2:2 + k] = src[2:2 + k]                                  # a_2 ..
        dst[1 + n_modes:1 + n_modes + k] = src[1 + m:1 + m + k]      # b_2 ..
    return out


def _row(quantity: str, n: int, error, floor=None, **where) -> dict:
    return {"quantity": quantity, "modes": n, **where, "error": error, "floor": floor}


def _linear_static_rows(params: DeviceParams, rom: GyroscopeROM, lin: dict, stat: dict) -> list[dict]:
    """Per-N first frequencies (every FEM row of the report's linear section) and statics of
    ``rom`` (the N-mode ROM, through the model protocol: RomModel.of_rom)."""
    rows, n = [], rom.n_modes
    model, op = RomModel.of_rom(rom), params.operating
    for r in lin["rows"]:
        f = model.frequencies(op.replace(omega_rad_s=r["omega_rad_s"], v_dc_v=r["v_dc_v"]))
        for ax in ("sense", "drive"):
            rows.append(_row(f"linear.{ax}_rel_diff", n, rel_diff(getattr(f, f"{ax}_hz"), r[f"fem_{ax}_hz"]),
                             omega_rad_s=r["omega_rad_s"], v_dc_v=r["v_dc_v"]))
    for r in stat["rows"]:
        st = model.statics(op.replace(v_dc_v=r["v_dc_v"]))
        d = st.sense_deflection_m if st.has_equilibrium else None
        rows.append(_row("static.sense_deflection_rel_diff", n, rel_diff(d, r["fem_sense_deflection_m"]) if d else None,
                         v_dc_v=r["v_dc_v"]))
    rows.append(_row("static.pullin_rel_diff", n, rel_diff(model.statics(op).pullin_voltage_v, stat["fem_pullin_v"])))
    return rows


def _check_rows(rom: GyroscopeROM, checks: list[dict], ratio: float) -> list[dict]:
    """The N-mode ROM at every stable check point whose FEM orbit converged: its orbit (Newton
    from the report ROM's orbit), scored at equal frequency and equal detuning (score_check)."""
    from .report_sections import score_check

    problem = gyroscope_problem(rom)
    out = []
    for c in checks:
        if not (c["rom_stable"] and c["fem_outcome"] in _DONE):
            continue
        row = {k: c[k] for k in ("vac_v", "freq_hz", "role", "rom_stable", "fem_outcome", "fem_residual")}
        row |= {f"fem_{k}": c[f"fem_{k}"] for k in compare.EXTREMA}
        par = rom.par(c["freq_hz"], c["vac_v"])
        try:
            x = periodic_orbit(problem, par, x_guess=embed_state(c["rom_x0"], rom.n_modes))
            row |= {f"rom_{k}": v for k, v in orbit_extrema(rom, x, par).items()}
            row["rom_x0"] = [float(v) for v in x]
        except (RuntimeError, FloatingPointError):   # no N-mode orbit here: the error goes missing
            row |= {f"rom_{k}": math.nan for k in compare.EXTREMA}
            row["rom_x0"] = list(embed_state(c["rom_x0"], rom.n_modes))
        out.append(score_check(rom, problem, row, ratio))
    return out


def _rom_folds_hz(frc: dict, vac: float) -> list[float] | None:
    """The report ROM's fold frequencies at ``vac`` from its curves (None: not in ``frc``)."""
    for c in frc.get("curves") or []:
        if c["vac_v"] == vac:
            return sorted(sp["freq_hz"] for sp in c["special_points"] if sp["type"] == "fold")
    return None


def _frc_rows(rom: GyroscopeROM, frc: dict, ratio: float, same_rom: bool) -> list[dict]:
    n, rows = rom.n_modes, []
    checks = _check_rows(rom, frc["checks"], ratio)
    for vac in sorted({c["vac_v"] for c in frc["checks"]}):
        at = [c for c in checks if c["vac_v"] == vac]
        res = [c["fem_residual"] for c in at if c.get("fem_residual") is not None]
        for mode in ("abs_freq", "detuning"):
            err = compare.max_abs((c.get(mode) or {}).get("max_rel") for c in at)
            rows.append(_row(f"frc.max_rel_err.{mode}", n, err, max(res, default=None), vac_v=vac))
    by_vac: dict[float, list[dict]] = {}
    for fd in frc.get("folds") or []:
        by_vac.setdefault(fd["vac_v"], []).append(fd)
    for vac, fds in by_vac.items():
        rom_folds = _rom_folds_hz(frc, vac) if same_rom else None
        if rom_folds is None:
            rom_folds = sorted(sp["freq_hz"] for sp in frequency_response(rom, vac).folds())
        for i, fd in enumerate(sorted(fds, key=lambda d: d["rom_fold_hz"])):
            fem_hz = fd["fem"]["freq_hz"]
            rom_hz = rom_folds[i] if i < len(rom_folds) else None
            fit = fd["rom_fit"]["freq_hz"]
            floor = abs(fit / fd["rom_fold_hz"] - 1) if fit is not None else None
            for mode, ref in (("abs_freq", fem_hz), ("detuning", None if fem_hz is None else fem_hz * ratio)):
                rows.append(_row(f"frc.fold{i + 1}_rel_err.{mode}", n, rel_diff(rom_hz, ref), floor, vac_v=vac))
    return rows


def per_mode(params: DeviceParams, modes, lin: dict, stat: dict, frc: dict) -> dict:
    """{"modes": [...], "rows": [...]}: per N, the ROM - FEM relative errors of every quantity of the
    report's linear, static and FRC sections (FEM results in ``lin``, ``stat``, ``frc``; ROM side
    recomputed). Row: quantity, modes, (vac_v | v_dc_v, omega_rad_s), error, floor. The ROM folds
    of N = modes[0] (the report's ROM) come from frc["curves"] where they are there."""
    rows = []
    for n in modes:
        rom = GyroscopeROM(params, n_modes=n)   # its statics, frequencies (protocol) and orbits at the checks
        ratio = RomModel.of_rom(rom).frequencies(params.operating).drive_hz / frc["fem_linear_drive_hz"]
        rows += _linear_static_rows(params, rom, lin, stat)
        rows += _frc_rows(rom, frc, ratio, n == modes[0])
    return {"modes": list(modes), "rows": rows}


def metric_name(row: dict) -> str:
    """modes.N<n>.<quantity>[.omega..._vdc... | .vdc... | .vac...]: the report's own names, prefixed."""
    if "omega_rad_s" in row:
        tag = f".omega{row['omega_rad_s']:g}_vdc{row['v_dc_v']:g}"
    elif "v_dc_v" in row:
        tag = f".vdc{row['v_dc_v']:g}"
    elif "vac_v" in row:
        tag = f".vac{row['vac_v']:g}"
    else:
        tag = ""
    return f"modes.N{row['modes']}.{row['quantity']}{tag}"
