"""Scoring a ROM against a FEM: the check points (``points``), the errors (``errors``), the fold
fits (``folds``), the ROM orbit re-solved from a stored state (``rom_orbits``) and the one metric
constructor (``metric``)."""
