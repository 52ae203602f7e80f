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
