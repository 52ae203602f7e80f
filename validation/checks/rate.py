"""The ROM's rate response (rom.rate) checked against FEM periodic orbits at a few rates of the
ROM branch: sense and drive half peak-to-peak beam-end amplitudes (p_max - p_min)/2,
(q_max - q_min)/2 (gap units and m), and the scale factor through zero of each model's points.

The measure is the one both models give directly (the FEM orbit's per-period extrema); the
ROM's value at each checked rate is its branch point's, so the FEM runs at exactly that Omega.
One code path for `gyroval rate --fem-check` and `gyroval report --rate`: :func:`rate_check_tasks`
plans the FEM orbits as tasks (validation.tasks.fem.fem_orbit, started from the ROM's upper
orbit at that rate mapped onto the beam), :func:`score_rate_checks` compares their results;
:func:`fem_rate_checks` runs both, in process or through a task runner (the report's cache).
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from gyroval.fem.orbit import ORBIT_MAX_PERIODS, ORBIT_TOL, RomOrbitFinder
from gyroval.fem.settings import STEPS_PER_PERIOD, Quiet
from gyroval.rom.model import GyroscopeROM
from gyroval.rom.params import DeviceParams
from gyroval.rom.rate import RateResponse, line_through_zero

from gyroval.validation.tasks.fem import beam_initial, orbit_task
from gyroval.validation.tasks.task import Task
from gyroval.validation.tasks.executors import execute



def check_indices(rate: RateResponse, n_rates: int) -> list[int]:
    """Indices of ``n_rates`` branch points spread over 0 < Omega <= max (the last included)."""
    om = rate.array("omega_rad_s")
    cand = np.nonzero(om > 0)[0]
    if len(cand) == 0 or n_rates < 1:
        return []
    picks = np.linspace(0, len(cand) - 1, n_rates + 1)[1:] if n_rates < len(cand) else np.arange(len(cand))
    return sorted({int(cand[int(round(k))]) for k in picks})


def rate_check_tasks(params: DeviceParams, rate: RateResponse, n_rates: int = 3, n_elements: int = 4,
                     steps_per_period: int = STEPS_PER_PERIOD, tol: float = ORBIT_TOL,
                     max_periods: int = ORBIT_MAX_PERIODS) -> tuple[list[int], list[Task | None]]:
    """(branch indices, FEM orbit tasks) at ``n_rates`` rates of ``rate``: each task the FEM
    orbit at that Omega, drive frequency and level, started from the single-mode ROM's upper
    orbit there (fem.orbit.RomOrbitFinder) mapped onto the beam; None where the ROM has none."""
    picks, tasks = check_indices(rate, n_rates), []
    for k in picks:
        dev = params.replace(omega_rad_s=rate.points[k].omega_rad_s, v_ac_v=rate.v_ac_v)
        rom = GyroscopeROM(dev)
        x = RomOrbitFinder(rom).at(rate.freq_hz, rate.v_ac_v).get("rom-upper")
        tasks.append(None if x is None else orbit_task(
            dev.to_dict(), rate.freq_hz, rate.v_ac_v, n_elements, beam_initial(x, rom.kappa_s), steps_per_period, tol,
            max_periods, f"rate orbit v_ac={rate.v_ac_v:g} Omega={rate.points[k].omega_rad_s:.4g}"))
    return picks, tasks


def _rate_row(params: DeviceParams, pt, fem: dict) -> dict:
    """One checked rate: branch point ``pt`` (rom.rate.RatePoint) against the fem_orbit result."""
    g = params.gap_m
    ok = fem.get("outcome") == "converged"
    rom_s, rom_d = (pt.p_max - pt.p_min) / 2, (pt.q_max - pt.q_min) / 2
    fem_s = (fem["p_max"] - fem["p_min"]) / 2 if ok else None
    fem_d = (fem["q_max"] - fem["q_min"]) / 2 if ok else None
    mu = fem.get("mu_max")
    return {"omega_rad_s": pt.omega_rad_s, "outcome": fem.get("outcome"), "residual": fem.get("residual"),
            "periods_integrated": fem.get("periods"), "wall_s": fem.get("wall_s"),
            "rom_sense_half_pp_m": rom_s * g, "fem_sense_half_pp_m": None if fem_s is None else fem_s * g,
            "sense_rel_diff": None if fem_s is None else fem_s / rom_s - 1.0,
            "rom_drive_half_pp_m": rom_d * g, "fem_drive_half_pp_m": None if fem_d is None else fem_d * g,
            "drive_rel_diff": None if fem_d is None else fem_d / rom_d - 1.0,
            "fem_stable": bool(mu < 1.0) if ok and mu is not None else None, "rom_stable": pt.stable,
            **({"message": fem.get("error") or fem.get("message")} if not ok else {})}


def score_rate_checks(params: DeviceParams, rate: RateResponse, picks: list[int], results: list[dict],
                      n_elements: int, steps_per_period: int) -> dict:
    """Per checked rate the two models' half peak-to-peak amplitudes and their relative
    difference (FEM/ROM - 1), and both scale factors through zero of the converged rates
    (m per rad/s, beam end); ``results[i]``: the fem_orbit result at ``rate.points[picks[i]]``."""
    rows = [_rate_row(params, rate.points[k], r) for k, r in zip(picks, results)]
    ok = [r for r in rows if r["outcome"] == "converged"]
    out = {"v_ac_v": rate.v_ac_v, "freq_hz": rate.freq_hz, "elements": n_elements,
           "steps_per_period": steps_per_period, "rates": rows}
    if ok:
        om = np.array([r["omega_rad_s"] for r in ok])
        sf_rom = line_through_zero(om, np.array([r["rom_sense_half_pp_m"] for r in ok]))
        sf_fem = line_through_zero(om, np.array([r["fem_sense_half_pp_m"] for r in ok]))
        out.update(rom_scale_factor_m_per_rad_s=sf_rom, fem_scale_factor_m_per_rad_s=sf_fem,
                   scale_factor_rel_diff=sf_fem / sf_rom - 1.0, max_fem_residual=max(r["residual"] for r in ok))
    return out


#: the result in place of a FEM orbit that was not started (no ROM orbit at that rate)
NO_ROM_START = {"outcome": "failed", "error": "no ROM orbit at this rate to start the FEM from"}


def fem_rate_checks(params: DeviceParams, rate: RateResponse, n_rates: int = 3, n_elements: int = 4,
                    steps_per_period: int = STEPS_PER_PERIOD, tol: float = ORBIT_TOL,
                    max_periods: int = ORBIT_MAX_PERIODS,
                    run: Callable[[list[Task]], list[dict]] | None = None) -> dict:
    """FEM periodic orbits (``n_elements``) at ``n_rates`` rates of ``rate`` scored against the
    ROM (:func:`score_rate_checks`). ``run``: runs a list of tasks and returns their results
    (e.g. the report's cached runner); default: one after the other in this process."""
    picks, tasks = rate_check_tasks(params, rate, n_rates, n_elements, steps_per_period, tol, max_periods)
    todo = [t for t in tasks if t is not None]
    if run is not None:
        done = iter(run(todo))
    else:
        with Quiet():
            done = iter([execute(t.func, t.inputs) for t in todo])
    results = [dict(NO_ROM_START) if t is None else next(done) for t in tasks]
    return score_rate_checks(params, rate, picks, results, n_elements, steps_per_period)
