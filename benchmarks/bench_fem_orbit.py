"""Benchmark: the FEM periodic orbit by Newton-Krylov shooting (gyroval.fem.orbit) vs today's
transient at the same point, and the one-period map built once vs built per evaluation.

Default device (Table 1), v_ac = 1 V, 8 elements, 600 steps per period; the two check
points: 34 669.114 Hz on the ROM's unstable middle branch (ROM multiplier 1.00464) and
34 681.439 Hz on the stable lower branch next to the fold (0.9962). Both start from the ROM
orbit of that branch mapped onto the beam.

* orbit: the FEM's solver (``fem.orbit.solve_fem_orbit``: Newton-Krylov on ``FemPeriodMap``,
  products at the multiplier step, the central check only near |mu| = 1, the predicted
  extrema test) to residual <= 1e-8 and >= 4 multipliers (target: within 30 one-period
  integrations), the multipliers from the Newton steps' Arnoldi data, side by side with the
  engine's defaults (products at 1e-5, the check always, on failure a 16-step central Arnoldi
  run) and with a separate 16-step central-difference Arnoldi run (``"arnoldi"``, 32 periods
  more) after the same Newton iteration;
* transient: ``gyroval.fem.simulate`` from the same warm start, the report's settings
  (Aitken steady-state estimate, steady_rtol 1e-5), at most ``--max-periods`` (600, the
  report's default);
* reuse: 5 evaluations of one map vs 5 maps built and evaluated once each (the per-call build
  of fem.transient.simulate).

Ratios are measured side by side in this one run.

    python benchmarks/bench_fem_orbit.py [--elements 8] [--max-periods 600] [--skip-transient]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from gyroval.fem import FemPeriodMap, simulate
from gyroval.fem.orbit import SOLVER_SETTINGS, EXTREMA_TOL, rom_orbits_at, rom_state_of
from gyroval.rom.continuation.newton_krylov import newton_krylov_orbit
from gyroval.rom.model import GyroscopeROM
from gyroval.rom.params import DeviceParams

POINTS = ((34669.114, "rom-unstable"), (34681.439, "rom-lower"))


def _reuse(p: DeviceParams, f: float, n: int, z0: np.ndarray, k: int = 5) -> tuple[float, float]:
    m = FemPeriodMap(*p.replace(v_ac_v=1.0).parts, f, n_elements=n)
    t0 = time.perf_counter()
    z = z0
    for _ in range(k):
        z = m(z).state
    once = time.perf_counter() - t0
    t0 = time.perf_counter()
    z = z0
    for _ in range(k):
        z = FemPeriodMap(*p.replace(v_ac_v=1.0).parts, f, n_elements=n)(z).state
    per_call = time.perf_counter() - t0
    return once / k, per_call / k


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--elements", type=int, default=8)
    ap.add_argument("--max-periods", type=int, default=600)
    ap.add_argument("--skip-transient", action="store_true")
    a = ap.parse_args()
    p = DeviceParams()
    rom = GyroscopeROM(p)
    print(f"device: V_DC = {p.v_dc_v} V, Omega = {p.omega_rad_s} rad/s, Q = {p.quality_factor}; v_ac = 1 V, "
          f"{a.elements} elements, 600 steps per period")
    for f, start in POINTS:
        x = rom_orbits_at(rom, f, 1.0)[start]
        m = FemPeriodMap(*p.replace(v_ac_v=1.0).parts, f, n_elements=a.elements)
        z0 = m.vector_from_state(rom_state_of(rom, x))
        t0 = time.perf_counter()
        ref = newton_krylov_orbit(m, z0, tol=1e-8, max_periods=60, **(SOLVER_SETTINGS | {"multiplier_method": "arnoldi"}))
        wall_ref = time.perf_counter() - t0
        t0 = time.perf_counter()
        old = newton_krylov_orbit(m, z0, tol=1e-8, max_periods=60, extrema_tol=EXTREMA_TOL)
        wall_old = time.perf_counter() - t0
        t0 = time.perf_counter()
        res = newton_krylov_orbit(m, z0, tol=1e-8, max_periods=60, **SOLVER_SETTINGS)
        wall = time.perf_counter() - t0
        print(f"\n{f:.3f} Hz, start {start}: {res.outcome}, residual {res.residual:.2e} after "
              f"{res.newton_periods} one-period integrations ({res.newton_steps} Newton steps; residuals "
              + ", ".join(f"{r:.1e} ({k})" for r, k in zip(res.residuals, res.periods_at_step))
              + f" [residual (periods so far)]); +{res.multiplier_periods} "
              f"for the multipliers; {wall:.1f} s in all")
        print(f"  orbit: p in [{res.extrema[1]:.9f}, {res.extrema[0]:.9f}], q in [{res.extrema[3]:.9f}, "
              f"{res.extrema[2]:.9f}]; |multipliers| " + ", ".join(f"{abs(mu):.6f}" for mu in res.multipliers[:4])
              + f" -> {'stable' if res.stable else 'unstable'} (Ritz residuals <= "
              f"{max(res.ritz_residuals):.1e}, converged: {res.multipliers_converged})")
        print(f"  engine defaults (products 1e-5, check always): {old.outcome}, residual {old.residual:.2e}, "
              f"{old.periods_integrated} periods ({old.newton_periods} Newton + {old.multiplier_periods} multipliers, "
              f"{old.newton_steps} steps), {wall_old:.1f} s; |multipliers| "
              + ", ".join(f"{abs(mu):.6f}" for mu in old.multipliers[:4])
              + f"; ratio of periods {old.periods_integrated / res.periods_integrated:.2f}")
        print(f"  separate central Arnoldi: {ref.periods_integrated} periods in all ({ref.newton_periods} + "
              f"{ref.periods_integrated - ref.newton_periods}), {wall_ref:.1f} s; |multipliers| "
              + ", ".join(f"{abs(mu):.6f}" for mu in ref.multipliers[:4])
              + f"; ratio of periods {ref.periods_integrated / res.periods_integrated:.2f}, wall {wall_ref / wall:.2f}")
        once, per_call = _reuse(p, f, a.elements, z0)
        print(f"  one period: {once:.3f} s with the system built once, {per_call:.3f} s building it per call "
              f"(ratio {per_call / once:.2f})")
        if a.skip_transient:
            continue
        t0 = time.perf_counter()
        tr = simulate(*p.replace(v_ac_v=1.0).parts, f, n_elements=a.elements, initial=rom_state_of(rom, x),
                      max_periods=a.max_periods, steady_estimate="aitken")
        wt = time.perf_counter() - t0
        print(f"  transient: {tr.outcome} after {tr.periods} periods, {wt:.1f} s; q in [{tr.q_min:.9f}, "
              f"{tr.q_max:.9f}]; q_max - orbit q_max = {tr.q_max - res.extrema[2]:.2e}")
        print(f"  ratio transient / orbit: periods {tr.periods / res.periods_integrated:.1f}, "
              f"wall {wt / wall:.1f}")


if __name__ == "__main__":
    main()
