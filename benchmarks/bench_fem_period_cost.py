"""Benchmark: where one drive period of the FEM's one-period map goes (8 elements, 600 steps),
against the bare exudyn integration of the same mesh, in the same run.

Configurations (CPU seconds of this process per period, best of ``--repeat`` interleaved
rounds of 3 periods, from the stable 1 V orbit's neighbourhood at 34 681.439 Hz):

* ``map``: FemPeriodMap.__call__ (the solver, the electrostatic connector, the Python
  orientation constraint and its Jacobian, the post-step monitor: base-frame p, q, CoM,
  per-period extrema, pull-in test, the Jacobian refresh rule, the period-end state);
* ``solver + electrostatics``: the same system and settings, post-step = the refresh rule only;
* ``bare``: the same mesh and settings without the electrostatic connector, post-step = the
  refresh rule only (the reference: ratio 1);
* ``profile``: cProfile of 10 map periods (shares of exudyn's SolveSystem itself and of the
  Python functions it calls back).

    python benchmarks/bench_fem_period_cost.py [--elements 8] [--repeat 6]
"""

from __future__ import annotations

import argparse
import cProfile
import io
import os
import pstats
import time

import exudyn as exu

from gyroval.fem.model import FemOptions, build_model
from gyroval.fem.orbit import rom_orbits_at, rom_state_of
from gyroval.fem.period_map import FemPeriodMap
from gyroval.fem.settings import JacobianRefresh, Quiet
from gyroval.rom.model import GyroscopeROM
from gyroval.rom.params import DeviceParams

F = 34681.439


def _refresh_only_period(m: FemPeriodMap, z) -> None:
    """One period of m's system from z with the refresh rule as the only post-step function."""
    rule = JacobianRefresh()
    mbs = m.model.mbs

    def post(mbs_, t):
        rule(mbs_)
        return True

    mbs.SetPostStepUserFunction(post)
    q0, v0, w0 = m.unpack(z)
    sd = mbs.systemData
    sd.SetODE2Coordinates(list(q0), exu.ConfigurationType.Initial)
    sd.SetODE2Coordinates_t(list(v0), exu.ConfigurationType.Initial)
    sd.SetODE2Coordinates_tt(list(w0), exu.ConfigurationType.Initial)
    ti = m.settings.timeIntegration
    ti.numberOfSteps = m.steps_per_period
    ti.endTime = ti.numberOfSteps * m.h
    with Quiet():
        m.solver.SolveSystem(mbs, m.settings)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--elements", type=int, default=8)
    ap.add_argument("--repeat", type=int, default=6)
    a = ap.parse_args()
    p = DeviceParams()
    rom = GyroscopeROM(p)
    full = FemPeriodMap(*p.replace(v_ac_v=1.0).parts, F, n_elements=a.elements)
    z = full.vector_from_state(rom_state_of(rom, rom_orbits_at(rom, F, 1.0)["rom-lower"]))
    solver = FemPeriodMap(*p.replace(v_ac_v=1.0).parts, F, n_elements=a.elements)
    bare = FemPeriodMap(*p.replace(v_ac_v=1.0).parts, F, n_elements=a.elements)
    bare.model = build_model(*p.replace(v_ac_v=1.0).parts, FemOptions(n_elements=a.elements,
                                                                      drive_freq_hz=bare.excitation_hz,
                                                                      electrostatics=False))
    bare.solver = exu.MainSolverImplicitSecondOrder()
    bare.model.mbs.sys["dynamicSolver"] = bare.solver
    configs = {"map": lambda: full(z), "solver + electrostatics": lambda: _refresh_only_period(solver, z),
               "bare": lambda: _refresh_only_period(bare, z)}
    best = dict.fromkeys(configs, float("inf"))
    for _ in range(a.repeat):
        for name, fn in configs.items():
            t0 = time.process_time()
            for _ in range(3):
                fn()
            best[name] = min(best[name], (time.process_time() - t0) / 3)
    print(f"{a.elements} elements, 600 steps per period; load average {os.getloadavg()[0]:.1f} "
          f"on {os.cpu_count()} cores")
    for name, v in best.items():
        print(f"  {name:26s} {v:.4f} CPU s per period, ratio to bare {v / best['bare']:.3f}")
    pr = cProfile.Profile()
    pr.enable()
    for _ in range(10):
        full(z)
    pr.disable()
    st = pstats.Stats(pr, stream=io.StringIO())
    total = st.total_tt
    rows = sorted(((v[2], f"{k[0].rsplit('/', 1)[-1]}:{k[2]}") for k, v in st.stats.items()), reverse=True)[:8]
    print("  profile (10 periods; own time, share of the total under cProfile):")
    for tt, name in rows:
        print(f"    {tt / total:6.1%}  {name}")


if __name__ == "__main__":
    main()
