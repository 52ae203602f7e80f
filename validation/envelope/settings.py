"""The trust map's settings: the (V_DC, v_ac, Omega) grid, the mode counts, the tolerance and the
FEM's discretisation, and the outcomes a grid point can have."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gyroval.rom.errors import UsageError
from gyroval.rom.params import DeviceParams
from gyroval.validation.models import rom_pullin_voltage_v
from gyroval.validation.ranges import ELEMENTS, FRC_MAX_SPAN, MODES, REFINE_BUDGET, TOLERANCE


OUTCOMES = ("ok", "dynamic-pull-in", "no-equilibrium", "failed")


def parse_resolution(text: str) -> tuple[float, float]:
    """"1V,10%" -> (1.0 V, 0.10): the contour's resolution in V_DC and in v_ac (a ratio 1 + x)."""
    try:
        v, a = (t.strip() for t in text.split(","))
        if not (v.upper().endswith("V") and a.endswith("%")):
            raise ValueError
        return float(v[:-1]), float(a[:-1]) / 100.0
    except ValueError:
        raise UsageError(f"--resolution = {text!r}: give '<V_DC step>V,<v_ac step>%', e.g. '1V,10%'") from None


@dataclass(frozen=True)
class EnvelopeSettings:
    """The grid (V, V, rad/s), mode counts, tolerance and the FEM's discretisation."""

    vdcs: tuple[float, ...]
    vacs: tuple[float, ...]
    omegas: tuple[float, ...]
    modes: tuple[int, ...] = (1, 3)
    tolerance: float = 1e-3
    elements: int = 8
    # None: by the mesh, the report's settings: <= 4 elements (or the solid) 300 steps and orbit
    # tolerance 5e-8 (the period map's noise floor there), else 600 steps and 1e-8
    # (validation.report.settings)
    steps_per_period: int | None = None
    orbit_tol: float | None = None
    orbit_max_periods: int = 60
    # the reference model: "fem" (the beam FEM at `elements`) or "solid" (the reduced 3D solid at
    # these settings, fem.solid.settings.SolidSettings; order 2 on the graded 5 um mesh: first-
    # frequency mesh error 8.8e-5, docs/solid-model.md)
    model: str = "fem"
    solid_mesh_size_m: float = 5e-6
    solid_order: int = 2
    solid_grading_levels: int = 3
    solid_modes: int = 2
    # the FRC's widest window (validation.envelope.capture): detuning from the linear resonance
    frc_max_span: float = 0.36
    # the contour's refinement (validation.envelope.refine): at most `refine_budget` new points,
    # until the tolerance contour is bracketed to `resolution_v` in V_DC and a ratio 1 +
    # `resolution_vac` in v_ac
    refine_budget: int = 80
    resolution_v: float = 1.0
    resolution_vac: float = 0.10

    def __post_init__(self) -> None:
        coarse = self.elements <= 4 or self.model == "solid"   # the solid's orbits: the report's 300 steps
        if self.steps_per_period is None:
            object.__setattr__(self, "steps_per_period", 300 if coarse else 600)
        if self.orbit_tol is None:
            object.__setattr__(self, "orbit_tol", 5e-8 if coarse else 1e-8)
        def bad(option: str, value, text: str) -> UsageError:
            return UsageError(f"{option} = {value}: {text}")

        for option, vals in (("--vdc", self.vdcs), ("--vac", self.vacs), ("--omega", self.omegas)):
            if not vals or not all(isinstance(v, (int, float)) and math.isfinite(v) for v in vals):
                raise bad(option, list(vals), "give finite values")
            if len(set(vals)) != len(vals):
                raise bad(option, list(vals), "each value at most once")
        if min(self.vdcs) < 0:
            raise bad("--vdc", min(self.vdcs), "must be >= 0 V")
        if min(self.vacs) <= 0:
            raise bad("--vac", min(self.vacs), "must be > 0 V")
        if not self.modes or not all(MODES.contains(n) for n in self.modes) or len(set(self.modes)) != len(self.modes):
            raise bad("--modes", list(self.modes), f"each an integer in {MODES.text()}, at most once")
        if not TOLERANCE.contains(self.tolerance):
            raise bad("--tolerance", self.tolerance, f"must be in {TOLERANCE.text()}")
        if not ELEMENTS.contains(self.elements):
            raise bad("--elements", self.elements, f"allowed {ELEMENTS.text()}")
        if not (isinstance(self.refine_budget, int) and REFINE_BUDGET.contains(self.refine_budget)):
            raise bad("--budget", self.refine_budget, f"must be an integer number of points in {REFINE_BUDGET.text()}")
        if not (math.isfinite(self.resolution_v) and self.resolution_v > 0
                and math.isfinite(self.resolution_vac) and 0 < self.resolution_vac <= 1):
            raise bad("--resolution", f"{self.resolution_v:g}V,{100 * self.resolution_vac:g}%",
                      "V_DC step > 0 V and v_ac step in (0, 100] %")
        if not FRC_MAX_SPAN.contains(self.frc_max_span):
            raise bad("--frc-max-span", self.frc_max_span, f"must be in {FRC_MAX_SPAN.text()}")
        if self.model not in ("fem", "solid"):
            raise bad("--model", self.model, "allowed fem, solid")
        if self.model == "solid":
            if self.solid_modes < 2:
                raise bad("--solid-modes", self.solid_modes, "must be >= 2 (the orbits start on the first sense "
                          "and drive clamped modes)")
            from gyroval.fem.solid.settings import SolidSettings   # its checks name the field and range

            SolidSettings(mesh_size_m=self.solid_mesh_size_m, order=self.solid_order, solid_modes=self.solid_modes,
                          grading_levels=self.solid_grading_levels)


def default_settings(params: DeviceParams, **changes) -> EnvelopeSettings:
    """V_DC 0 .. 90 % of the single-mode ROM's static pull-in (6 values), v_ac 0.05 .. 2 V
    (6 logarithmic), the device's Omega, N = 1 and 3, tolerance 1e-3, 8 elements, the contour
    refined to 1 V and 10 % within 80 new points."""
    v_pi = rom_pullin_voltage_v(params)
    base = {"vdcs": tuple(round(float(v), 3) for v in np.linspace(0.0, 0.9 * v_pi, 6)),
            "vacs": tuple(float(f"{v:.3g}") for v in np.geomspace(0.05, 2.0, 6)),
            "omegas": (params.omega_rad_s,)}
    base.update({k: tuple(v) if isinstance(v, list) else v for k, v in changes.items() if v is not None})
    return EnvelopeSettings(**base)
