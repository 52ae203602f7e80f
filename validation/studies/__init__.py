"""Studies over many runs: ROM accuracy against mode count (``mode_study``)."""
