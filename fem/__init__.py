"""Flexible multibody (exudyn) model of the beam + tip-body gyroscope (layer 2).

Imports ``rom.params`` and ``rom.modes`` only. See docs/fem-model.md.
"""
