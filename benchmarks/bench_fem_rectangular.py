"""Benchmark: cost of the rectangular-beam correction (fem.anisotropic) per time step.

The same free transient (Omega = 100 rad/s, V_DC = 10 V, 600 steps per period, kicked from the
straight beam, production settings + JacobianRefresh) on the square default beam and on a/b =
1.05 (the drive-plane correction's Python user functions run at every Newton residual); CPU
time of this process, runs interleaved, best of N; printed: steps/s and the ratio.

    python benchmarks/bench_fem_rectangular.py [--repeat 3] [--elements 2 4 8] [--steps 3000]
"""

from __future__ import annotations

import argparse
import time

from gyroval import fem as an
from gyroval.fem.model import build_model
from gyroval.rom.params import DeviceParams


def run(ratio: float, n_elements: int, steps: int) -> float:
    """CPU seconds of ``steps`` time steps."""
    p = DeviceParams(beam_width_m=5e-6 * ratio)
    model = build_model(*p.replace(v_ac_v=0.0).parts, n_elements=n_elements)
    an.set_initial_from_rom(model, an.RomState(0.0, 0.0, 1e3, 1e3))
    ss = an.dynamic_settings(n_elements, 1e6 / 35180.0 / an.STEPS_PER_PERIOD, steps)
    an.install_jacobian_refresh(model)
    t0 = time.process_time()
    with an.Quiet():
        model.mbs.SolveDynamic(ss)
    return time.process_time() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--elements", type=int, nargs="*", default=[2, 4, 8])
    a = ap.parse_args()
    run(1.05, 2, 100)  # warm-up
    print("elements  square steps/s  a/b=1.05 steps/s  ratio (CPU, best of %d)" % a.repeat)
    for n in a.elements:
        sq, rect = [], []
        for _ in range(a.repeat):
            sq.append(run(1.0, n, a.steps))
            rect.append(run(1.05, n, a.steps))
        print(f"{n:8d}  {a.steps / min(sq):14.0f}  {a.steps / min(rect):16.0f}  {min(rect) / min(sq):.2f}")


if __name__ == "__main__":
    main()
