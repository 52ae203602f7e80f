"""Shared timing helper for the benchmarks (run as ``python benchmarks/<name>.py``)."""

import time


def timed(fn):
    """(fn(), wall seconds, CPU seconds of this process)."""
    w, c = time.perf_counter(), time.process_time()
    out = fn()
    return out, time.perf_counter() - w, time.process_time() - c
