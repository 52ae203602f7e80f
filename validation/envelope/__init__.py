"""The trust map: ``settings`` (grid, mode counts, tolerance), ``points`` (the ROM and FEM tasks of a
grid point and its errors), ``run`` (the run and its outputs), ``metrics`` (envelope_metrics.json),
``rescore`` (the ROM side against a stored FEM reference), ``plots``."""
