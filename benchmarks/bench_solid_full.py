"""Benchmark: cost of the full 3D solid (fem/solid/full.py) against the beam FEM's modal
analysis (8 ANCF elements, ``gyroval.fem.modes`` at V = 0) measured in the same run.

For each order p (default device, maxh 5 um, 3 grading layers): DOFs, CPU seconds of the
mesh + assembly + factorisation, of the first four modes, of the static pull-in (the n_t
trace solves of the patch condensation included), each as a ratio to the beam FEM's modal
analysis. CPU time of this process (the machine is shared), NGSolve on one thread.

    python benchmarks/bench_solid_full.py [--orders 2 3 4]
"""

from __future__ import annotations

import argparse
import os
import sys

sys.path.insert(0, os.path.dirname(__file__))

from timing import timed  # noqa: E402

from gyroval import fem  # noqa: E402
from gyroval.rom.device import Device, OperatingPoint  # noqa: E402
from gyroval.rom.params import DeviceParams  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--orders", type=int, nargs="+", default=[2, 3, 4])
    args = ap.parse_args()
    import ngsolve as ng
    from gyroval.fem.solid.full import SolidFE
    from gyroval.fem.solid.settings import SolidSettings
    ng.SetNumThreads(1)
    _, _, beam_cpu = timed(lambda: fem.modes(*DeviceParams(v_dc_v=0.0).parts, n_elements=8, n_modes=4))
    print(f"beam FEM modes (8 elements): {beam_cpu:.3f} s CPU (the unit of the ratios)")
    print("p  ndof     build  ratio   modes  ratio   pull-in  ratio")
    for p in args.orders:
        fe, _, t_build = timed(lambda: SolidFE(Device(), SolidSettings(order=p, grading_levels=3,
                                                                       mesh_size_m=5e-6)))
        _, _, t_modes = timed(lambda: fe.modes(4))
        _, _, t_pi = timed(lambda: fe.pull_in(OperatingPoint(1.0)))
        print(f"{p}  {fe.fes.ndof:7d}  {t_build:6.1f}  {t_build / beam_cpu:6.0f}  {t_modes:6.1f}  "
              f"{t_modes / beam_cpu:5.0f}  {t_pi:7.1f}  {t_pi / beam_cpu:6.0f}")


if __name__ == "__main__":
    main()
