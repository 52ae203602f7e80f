"""What `gyroval report` computes: :class:`ReportSettings` (the full run and the quick one), each
field's range checked with the report option that sets it. Definitions: docs/validation.md."""

from __future__ import annotations

import math
from dataclasses import dataclass

from gyroval.rom.errors import UsageError
from gyroval.validation.ranges import (
    CHECK_POINTS, ELEMENTS, FEM_CHECK_RATES, PERIODS, STEPS_PER_PERIOD, SWEEP_HZ, TOLERANCE)


#: the FEM fold solves (ReportSettings.fold_method)
FOLD_METHODS = ("direct", "continuation")


@dataclass(frozen=True)
class ReportSettings:
    """What the report computes. Defaults: the full run (<= 10 min on 2 cores)."""

    vacs: tuple[float, ...] = (0.1, 1.0)
    points: int = 10                  # FRC check points per curve spread by arclength (+ fold extras)
    elements: int = 8
    steps_per_period: int = 600
    # a stable plain transient stops once its Aitken estimate of the change still to come is below
    # this (of the orbit amplitude) in 5 periods in a row: a tenth of the 1e-4 within which it must
    # end on the orbit (validation.report.transients.ON_ORBIT_REL); with complex leading multipliers the
    # extrema approach the orbit in beats, and a looser threshold can be met at a beat's node far
    # from it (the upper bistable point, 3e-5: after 45 periods, 6.8e-4 away)
    steady_rtol: float = 1e-5
    # cost cap per FEM transient (the independent check at the TRANSIENT_ROLES points)
    max_periods: int = 600
    # FEM periodic orbits (validation.tasks.fem.fem_orbit): relative residual ||P(z) - z|| / ||z||
    # and the Newton budget in one-period integrations
    orbit_tol: float = 1e-8
    orbit_max_periods: int = 60
    # FEM folds on the one-period map beside the orbit-fit ones (--no-fold-continuation leaves them
    # out; they run in parallel with the orbit tasks), by ``fold_method`` (--fold-method): "direct"
    # (fem.fold_direct, orbits on the branch parameterised by the slow Floquet direction) or
    # "continuation" (fem.frc.fem_fold, the driver's fold event in a short Newton-Picard
    # continuation: the reference, ~3x the periods)
    fold_continuation: bool = True
    fold_method: str = "direct"
    unstable_min_periods: int = 300   # FEM started on an unstable ROM orbit runs at least this long
    # ... and up to this long when the ROM's multiplier says it can leave in time: its departure
    # to 2e-2, ln(66.7)/ln(mu) (docs/validation.md, "Plain transients")
    unstable_max_periods: int = 2000
    # the unstable point's transient starts on the ROM orbit moved along its unstable Floquet
    # direction so that the q amplitude is this much larger (relative; rom.unstable_start), so it
    # leaves in fewer periods; 0: on the ROM orbit itself (the FEM-ROM mismatch, ~3e-4, seeds it)
    unstable_kick_rel: float = 3e-3
    # True: the unstable point's transient runs on to settle on a branch, ln(1000)/ln(mu) + 500
    # periods within unstable_max_periods (--unstable-settle)
    unstable_settle: bool = False
    static_vdcs: tuple[float, ...] = (0.0, 5.0, 10.0, 20.0, 30.0)
    modes_vdcs: tuple[float, ...] = (0.0, 5.0, 10.0, 20.0)
    convergence_elements: tuple[int, ...] = (2, 4, 8, 16)
    ringdown: bool = True             # FEM gyroscopic frequencies at the device's Omega
    quick: bool = False
    # FEM (and ROM) stepwise sweeps up and down through the bistable band (--sweep): jumps vs
    # the ROM folds. The sweep's own mesh and step: 4 elements (mesh error 1.6e-6, 0.06 Hz),
    # 300 steps per period (period error corrected in the excitation); the jump is bisected to
    # sweep_refine_hz; each step runs to the Aitken estimate sweep_rtol or sweep_max_periods
    sweep: bool = False
    sweep_vac: float | None = None    # default: the largest v_ac whose ROM curve folds
    sweep_step_hz: float = 5.0
    sweep_refine_hz: float = 0.5
    sweep_margin_hz: float = 25.0     # grid from fold_low - margin to fold_high + margin
    sweep_elements: int = 4
    sweep_steps_per_period: int = 300
    sweep_max_periods: int = 1000
    sweep_rtol: float = 1e-4
    # the rate response against FEM periodic orbits (--rate; off by default): per v_ac the ROM's
    # continuation in Omega over 0..rate_omega_max_rad_s at the drive resonance, FEM orbits at
    # rate_points of its rates on the report's mesh, steps and orbit tolerance (validation.report.rate)
    rate: bool = False
    rate_points: int = 3
    rate_omega_max_rad_s: float = 100.0
    # the model-form section (validation.report.solid): the reduced 3D solid at this mesh size,
    # order, grading and clamped-mode count (fem.solid.settings.SolidSettings; mesh error 1.2e-5
    # in the first frequencies, docs/solid-model.md) and steps per period; its orbits at the
    # check points of the largest v_ac (solid_orbits)
    solid: bool = True
    solid_orbits: bool = True
    solid_mesh_size_m: float = 5e-6
    solid_order: int = 3
    solid_grading_levels: int = 3
    solid_modes: int = 2
    solid_steps_per_period: int = 300
    # the solid's reduced basis read from (or built into) the user's basis cache
    # (fem.solid.basis_cache: keyed by device, settings and NGSolve version, checksummed); both
    # solid tasks then compute on the same basis (Netgen's graded meshes differ between builds
    # within the discretisation error)
    solid_basis_cache: bool = True
    # the verdict's relative tolerance (validation.report.verdict; as the envelope's)
    tolerance: float = 1e-3

    def __post_init__(self) -> None:
        # each message names the field and its `gyroval report` option (a UsageError: exit 2)
        def bad(name: str, text: str) -> UsageError:
            opt = _OPTION.get(name)
            return UsageError(f"{name} = {getattr(self, name)!r}: {text}{f' (option {opt})' if opt else ''}")

        if not CHECK_POINTS.contains(self.points):
            raise bad("points", f"must be >= {CHECK_POINTS.lo}")
        if not ELEMENTS.contains(self.elements):
            raise bad("elements", f"must be in {ELEMENTS.text()}")
        if not self.vacs:
            raise bad("vacs", "give at least one drive amplitude")
        if not all(isinstance(v, (int, float)) and math.isfinite(v) and v > 0 for v in self.vacs):
            raise bad("vacs", "each drive amplitude must be a finite voltage > 0")
        if not STEPS_PER_PERIOD.contains(self.steps_per_period):
            raise bad("steps_per_period", f"must be >= {STEPS_PER_PERIOD.lo}")
        if not (math.isfinite(self.orbit_tol) and 0 < self.orbit_tol < 1e-3):
            raise bad("orbit_tol", "must be in (0, 1e-3)")
        if self.orbit_max_periods < 5:
            raise bad("orbit_max_periods", "must be >= 5")
        if not (math.isfinite(self.unstable_kick_rel) and 0.0 <= self.unstable_kick_rel <= 5e-3):
            raise bad("unstable_kick_rel", "must be in [0, 5e-3] (below the departure fit's window top)")
        if self.fold_method not in FOLD_METHODS:
            raise bad("fold_method", f"must be one of {', '.join(FOLD_METHODS)}")
        if not PERIODS.contains(self.max_periods):
            raise bad("max_periods", f"must be in {PERIODS.text()} (at least the FEM's minimum run)")
        for name in ("sweep_step_hz", "sweep_refine_hz", "sweep_margin_hz", "sweep_rtol"):
            if not SWEEP_HZ.contains(getattr(self, name)):
                raise bad(name, "must be > 0")
        if self.sweep_refine_hz > self.sweep_step_hz:
            raise bad("sweep_refine_hz", f"must be <= sweep_step_hz = {self.sweep_step_hz!r}")
        if self.sweep_vac is not None and self.sweep_vac not in self.vacs:
            raise bad("sweep_vac", f"must be one of vacs {list(self.vacs)}")
        if not ELEMENTS.contains(self.sweep_elements):
            raise bad("sweep_elements", f"must be in {ELEMENTS.text()}")
        if not PERIODS.contains(self.sweep_max_periods):
            raise bad("sweep_max_periods", f"must be in {PERIODS.text()}")
        if not 1 <= self.rate_points <= FEM_CHECK_RATES.hi:
            raise bad("rate_points", f"must be in [1, {FEM_CHECK_RATES.hi}]")
        if not (math.isfinite(self.rate_omega_max_rad_s) and self.rate_omega_max_rad_s > 0):
            raise bad("rate_omega_max_rad_s", "must be a rate > 0 in rad/s")
        if self.solid_modes < 2:
            raise bad("solid_modes", "must be >= 2 (the orbits start on the first sense and drive clamped modes)")
        if self.solid_steps_per_period < 20:
            raise bad("solid_steps_per_period", "must be >= 20")
        from gyroval.fem.solid.settings import SolidSettings   # its own checks name the field and range

        SolidSettings(mesh_size_m=self.solid_mesh_size_m, order=self.solid_order, solid_modes=self.solid_modes,
                      grading_levels=self.solid_grading_levels)
        if not TOLERANCE.contains(self.tolerance):
            raise bad("tolerance", f"must be in {TOLERANCE.text()}")

    @classmethod
    def quick_settings(cls, **kw) -> "ReportSettings":
        """About a minute on 2 cores: 3 points per curve (+ the fold extras), 4 elements (mesh error
        1.6e-6), 300 steps per period, coarse orbit and steady-state tolerances, no ring-down; the
        solid at order 2 (first-frequency mesh error 8.8e-5, docs/solid-model.md)."""
        # orbit_tol 5e-8: the map's noise floor at 4 elements, 300 steps lies above 1e-8 off resonance
        base = dict(points=3, elements=4, steps_per_period=300, steady_rtol=1e-4, max_periods=300, orbit_tol=5e-8,
                    unstable_min_periods=150, unstable_max_periods=300, unstable_kick_rel=0.0, static_vdcs=(0.0, 10.0, 30.0),
                    modes_vdcs=(0.0, 10.0), convergence_elements=(2, 4, 8), ringdown=False, quick=True,
                    sweep_step_hz=10.0, sweep_refine_hz=2.5, sweep_margin_hz=15.0, sweep_max_periods=300,
                    sweep_rtol=1e-3, solid_order=2)
        base.update({k: v for k, v in kw.items() if v is not None})
        return cls(**base)



#: the `gyroval report` option of each settings field, for error messages
_OPTION = {"points": "--points", "elements": "--elements", "vacs": "--vac", "steps_per_period": "--steps-per-period",
           "max_periods": "--max-periods", "sweep_vac": "--sweep-vac", "sweep_step_hz": "--sweep-step-hz",
           "sweep_refine_hz": "--sweep-refine-hz", "sweep_elements": "--sweep-elements",
           "sweep_max_periods": "--sweep-max-periods", "rate": "--rate",
           "unstable_settle": "--unstable-settle", "tolerance": "--tolerance",
           "fold_method": "--fold-method"}
