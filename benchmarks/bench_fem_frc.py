"""Benchmark: the FEM frequency-response curve by Newton-Picard continuation
(gyroval.fem.frc.fem_frequency_response) over the ROM's default +-3 % range, and the FEM folds
by the short continuation of the report (gyroval.fem.frc.fem_fold).

Issue 10's targets: the +-3 % FRC at 4 elements, 300 steps per period, <= 5 minutes on 2
cores; a fold continuation at the report's 8 elements, 600 steps: its cost decides whether it
runs in the default report (--fold-continuation otherwise).

Prints wall and CPU seconds of this process, periods integrated, points, folds, and the load
average before and after (the machine is shared: read wall time beside the CPU time and load).

    python benchmarks/bench_fem_frc.py frc [--elements 4] [--steps 300]
    python benchmarks/bench_fem_frc.py folds [--elements 8] [--steps 600]
"""

from __future__ import annotations

import argparse
import json
import os

from gyroval.fem.frc import fem_fold, fem_frequency_response, rom_fold_starts
from gyroval.fem.orbit import rom_state_of
from gyroval.rom.frequencies import linear_frequencies
from gyroval.rom.model import GyroscopeROM
from gyroval.rom.params import DeviceParams

from timing import timed


def bench_frc(p: DeviceParams, n: int, steps: int) -> dict:
    curve, wall, cpu = timed(lambda: fem_frequency_response(p, 1.0, n_elements=n, steps_per_period=steps))
    br = curve.branch
    return {"elements": n, "steps_per_period": steps, "wall_s": wall, "cpu_s": cpu, "points": len(curve.points),
            "periods": br.evaluations if br is not None else None, "stop_reason": curve.stop_reason,
            "folds_hz": [sp["freq_hz"] for sp in curve.special_points if sp["type"] == "fold"],
            "range_hz": [curve.points[0].freq_hz, curve.points[-1].freq_hz] if curve.points else None}


def bench_folds(p: DeviceParams, n: int, steps: int) -> list[dict]:
    from gyroval.fem import modes

    rom = GyroscopeROM(p)
    p0 = p.replace(omega_rad_s=0.0)
    ratio = linear_frequencies(p0)["drive_hz"] / modes(p0, n_elements=n).drive_hz
    out = []
    for st in rom_fold_starts(rom, 1.0):
        r, wall, cpu = timed(lambda: fem_fold(p, 1.0, st["rom_start_hz"] / ratio, rom_state_of(rom, st["x_rom"]),
                                              int(st["band_side"]), n_elements=n, steps_per_period=steps))
        out.append({"rom_fold_hz": st["rom_fold_hz"], **r, "bench_wall_s": wall, "cpu_s": cpu})
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("what", choices=("frc", "folds"))
    ap.add_argument("--elements", type=int)
    ap.add_argument("--steps", type=int)
    a = ap.parse_args()
    p = DeviceParams()
    load0 = os.getloadavg()
    if a.what == "frc":
        res = bench_frc(p, a.elements or 4, a.steps or 300)
    else:
        res = bench_folds(p, a.elements or 8, a.steps or 600)
    print(json.dumps({"load_before": load0, "load_after": os.getloadavg(), "result": res}, indent=1, default=str))


if __name__ == "__main__":
    main()
