"""Speed-up of the FEM task stage from 1 to 2 local worker processes (same run, fresh caches).

Run: python benchmarks/bench_report_workers.py [--points N]. A small report (v_ac = 0.1 and 1 V,
4 elements, 300 steps per period, 150 periods at most) is built twice, with --workers 1 and 2;
the ratio of the FEM-transient stage wall times is printed. On 2 idle cores the ideal is 2.
"""

import argparse
import tempfile
from pathlib import Path

from gyroval.rom.params import DeviceParams
from gyroval.validation.report.run import Report
from gyroval.validation.report.settings import ReportSettings


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--points", type=int, default=3)
    args = ap.parse_args()
    # unstable starts capped like the rest: one 2000-period departure run would set the
    # makespan on its own (measured: speed-up 1.36 instead of 1.8) and hide the pool's scaling
    settings = ReportSettings(points=args.points, elements=4, steps_per_period=300, max_periods=150,
                              unstable_max_periods=150, steady_rtol=1e-4, ringdown=False, static_vdcs=(10.0,), modes_vdcs=(0.0,),
                              convergence_elements=(2, 4), quick=True)
    times = {}
    for workers in (1, 2):
        with tempfile.TemporaryDirectory() as d:
            rep = Report(DeviceParams(), settings, Path(d), workers=workers, progress=False)
            rep.run()
            times[workers] = rep.timings["FEM transients"]
    print(f"FEM transient stage: 1 worker {times[1]:.1f} s, 2 workers {times[2]:.1f} s, "
          f"speed-up {times[1] / times[2]:.2f}")


if __name__ == "__main__":
    main()
