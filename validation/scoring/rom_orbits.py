"""The ROM side of a check, recomputed from stored results: the ROM orbit re-solved by shooting
Newton from a stored ROM state, and a check row scored at equal excitation frequency and at
equal detuning (docs/validation.md, section 3). A check's orbits are re-solved by the chord
method (rom.continuation.chord_orbit: one Jacobian per check, shared by its equal-frequency and
equal-detuning orbits, which lie a frequency ratio of ~1e-6 apart), to Newton's tolerance."""

from __future__ import annotations

import numpy as np

from gyroval.rom.model import GyroscopeROM
from gyroval.validation.scoring.errors import EXTREMA, extrema_errors
# the ROM orbit solve lives with the ROM orbit task (validation.tasks.rom), which runs it on the pool
from gyroval.validation.tasks.rom import chord_orbit_from, embed_state


def score_check(rom: GyroscopeROM, problem, row: dict, ratio: float, jacobian: np.ndarray | None = None,
                detuned=None) -> dict:
    """Fill a check row's errors: at equal excitation frequency (ROM extrema of the row) and at
    equal detuning (the ROM orbit at f * ratio, solved from the row's ROM orbit by the chord
    method from ``jacobian``, the shooting Jacobian of the row's orbit where known; ``detuned``:
    a callable returning that solve's (x, extrema) or raising as it does, e.g. the result of a
    validation.tasks.rom.rom_orbit task run on the pool)."""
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
            _, row["rom_detuned"] = (detuned() if detuned is not None else
                                     chord_orbit_from(rom, problem, row["freq_hz"] * ratio, row["vac_v"],
                                                      row["rom_x0"], jacobian)[:2])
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
