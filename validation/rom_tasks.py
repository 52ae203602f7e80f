"""ROM runs as task functions (JSON in, JSON out), the counterparts of validation.fem_tasks."""

from __future__ import annotations

import math
import time

from gyroval.rom.model import GyroscopeROM
from gyroval.rom.params import DeviceParams
from gyroval.rom.simulate import SimulationOptions, simulate_steady

from .tasks import task_result

EXTREMA = ("p_max", "p_min", "q_max", "q_min")


@task_result(nullable=(*EXTREMA, "final_state"), required={"steady": EXTREMA})

def rom_transient(device: dict, freq_hz: float, v_ac_v: float, initial_state: list[float] | None,
                  max_periods: int, steady_rtol: float, min_periods: int = 20) -> dict:
    """One forced ROM transient (rom.simulate.simulate_steady) from ``initial_state`` = the ROM
    state (p, q, dp/dt_hat, dq/dt_hat) at a period start (None: the linear response);
    returns the extrema and the final state (the next sweep step's start). Steady state: the
    Aitken estimate with the first modes' free decay as its ratio floor, as the FEM's."""
    rom = GyroscopeROM(DeviceParams.from_dict(device))
    t0 = time.perf_counter()
    res = simulate_steady(rom, freq_hz, v_ac_v, x0=initial_state,
                          options=SimulationOptions(tol=steady_rtol, min_periods=min_periods,
                                                    max_periods=max_periods))
    fin = [float(x) for x in res.state]
    return {"outcome": res.outcome, "periods": res.periods,
            **{k: (float(getattr(res, k)) if math.isfinite(getattr(res, k)) else None)
               for k in ("p_max", "p_min", "q_max", "q_min")},
            "wall_s": time.perf_counter() - t0, "message": res.message,
            "final_state": fin if all(math.isfinite(x) for x in fin) else None}
