"""Benchmark: FEM time-integration speed (steps/s) and the electrostatic load-path overhead.

Runs the same free transient (8 elements, Omega = 100 rad/s, 600 steps per period,
4000 steps) with and without the electrostatic connector (symbolic user function,
evaluated in C++) and prints steps/s and the wall-time ratio (target <= 1.2). Both
runs are measured in this process, so the ratio does not depend on the machine.

    python benchmarks/bench_fem_steps.py [n_elements]
"""

from __future__ import annotations

import sys
import time

from fem import analyses as an
from fem.model import build_model
from rom.params import DeviceParams


def run(electrostatics: bool, n_elements: int = 8, steps: int = 4000) -> tuple[float, float]:
    p = DeviceParams()
    model = build_model(p, n_elements=n_elements, electrostatics=electrostatics, v_ac_v=0.1,
                        drive_freq_hz=34850.0)
    an.set_initial_from_rom(model, an.RomState(0.0, 0.0, 1e3, 1e3))
    h = 1e6 / 35180.0 / an.STEPS_PER_PERIOD  # us
    ss = an.dynamic_settings(n_elements, h, steps)
    t0 = time.perf_counter()
    model.mbs.SolveDynamic(ss)
    wall = time.perf_counter() - t0
    it = model.mbs.sys["dynamicSolver"].it
    return steps / wall, it.newtonStepsCount / steps


def main(argv: list[str]) -> None:
    n = int(argv[1]) if len(argv) > 1 else 8
    run(False, n, 200)  # warm-up (imports, first assembly)
    base, it0 = run(False, n)
    load, it1 = run(True, n)
    print(f"n_elements = {n}")
    print(f"no load:        {base:8.0f} steps/s  ({it0:.2f} Newton iterations/step)")
    print(f"electrostatics: {load:8.0f} steps/s  ({it1:.2f} Newton iterations/step)")
    print(f"load-path overhead (wall-time ratio): {base / load:.3f}  (target <= 1.2)")
    print(f"  per Newton iteration: {(base * it0) / (load * it1):.3f}  (the rest is extra iterations)")


if __name__ == "__main__":
    main(sys.argv)
