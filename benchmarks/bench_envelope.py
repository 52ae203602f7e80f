"""Speed-up of `gyroval envelope` from 1 to 2 local worker processes (same run, fresh caches),
and the cold cost per grid point, from which the default envelope's cost is estimated.

Run: python benchmarks/bench_envelope.py [--vdc V ...] [--vac V ...] [--modes N ...] [--elements N]
[--budget POINTS].
Default: a 2 x 2 grid (V_DC 10, 30 V; v_ac 0.1, 1 V), N = 1 and 3, 4 elements, no refinement
(--budget 0; the default envelope refines with 80 points at 8 elements). The envelope runs twice, with 1 and 2 workers, each in a fresh
directory; printed: wall and CPU of each, the ratio, the tasks, and the default 6 x 6 envelope's
cold wall time on 2 workers extrapolated from the 2-worker run per grid point (the grid mixes
points below and above the cusp as the default does; near pull-in points cost less: an upper
bound). On 2 idle cores the ideal ratio is 2.
"""

import argparse
import os
import sys
import tempfile
from pathlib import Path

from gyroval.rom.params import default_params
from gyroval.validation.envelope.run import run_envelope
from gyroval.validation.envelope.settings import default_settings

sys.path.insert(0, str(Path(__file__).parent))
from timing import timed  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--vdc", type=float, nargs="+", default=[10.0, 30.0])
    ap.add_argument("--vac", type=float, nargs="+", default=[0.1, 1.0])
    ap.add_argument("--modes", type=int, nargs="+", default=[1, 3])
    ap.add_argument("--elements", type=int, default=4)
    ap.add_argument("--budget", type=int, default=0, help="refinement points (default 0: the grid's cost alone)")
    args = ap.parse_args()
    params = default_params()
    s = default_settings(params, vdcs=args.vdc, vacs=args.vac, modes=args.modes, elements=args.elements,
                         refine_budget=args.budget)
    times = {}
    for workers in (1, 2):
        with tempfile.TemporaryDirectory() as d:
            # workers' CPU is not this process's: the children's CPU from os.times()
            c0 = os.times()
            doc, wall, _ = timed(lambda: run_envelope(params, s, Path(d), workers=workers, progress=False))
            c1 = os.times()
            cpu = (c1.user - c0.user) + (c1.system - c0.system) + (c1.children_user - c0.children_user) + \
                (c1.children_system - c0.children_system)
            times[workers] = (wall, cpu, doc["tasks"], doc["cost_s"]["rom_and_statics"])
    for w, (wall, cpu, tasks, rom_s) in times.items():
        print(f"{w} worker(s): wall {wall:.1f} s (ROM points + FEM statics {rom_s:.1f} s), CPU {cpu:.1f} s, "
              f"tasks {tasks}")
    print(f"speed-up 1 -> 2 workers: {times[1][0] / times[2][0]:.2f} (wall), load average {os.getloadavg()[0]:.1f}")
    n = len(args.vdc) * len(args.vac)
    full = default_settings(params)
    n_full = len(full.vdcs) * len(full.vacs)
    print(f"extrapolated to the default {len(full.vdcs)} x {len(full.vacs)} grid with N = {args.modes}, "
          f"{args.elements} elements: {times[2][0] / n * n_full / 60:.1f} min wall on 2 workers, "
          f"{times[2][1] / n * n_full / 60:.1f} min CPU")


if __name__ == "__main__":
    main()
