"""Cheap task functions for the executor/cache tests (importable by worker processes)."""

import os
import time


def square(x: float, delay_s: float = 0.0, marker_dir: str = "") -> dict:
    """x^2 after an optional delay; leaves a marker file per execution when asked."""
    if marker_dir:
        with open(os.path.join(marker_dir, f"ran-{x}-{os.getpid()}-{time.time_ns()}"), "w"):
            pass
    time.sleep(delay_s)
    return {"outcome": "ok", "value": x * x}


def explode(x: float) -> dict:
    raise RuntimeError(f"solver diverged at x = {x}")


def duffing_step(freq: float, state: list | None, zeta: float, alpha: float, force: float,
                 periods: int = 400, tol: float = 1e-6) -> dict:
    """Forced Duffing x'' + 2 zeta x' + x + alpha x^3 = F cos(freq t) from ``state`` (x, x') at a
    period start (None: rest), in chunks of 10 periods (LSODA) until the stroboscopic state
    moves less than ``tol`` per period: the step of a sweep test (validation.sweep), q = x."""
    import numpy as np
    from scipy.integrate import odeint

    def rhs(y, t):
        return [y[1], -2 * zeta * y[1] - y[0] - alpha * y[0] ** 3 + force * np.cos(freq * t)]

    T = 2 * np.pi / freq
    y = np.zeros(2) if state is None else np.array(state, dtype=float)
    done, moved = 0, np.inf
    while done < periods and moved >= tol:
        ys = odeint(rhs, y, T * np.arange(11), rtol=1e-10, atol=1e-12, mxstep=100000)
        moved = float(np.max(np.abs(ys[-1] - ys[-2])))
        y0, y = ys[-2], ys[-1]
        done += 10
    x = odeint(rhs, y0, np.linspace(0.0, T, 201), rtol=1e-10, atol=1e-12)[:, 0]
    return {"outcome": "steady" if moved < tol else "not-converged", "periods": done,
            "q_max": float(x.max()), "q_min": float(x.min()), "final_state": [float(v) for v in y]}
