"""`gyroval report`: the ROM against the exudyn model. ``run`` (the run order), ``settings``, one
module per section holding its computation, metrics and Markdown (``linear``, ``statics``,
``mesh``, ``frc``, ``folds``, ``sweeps``, ``rate``, ``mode_counts``, ``envelope``), ``metrics``
and ``page`` (the outputs), ``metrics_file`` (the file's schema) and ``rescore`` (the ROM side
recomputed against a stored FEM reference)."""
