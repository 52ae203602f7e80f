"""Benchmark: the FEM frequency-response curve by Newton-Picard continuation
(gyroval.fem.frc.fem_frequency_response) over the ROM's default +-3 % range, and the FEM folds
by the short continuation (gyroval.fem.frc.fem_fold) and, with --direct, by the report's direct
solve (gyroval.fem.fold_direct) beside it.

Targets: the +-3 % FRC at 4 elements, 300 steps per period, <= 5 minutes on 2
cores; a fold continuation at the report's 8 elements, 600 steps: its cost decides whether it
runs in the default report (--fold-continuation otherwise).

Prints wall and CPU seconds of this process, periods integrated, points, periods and corrector
iterations per point, folds, and the load average before and after (the machine is shared: read
wall time beside the CPU time and load). ``corrector`` runs the Newton-Picard corrector with the
Q M V coupling and Jacobian reuse against the 1998 scheme (coupled=False), side by side, on the
forced Duffing map of tests/test_newton_picard.py and on the FEM through the upper fold.

    python benchmarks/bench_fem_frc.py frc [--elements 4] [--steps 300]
    python benchmarks/bench_fem_frc.py folds [--elements 8] [--steps 600] [--direct]
    python benchmarks/bench_fem_frc.py corrector [--elements 2] [--steps 300]
"""

from __future__ import annotations

import argparse
import json
import os

import numpy as np

from gyroval.fem.frc import fem_fold, fem_frequency_response, rom_fold_starts
from gyroval.fem.orbit import rom_state_of
from gyroval.rom.continuation import ContinuationOptions, periodic_orbit
from gyroval.rom.continuation.examples import coupled_duffing_map, duffing, duffing_params
from gyroval.rom.continuation.newton_picard import map_continuation
from gyroval.rom.frequencies import linear_frequencies
from gyroval.rom.model import GyroscopeROM
from gyroval.rom.params import DeviceParams

from timing import timed


def branch_counts(br) -> dict:
    """Points, periods (map evaluations), linearisations and corrector iterations of a MapBranch."""
    its = [pt.newton_iters for pt in br.run.points[1:]] if br is not None and br.run is not None else []
    n = len(br.lam) if br is not None else 0
    return {"points": n, "periods": br.evaluations if br is not None else None,
            "periods_per_point": br.evaluations / n if n else None,
            "linearisations": br.linearisations if br is not None else None,
            "iterations_per_point": float(np.mean(its)) if its else None,
            "rejected_steps": sum(st.outcome.startswith("rejected") for st in br.run.steps) if its else None}


def bench_frc(p: DeviceParams, n: int, steps: int, **kw) -> dict:
    curve, wall, cpu = timed(lambda: fem_frequency_response(*p.replace(v_ac_v=1.0).parts, n_elements=n,
                                                            steps_per_period=steps, **kw))
    return {"elements": n, "steps_per_period": steps, "wall_s": wall, "cpu_s": cpu, **branch_counts(curve.branch),
            "stop_reason": curve.stop_reason,
            "folds_hz": [sp["freq_hz"] for sp in curve.special_points if sp["type"] == "fold"],
            "range_hz": [curve.points[0].freq_hz, curve.points[-1].freq_hz] if curve.points else None}


def bench_corrector(p: DeviceParams, n: int, steps: int) -> dict:
    """Coupled Newton-Picard vs the 1998 scheme: Duffing (the test's settings), FEM 34 675-34 690 Hz."""
    pmap = coupled_duffing_map()
    y0 = pmap(np.concatenate([periodic_orbit(duffing(), duffing_params(1.0)), np.zeros(6)]), 1.0).state
    opts = ContinuationOptions(ds=0.05, ds_max=0.2, par_min=1.0, par_max=1.4, newton_tol=1e-9,
                               event_newton_tol=1e-9, event_tol=1e-8, max_dpar=0.05, theta=0.5)
    out = {}
    for coupled in (False, True):
        name = "coupled" if coupled else "1998"
        br, wall, cpu = timed(lambda: map_continuation(pmap, y0, 1.0, opts, n_dominant=2, coupled=coupled))
        out[f"duffing_{name}"] = {"cpu_s": cpu, **branch_counts(br), "folds": sorted(sp.par for sp in br.folds())}
        out[f"fem_{name}"] = bench_frc(p, n, steps, freq_min_hz=34675.0, freq_max_hz=34690.0, max_step_hz=1.0,
                                       max_points=150, coupled=coupled)
    return out


def bench_folds(p: DeviceParams, n: int, steps: int, direct: bool = False) -> list[dict]:
    """The two 1 V folds by the continuation (fem.frc.fem_fold); ``direct``: also by the direct
    solve (fem.fold_direct) on the same map, side by side, with their differences."""
    from gyroval.fem import modes
    from gyroval.fem.fold_direct import FOLD_DIRECT_OFFSET_HZ, fem_fold_direct

    rom = GyroscopeROM(p)
    p0 = p.replace(omega_rad_s=0.0)
    ratio = linear_frequencies(p0)["drive_hz"] / modes(*p0.parts, n_elements=n).drive_hz
    out = []
    for st in rom_fold_starts(rom, 1.0):
        r, wall, cpu = timed(lambda: fem_fold(*p.replace(v_ac_v=1.0).parts, st["rom_start_hz"] / ratio,
                                              rom_state_of(rom, st["x_rom"]),
                                              int(st["band_side"]), n_elements=n, steps_per_period=steps))
        row = {"rom_fold_hz": st["rom_fold_hz"], **r, "bench_wall_s": wall, "cpu_s": cpu}
        if direct:
            sd = next(s for s in rom_fold_starts(rom, 1.0, FOLD_DIRECT_OFFSET_HZ)
                      if abs(s["rom_fold_hz"] - st["rom_fold_hz"]) < 1e-9)
            d, wall_d, cpu_d = timed(lambda: fem_fold_direct(
                *p.replace(v_ac_v=1.0).parts, sd["rom_start_hz"] / ratio, rom_state_of(rom, sd["x_rom"]),
                int(sd["band_side"]), sd["rom_fold_hz"] / ratio, n_elements=n, steps_per_period=steps))
            row["direct"] = {**d, "bench_wall_s": wall_d, "cpu_s": cpu_d}
            if d["outcome"] == "fold" and r["outcome"] == "fold":
                row["direct_minus_continuation"] = {"freq_hz": d["freq_hz"] - r["freq_hz"],
                                                    "q_pp_rel": d["q_pp"] / r["q_pp"] - 1.0,
                                                    "periods_ratio": d["periods"] / r["periods"],
                                                    "cpu_ratio": cpu_d / cpu}
        out.append(row)
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("what", choices=("frc", "folds", "corrector"))
    ap.add_argument("--elements", type=int)
    ap.add_argument("--steps", type=int)
    ap.add_argument("--direct", action="store_true", help="folds: also the direct solve (fem.fold_direct)")
    a = ap.parse_args()
    p = DeviceParams()
    load0 = os.getloadavg()
    if a.what == "frc":
        res = bench_frc(p, a.elements or 4, a.steps or 300)
    elif a.what == "corrector":
        res = bench_corrector(p, a.elements or 2, a.steps or 300)
    else:
        res = bench_folds(p, a.elements or 8, a.steps or 600, a.direct)
    print(json.dumps({"load_before": load0, "load_after": os.getloadavg(), "result": res}, indent=1, default=str))


if __name__ == "__main__":
    main()
