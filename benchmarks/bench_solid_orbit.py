"""Benchmark: one drive period of the reduced solid (fem.solid.period_map) against one period of
the 8-element beam FEM (fem.period_map), side by side in this run, and a solid periodic orbit
at a check point (Newton-Krylov on the solid's map: periods to residual <= 1e-8).

Default device, V_DC = 10 V, Omega = 100 rad/s, v_ac = 1 V, 600 steps per period; the solid
with ``--mesh-size``, ``--order``, ``--solid-modes`` (grading as SolidSettings). Per-period
cost: CPU seconds of this process per period, best of ``--repeat`` runs of ``--periods``
periods each, beam and solid interleaved. The orbit: from the ROM orbit ``--start`` at equal
detuning mapped onto the solid, at ``--freq-hz`` (default: the check point 34 669.114 Hz
shifted by the solid's drive-frequency offset from the ROM, so the branch exists).

    python benchmarks/bench_solid_orbit.py [--mesh-size 5e-6] [--order 2] [--solid-modes 2]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from gyroval.fem.period_map import FemPeriodMap
from gyroval.fem.states import RomState
from gyroval.rom.device import Device, OperatingPoint
from gyroval.rom.interface import RomModel
from gyroval.fem.solid.dynamics import orbit, start_vector
from gyroval.fem.solid.protocol_model import SolidProtocolModel
from gyroval.fem.solid.settings import SolidSettings

CHECK_HZ = 34669.114


def per_period(fmap, z0, periods: int, repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        z, c = z0, time.process_time()
        for _ in range(periods):
            z = fmap(z).state
        best = min(best, (time.process_time() - c) / periods)
    return best


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--mesh-size", type=float, default=5e-6)
    ap.add_argument("--order", type=int, default=2)
    ap.add_argument("--grading", type=int, default=0)
    ap.add_argument("--solid-modes", type=int, default=2)
    ap.add_argument("--periods", type=int, default=10)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--start", default="rom-unstable")
    ap.add_argument("--freq-hz", type=float, default=None)
    a = ap.parse_args()
    device, op = Device(), OperatingPoint(10.0, v_ac_v=1.0)
    settings = SolidSettings(mesh_size_m=a.mesh_size, order=a.order, grading_levels=a.grading,
                             solid_modes=a.solid_modes)
    model = SolidProtocolModel(device, settings)
    t0 = time.perf_counter()
    basis = model.basis
    build_s = time.perf_counter() - t0
    shift = model.frequencies(op).drive_hz - RomModel(device).frequencies(op).drive_hz
    freq = a.freq_hz if a.freq_hz is not None else CHECK_HZ + shift
    beam = FemPeriodMap(device, op, freq, n_elements=8, steps_per_period=600)
    zb = beam.vector_from_state(RomState(0.01, 0.01))
    solid = model._map(op, freq)
    state, _, _ = model._start(op, freq, a.start, None)
    zs = start_vector(solid, state)
    costs = {"beam": [], "solid": []}
    for _ in range(a.repeat):   # interleaved
        costs["beam"].append(per_period(beam, zb, a.periods, 1))
        costs["solid"].append(per_period(solid, zs, a.periods, 1))
    cb, cs = min(costs["beam"]), min(costs["solid"])
    t0, c0 = time.perf_counter(), time.process_time()
    res = orbit(model._map(op, freq), zs, 1e-8, 60)
    at = next((k for r, k in zip(res.residuals, res.periods_at_step) if r <= 1e-8), None)
    out = {"settings": settings.to_dict(), "basis_size": basis.size, "basis_build_s": round(build_s, 2),
           "freq_hz": freq, "start": a.start, "beam_cpu_s_per_period": cb, "solid_cpu_s_per_period": cs,
           "ratio_solid_over_beam": cs / cb, "orbit_outcome": res.outcome, "orbit_residual": res.residual,
           "orbit_residuals": list(res.residuals), "orbit_periods_at_step": list(res.periods_at_step),
           "periods_to_1e-8": at, "orbit_newton_periods": res.newton_periods,
           "orbit_multipliers_abs": [float(abs(m)) for m in res.multipliers[:4]],
           "orbit_wall_s": time.perf_counter() - t0, "orbit_cpu_s": time.process_time() - c0}
    print(json.dumps(out, indent=1, default=lambda x: float(x) if isinstance(x, np.floating) else str(x)))


if __name__ == "__main__":
    main()
