"""Benchmark: FEM time-integration speed (steps/s) and the electrostatic load-path overhead.

1. Load-path overhead: the same free transient (8 elements, Omega = 100 rad/s, 600 steps
   per period, 4000 steps, kicked from the straight beam) with and without the
   electrostatic connector (symbolic user function, evaluated in C++); ratio of the CPU
   times (target <= 1.2). Both runs use the production settings (``dynamic_settings`` +
   the ``JacobianRefresh`` rule, as ``simulate`` does) and are repeated interleaved; printed
   are the ratio of the fastest runs and the median of the paired (consecutive) ratios (the
   machine is shared: CPU time of this process, best of N, is the least disturbed figure;
   single ratios scatter by +-0.1 under load).
2. Speed vs mesh: steps/s, Newton iterations per step, Jacobians, and CPU time per drive
   period at the default 600 steps per period, with electrostatics, for 2..32 elements.

    python benchmarks/bench_fem_steps.py [--repeat 3] [--elements 2 4 8 16 32] [--steps 4000]
"""

from __future__ import annotations

import argparse
import time

from gyroval import fem as an
from gyroval.fem.model import build_model
from gyroval.rom.params import DeviceParams


def run(electrostatics: bool, n_elements: int = 8, steps: int = 4000,
        omega_rad_s: float = DeviceParams().omega_rad_s) -> dict:
    p = DeviceParams(v_ac_v=0.1, omega_rad_s=omega_rad_s)
    model = build_model(*p.parts, n_elements=n_elements, electrostatics=electrostatics, drive_freq_hz=34850.0)
    an.set_initial_from_rom(model, an.RomState(0.0, 0.0, 1e3, 1e3))
    h = 1e6 / 35180.0 / an.STEPS_PER_PERIOD  # us
    ss = an.dynamic_settings(n_elements, h, steps)
    an.install_jacobian_refresh(model)
    t0, w0 = time.process_time(), time.perf_counter()
    model.mbs.SolveDynamic(ss)
    cpu, wall = time.process_time() - t0, time.perf_counter() - w0
    it = model.mbs.sys["dynamicSolver"].it
    return {"cpu_s": cpu, "wall_s": wall, "steps_per_s": steps / cpu,
            "it_per_step": it.newtonStepsCount / steps, "jacobians": it.newtonJacobiCount}


def best(results: list[dict]) -> dict:
    return min(results, key=lambda r: r["cpu_s"])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--steps", type=int, default=4000)
    ap.add_argument("--elements", type=int, nargs="*", default=[2, 4, 8, 16, 32])
    ap.add_argument("--omega", type=float, default=DeviceParams().omega_rad_s,
                    help="base spin, rad/s (default: the device's)")
    a = ap.parse_args()
    run(False, 8, 200)  # warm-up (imports, first assembly)

    base, load = [], []
    for _ in range(a.repeat):
        base.append(run(False, 8, a.steps, a.omega))
        load.append(run(True, 8, a.steps, a.omega))
    b, l = best(base), best(load)
    print(f"load-path overhead, 8 elements, {a.steps} steps, best of {a.repeat} (CPU time):")
    print(f"  no load:        {b['steps_per_s']:7.0f} steps/s  ({b['it_per_step']:.2f} Newton it/step, "
          f"{b['jacobians']} Jacobians)")
    print(f"  electrostatics: {l['steps_per_s']:7.0f} steps/s  ({l['it_per_step']:.2f} Newton it/step, "
          f"{l['jacobians']} Jacobians)")
    paired = sorted(x["cpu_s"] / y["cpu_s"] for x, y in zip(load, base))
    print(f"  load-path overhead (CPU-time ratio of the best runs): {l['cpu_s'] / b['cpu_s']:.3f}  (target <= 1.2)")
    print(f"    median of the {len(paired)} paired ratios: {paired[len(paired) // 2]:.3f}  "
          f"(range {paired[0]:.3f} .. {paired[-1]:.3f})")
    print(f"    per Newton iteration: {(l['cpu_s'] / l['it_per_step']) / (b['cpu_s'] / b['it_per_step']):.3f}")

    print(f"\nspeed vs mesh (electrostatics, {an.STEPS_PER_PERIOD} steps/period, best of {a.repeat}):")
    print(" elements  steps/s  it/step  Jacobians  CPU s/period")
    for n in a.elements:
        r = best([run(True, n, a.steps, a.omega) for _ in range(a.repeat)])
        print(f" {n:8d} {r['steps_per_s']:8.0f} {r['it_per_step']:8.2f} {r['jacobians']:10d} "
              f"{an.STEPS_PER_PERIOD / r['steps_per_s']:12.4f}")


if __name__ == "__main__":
    main()
