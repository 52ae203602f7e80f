"""Scaled internal units of the exudyn model: micrometre, microsecond, nanogram.

With SI values the device's coordinates are ~1e-6 m and its forces ~1e-8 N, so
Newton residuals and tolerances sit near round-off and transients stall; in
(um, us, ng) coordinates are O(1..300), forces O(1e-2) uN, frequencies O(0.2)
rad/us. Derived units follow from the three base units:

    force    ng um / us^2 = 1e-6 N  (uN)
    pressure uN / um^2    = 1e6 Pa  (MPa)
    density  ng / um^3    = 1e6 kg/m^3
    inertia  ng um^2      = 1e-24 kg m^2
    eps0*V^2 (force; area/gap^2 is dimensionless) -> permittivity in uN/V^2

Voltages stay in volts. Every public function of ``fem`` takes and returns SI;
only ``fem.model`` internals use these units.
"""

from __future__ import annotations

#: SI value of one model unit, per physical dimension.
LENGTH_M = 1e-6
TIME_S = 1e-6
MASS_KG = 1e-12
FORCE_N = MASS_KG * LENGTH_M / TIME_S**2          # 1e-6
PRESSURE_PA = FORCE_N / LENGTH_M**2               # 1e6
DENSITY_KG_M3 = MASS_KG / LENGTH_M**3             # 1e6
INERTIA_KG_M2 = MASS_KG * LENGTH_M**2             # 1e-24
VELOCITY_M_S = LENGTH_M / TIME_S                  # 1
RATE_1_S = 1.0 / TIME_S                           # rad/s (or Hz) per rad/us (1/us)
PERMITTIVITY_F_M = FORCE_N                        # eps0 [F/m] * V^2 = N; model: uN/V^2
MASS_PER_LENGTH_KG_M = MASS_KG / LENGTH_M         # 1e-6
BENDING_STIFFNESS_N_M2 = FORCE_N * LENGTH_M**2    # 1e-18
STIFFNESS_N_M = FORCE_N / LENGTH_M                # 1

_SCALE = {
    "length": LENGTH_M, "time": TIME_S, "mass": MASS_KG, "force": FORCE_N,
    "pressure": PRESSURE_PA, "density": DENSITY_KG_M3, "inertia": INERTIA_KG_M2,
    "velocity": VELOCITY_M_S, "rate": RATE_1_S, "permittivity": PERMITTIVITY_F_M,
    "mass_per_length": MASS_PER_LENGTH_KG_M, "bending_stiffness": BENDING_STIFFNESS_N_M2,
    "stiffness": STIFFNESS_N_M, "area": LENGTH_M**2,
}


def to_model(value_si, dimension: str):
    """SI value (scalar or numpy array) -> model units. ``dimension``: a key of ``_SCALE``."""
    return value_si / _scale(dimension)


def to_si(value_model, dimension: str):
    """Model-unit value (scalar or numpy array) -> SI."""
    return value_model * _scale(dimension)


def _scale(dimension: str) -> float:
    try:
        return _SCALE[dimension]
    except KeyError:
        raise ValueError(f"unknown dimension '{dimension}' (known: {', '.join(sorted(_SCALE))})") from None
