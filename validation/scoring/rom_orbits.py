"""The ROM side of a check, recomputed from stored results: the ROM orbit re-solved by shooting
Newton from a stored ROM state, and a check row scored at equal excitation frequency and at
equal detuning (docs/validation.md, section 3). A check's orbits are re-solved by the chord
method (rom.continuation.chord_orbit: one Jacobian per check, shared by its equal-frequency and
equal-detuning orbits, which lie a frequency ratio of ~1e-6 apart), to Newton's tolerance."""

from __future__ import annotations

import numpy as np

from gyroval.rom.continuation import chord_orbit, periodic_orbit
from gyroval.rom.errors import NumericalFailure
from gyroval.rom.model import GyroscopeROM
from gyroval.rom.simulate import orbit_extrema
from gyroval.validation.scoring.errors import EXTREMA, extrema_errors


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


def rom_orbit_from(rom: GyroscopeROM, problem, freq_hz: float, v_ac_v: float, x_guess) -> tuple[np.ndarray, dict]:
    """The ``rom`` orbit at (``freq_hz``, ``v_ac_v``) by shooting from the stored ROM state
    ``x_guess`` (of any mode count: embed_state), to Newton's tolerance by the chord method
    (chord_orbit_from): (state x (4N,), its extrema p_max .. q_min). Raises RuntimeError or
    FloatingPointError where it finds no orbit."""
    x, ext, _ = chord_orbit_from(rom, problem, freq_hz, v_ac_v, x_guess)
    return x, ext


def chord_orbit_from(rom: GyroscopeROM, problem, freq_hz: float, v_ac_v: float, x_guess,
                     jacobian: np.ndarray | None = None) -> tuple[np.ndarray, dict, np.ndarray]:
    """rom_orbit_from by the chord method from ``jacobian`` (None: the variational equations at
    the start; where the chord method does not converge, Newton: periodic_orbit): (state x (4N,),
    its extrema, the shooting Jacobian (4N, 4N) for a nearby orbit, or None)."""
    par = rom.par(freq_hz, v_ac_v)
    start = embed_state(x_guess, rom.n_modes)
    try:
        x, J = chord_orbit(problem, par, start, jacobian=jacobian)
    except NumericalFailure:   # Newton's own iteration, as before the chord method
        x, J = periodic_orbit(problem, par, x_guess=start), None
    return x, orbit_extrema(rom, x, par), J


def score_check(rom: GyroscopeROM, problem, row: dict, ratio: float, jacobian: np.ndarray | None = None) -> dict:
    """Fill a check row's errors: at equal excitation frequency (ROM extrema of the row) and at
    equal detuning (the ROM orbit at f * ratio, solved from the row's ROM orbit by the chord
    method from ``jacobian``, the shooting Jacobian of the row's orbit where known)."""
    fem = {k: row[f"fem_{k}"] for k in EXTREMA} | {"outcome": row["fem_outcome"]}
    rom_ext = {k: row[f"rom_{k}"] for k in EXTREMA}
    steady = row["fem_outcome"] in ("steady", "converged")
    # a run that hit max_periods (an orbit solve that did not converge) is still scored (its
    # table row says so), but only converged ones enter the summary metrics
    scored = (steady or (row["fem_outcome"] == "not-converged" and fem.get("q_max") is not None)) and all(
        np.isfinite(v) for v in rom_ext.values())
    row["abs_freq"] = extrema_errors(fem, rom_ext) if scored else None
    row["detuning"] = None
    if scored:
        try:
            _, row["rom_detuned"], _ = chord_orbit_from(rom, problem, row["freq_hz"] * ratio, row["vac_v"],
                                                        row["rom_x0"], jacobian)
            row["detuning"] = extrema_errors(fem, row["rom_detuned"])
        except (RuntimeError, FloatingPointError, np.linalg.LinAlgError) as exc:
            row["detuning"] = {"error": str(exc)}
    return row


def rescore_orbit_row(rom: GyroscopeROM, problem, row: dict, ratio: float) -> dict:
    """A stored check row with ``rom``'s own orbit at its point (re-solved from the row's stored
    ROM state; where ``rom`` has none its extrema are NaN, so its errors go missing), scored
    (score_check)."""
    J = None
    try:
        x, ext, J = chord_orbit_from(rom, problem, row["freq_hz"], row["vac_v"], row["rom_x0"])
        row.update({f"rom_{k}": v for k, v in ext.items()})
        row["rom_x0"] = [float(v) for v in x]
    except (RuntimeError, FloatingPointError, np.linalg.LinAlgError):
        row.update({f"rom_{k}": float("nan") for k in EXTREMA})
        row["rom_x0"] = list(embed_state(row["rom_x0"], rom.n_modes))
    return score_check(rom, problem, row, ratio, J)
