"""Adapters to external tools: each translates gyroval's one model definition into another
tool's input (the ROM's generic continuation engine knows none of them).

* :mod:`.auto07p` - generic AUTO-07p bridge (bifpy) for periodically forced ODEs.
* :mod:`.gyroscope_auto` - the N-mode gyroscope ROM as an AUTO-07p system, its equations
  generated from the ROM's coefficient matrices.
"""
