"""Benchmark: one drive period of the reduced solid (fem.solid.period_map) against one period of
the 8-element beam FEM (fem.period_map), side by side in this run, and the periodic orbit at a
check point: the solid by the preconditioned Newton-Krylov solver (fem.solid.orbit_solver,
what `gyroval orbit --model solid` runs), the solid by the plain engine (rom.continuation) from
the same start, and the 8-element beam (fem.orbit.periodic_orbit) from the same ROM branch.

Default device, V_DC = 10 V, Omega = 100 rad/s, v_ac = 1 V, 600 steps per period; the solid at
SolidSettings' defaults unless ``--mesh-size``, ``--order``, ``--grading``, ``--solid-modes``,
its basis from ``--cache-dir`` (fem.solid.basis_cache). Per-period cost: CPU seconds of this
process per period, best of ``--repeat`` runs of ``--periods`` periods each, beam and solid
interleaved. The orbits: from the ROM orbit ``--start`` at ``--freq-hz`` (default the check
point 34 669.114 Hz; the solid's start at equal mechanical detuning).

    python benchmarks/bench_solid_orbit.py [--cache-dir DIR] [--mesh-size 5e-6 --order 2 --grading 0 --solid-modes 2]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from gyroval.fem.orbit import periodic_orbit as beam_orbit
from gyroval.fem.period_map import FemPeriodMap
from gyroval.fem.states import RomState
from gyroval.rom.device import Device, OperatingPoint
from gyroval.fem.solid.dynamics import orbit, start_vector
from gyroval.fem.solid.orbit_solver import linear_monodromy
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
    d = SolidSettings()
    ap.add_argument("--mesh-size", type=float, default=d.mesh_size_m)
    ap.add_argument("--order", type=int, default=d.order)
    ap.add_argument("--grading", type=int, default=d.grading_levels)
    ap.add_argument("--solid-modes", type=int, default=d.solid_modes)
    ap.add_argument("--cache-dir", default=None)
    ap.add_argument("--periods", type=int, default=10)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--start", default="rom-unstable")
    ap.add_argument("--freq-hz", type=float, default=None)
    a = ap.parse_args()
    device, op = Device(), OperatingPoint(10.0, v_ac_v=1.0)
    settings = SolidSettings(mesh_size_m=a.mesh_size, order=a.order, grading_levels=a.grading,
                             solid_modes=a.solid_modes)
    model = SolidProtocolModel(device, settings, cache_dir=a.cache_dir)
    t0 = time.perf_counter()
    basis = model.basis
    build_s = time.perf_counter() - t0
    freq = a.freq_hz if a.freq_hz is not None else CHECK_HZ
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
    out = {"settings": settings.to_dict(), "basis_size": basis.size, "basis_s": round(build_s, 2),
           "basis_source": model.basis_outcome.source, "freq_hz": freq, "start": a.start,
           "beam_cpu_s_per_period": cb, "solid_cpu_s_per_period": cs, "ratio_solid_over_beam": cs / cb}
    m_lin = linear_monodromy(solid, device, op, model._static(op))
    for name, ml in (("solid_preconditioned", m_lin), ("solid_plain", None)):
        t0, c0 = time.perf_counter(), time.process_time()
        res = orbit(model._map(op, freq), zs, 1e-8, 60, ml)
        out[name] = {"outcome": res.outcome, "residual": res.residual, "residuals": list(res.residuals),
                     "periods_at_step": list(res.periods_at_step), "newton_periods": res.newton_periods,
                     "periods": res.periods_integrated, "multipliers_abs": [float(abs(m)) for m in res.multipliers[:4]],
                     "wall_s": time.perf_counter() - t0, "cpu_s": time.process_time() - c0}
    t0 = time.perf_counter()
    b = beam_orbit(device, op, freq, n_elements=8, start=a.start)
    out["beam_8_elements"] = {"outcome": b.outcome, "residual": b.residual, "periods": b.periods_integrated,
                              "newton_periods": b.newton_periods, "q_max": b.q_max,
                              "multipliers_abs": [float(abs(m)) for m in b.multipliers[:4]],
                              "wall_s": time.perf_counter() - t0}
    print(json.dumps(out, indent=1, default=lambda x: float(x) if isinstance(x, np.floating) else str(x)))


if __name__ == "__main__":
    main()
