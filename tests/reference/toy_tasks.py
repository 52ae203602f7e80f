"""Cheap task functions for the executor/cache tests (importable by worker processes)."""

import os
import time

from gyroval.validation.tasks.task import task_result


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


def die_once(x: float, marker_dir: str) -> dict:
    """Kills its own worker process (SIGKILL, as the OOM killer would) the first time it runs
    (no marker file yet), returns x^2 afterwards."""
    import signal

    marker = os.path.join(marker_dir, "died")
    if not os.path.exists(marker):
        open(marker, "w").close()
        os.kill(os.getpid(), signal.SIGKILL)
    return {"outcome": "ok", "value": x * x}


def die_always() -> dict:
    import signal

    os.kill(os.getpid(), signal.SIGKILL)
    return {"outcome": "ok"}


def out_of_memory_once(marker_dir: str) -> dict:
    """MemoryError the first time (no marker file yet), a result afterwards."""
    marker = os.path.join(marker_dir, "oom")
    if not os.path.exists(marker):
        open(marker, "w").close()
        raise MemoryError("cannot allocate 8 GiB")
    return {"outcome": "ok", "value": 1.0}


def sleep_and_record_pid(seconds: float, pid_dir: str, i: int) -> dict:
    """Writes this worker's pid to ``pid_dir/<i>.pid``, then sleeps."""
    with open(os.path.join(pid_dir, f"{i}.pid"), "w") as fh:
        fh.write(str(os.getpid()))
    time.sleep(seconds)
    return {"outcome": "ok", "value": float(i)}


def returns(result: dict) -> dict:
    """Returns ``result`` as given (to check result validation); no declared nulls."""
    return result


@task_result(nullable=("note",), required={"steady": ("amplitude",)})
def returns_declared(result: dict) -> dict:
    """Returns ``result``; declares ``note`` nullable and ``amplitude`` required when steady."""
    return result


def blas_threads() -> dict:
    """The BLAS thread counts this task runs with (numpy's and scipy's OpenBLAS, as threadpoolctl
    reads them from the libraries themselves) and whether scipy's library is among them."""
    from threadpoolctl import threadpool_info

    info = [d for d in threadpool_info() if d["user_api"] == "blas"]
    return {"outcome": "ok", "threads": [int(d["num_threads"]) for d in info], "libraries": len(info)}
