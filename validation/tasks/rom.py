"""ROM runs as task functions (JSON in, JSON out), the counterparts of validation.tasks.fem:
each builds the ROM behind the model protocol (validation.models.task_model) and calls it."""

from __future__ import annotations

import math

from gyroval.validation.models import EXTREMA, task_model
from gyroval.validation.tasks.task import task_result



@task_result(nullable=(*EXTREMA, "final_state"), required={"steady": EXTREMA})
def rom_transient(device: dict, freq_hz: float, v_ac_v: float, initial_state: list[float] | None,
                  max_periods: int, steady_rtol: float, min_periods: int = 20) -> dict:
    """One forced ROM transient (the model's transient, rom.simulate) from ``initial_state`` =
    the ROM state (p, q, dp/dt_hat, dq/dt_hat) at a period start (None: the linear response);
    returns the extrema and the final state (the next sweep step's start). Steady state: the
    Aitken estimate with the first modes' free decay as its ratio floor, as the FEM's."""
    model, op = task_model("rom", device)
    res = model.transient(op.replace(v_ac_v=v_ac_v), freq_hz, start="linear", max_periods=max_periods,
                          initial=initial_state, min_periods=min_periods, steady_rtol=steady_rtol)
    fin = [float(x) for x in res.final_state]
    return {"outcome": res.outcome.value, "periods": res.periods,
            **{k: (float(getattr(res, k)) if math.isfinite(getattr(res, k)) else None) for k in EXTREMA},
            "wall_s": res.wall_s, "message": res.message,
            "final_state": fin if all(math.isfinite(x) for x in fin) else None}
