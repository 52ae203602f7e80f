"""Benchmark: the solid's whole +-3 % frequency-response curve at 1 V (what `gyroval frc
--model solid --vac 1` computes: fem.solid.frc by Newton-Picard continuation, the CLI-default
solid settings, 300 steps per period, the basis from ``--cache-dir``) against a baseline FRC
in the same job: the beam FEM's (`gyroval frc --model fem --vac 1 --elements N`, 300 steps;
default 4 elements, the FEM FRC's documented setting, docs/fem-model.md) or, with
``--baseline rom``, the ROM's (collocation).

Target: the solid FRC <= 5 minutes on 2 cores (it runs in one process: its CPU seconds are its
wall time on an idle core). Prints, per curve, wall and CPU seconds of this process, periods
integrated (continuation and start), points, folds and stop reason, the CPU ratio solid /
baseline, and the load average before and after (the machine is shared: read the wall time
beside the CPU time and the load).

Each curve's summary is printed to stderr as soon as it is done, the whole JSON to stdout at the end.

    python benchmarks/bench_solid_frc.py [--cache-dir DIR] [--baseline fem|rom] [--elements 4]
"""

from __future__ import annotations

import argparse
import json
import os
import sys

from gyroval.rom.frc import FrcOptions
from gyroval.rom.params import default_params
from gyroval.validation.models import model_for

from timing import timed

#: time steps per period of the CLI's FEM and solid FRC (validation.cli.frc.FEM_FRC_STEPS_PER_PERIOD)
STEPS = 300


def curve_summary(curve, wall: float, cpu: float, periods: int | None) -> dict:
    br = curve.branch
    return {"wall_s": wall, "cpu_s": cpu, "points": len(curve.points), "periods": periods,
            "continuation_periods": getattr(br, "evaluations", None),
            "folds_hz": [sp["freq_hz"] for sp in curve.special_points if sp["type"] == "fold"],
            "range_hz": [curve.points[0].freq_hz, curve.points[-1].freq_hz] if curve.points else None,
            "stop_reason": curve.stop_reason}


def counting_solid_periods():
    """Patch SolidPeriodMap.__call__ to count every period of this process; returns the counter."""
    from gyroval.fem.solid import period_map

    count = {"periods": 0}
    call = period_map.SolidPeriodMap.__call__

    def counted(self, z):
        count["periods"] += 1
        return call(self, z)

    period_map.SolidPeriodMap.__call__ = counted
    return count


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--cache-dir", default=None, help="solid basis cache (default: built in memory)")
    ap.add_argument("--baseline", choices=("fem", "rom"), default="fem")
    ap.add_argument("--elements", type=int, default=4, help="beam elements of the fem baseline")
    ap.add_argument("--vac", type=float, default=1.0)
    a = ap.parse_args()
    params = default_params()
    op = params.operating.replace(v_ac_v=a.vac)
    opts = FrcOptions()
    out = {"vac_v": a.vac, "steps_per_period": STEPS, "load_before": os.getloadavg()}
    count = counting_solid_periods()
    solid = model_for("solid", params.device, cache_dir=a.cache_dir, start_modes=1, steps_per_period=STEPS)
    curve, wall, cpu = timed(lambda: solid.frequency_response(op, opts))
    out["solid"] = {"settings": solid.settings, "basis_source": solid.basis_outcome.source,
                    **curve_summary(curve, wall, cpu, count["periods"])}
    print(json.dumps({"solid": out["solid"]}, default=str), file=sys.stderr, flush=True)
    if a.baseline == "fem":
        base = model_for("fem", params.device, elements=a.elements, start_modes=1, steps_per_period=STEPS)
        name = f"beam_{a.elements}_elements"
    else:
        base, name = model_for("rom", params.device), "rom"
    curve, wall, cpu = timed(lambda: base.frequency_response(op, opts))
    out[name] = curve_summary(curve, wall, cpu, getattr(curve.branch, "evaluations", None))
    print(json.dumps({name: out[name]}, default=str), file=sys.stderr, flush=True)
    out["ratio_cpu_solid_over_baseline"] = out["solid"]["cpu_s"] / out[name]["cpu_s"]
    out["load_after"] = os.getloadavg()
    print(json.dumps(out, indent=1, default=str))


if __name__ == "__main__":
    main()
