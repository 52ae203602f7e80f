"""The one table of option ranges: every command's input checks (validation.cli), the settings
classes of the report, envelope and mode study, and the options' help read their bounds here.

``--elements`` is [1, 64] for every command: 64 ANCF cable elements put the beam's first-frequency
mesh error far below every ROM-FEM difference (docs/validation.md, "Mesh"), the finest mesh of the
default convergence study is 64, and the FEM's cost per period grows with the mesh (the dynamic
commands, which integrate thousands of periods, never need more). ``--modes`` is [1, MAX_MODES]
(rom.model: the exact modes of the N-mode ROM that are computed).

Every numeric option of every command has its range here (:data:`RANGES`, keyed by option, or
by "command --option" where a command's option differs); ``gyroval CMD --help`` shows each one's
unit and range from this table (validation.cli.main). Ranges whose bounds depend on the device
(voltages, frequencies, spin rate) are :class:`DeviceRange`: the bound's formula here, its value
computed by the check (validation.cli.inputs) from the constants below.

The solid's options (``--mesh-size``, ``--order``, ``--solid-modes``, ``--grading-levels``) are
sub-ranges of what fem.solid.settings.SolidSettings accepts: ``--mesh-size`` [0.5, 50] um (a
tenth of the 5 um section up to the tip body's length: finer meshes at order >= 2 exceed 10^7
dofs, coarser ones are the geometry itself), ``--order`` SolidSettings' ORDER_RANGE [2, 8], ``--solid-modes``
[1, 64] (the first frequencies are converged to 1e-9 from 2 clamped modes on,
docs/solid-model.md), ``--grading-levels`` [0, 8].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from gyroval.rom.errors import UsageError
from gyroval.rom.model import MAX_MODES


@dataclass(frozen=True)
class IntRange:
    """An integer option's closed range [lo, hi] (hi None: no upper bound) and what it counts."""

    lo: int
    hi: int | None
    what: str
    unit: str = "count"

    def text(self) -> str:
        return f"[{self.lo}, {'inf)' if self.hi is None else f'{self.hi}]'}"

    def contains(self, value) -> bool:
        return (isinstance(value, int) and not isinstance(value, bool) and value >= self.lo
                and (self.hi is None or value <= self.hi))

    def check(self, value, option: str) -> int:
        """``value`` if it is in range, else a one-line UsageError naming ``option``."""
        if not self.contains(value):
            raise UsageError(f"{option} = {value}: out of range, allowed {self.text()} ({self.what})")
        return value

    def help(self) -> str:
        """The unit and range as --help shows them."""
        return help_suffix(self.unit, self.text())


@dataclass(frozen=True)
class FloatRange:
    """A real option's range from lo to hi (None: unbounded), each end open or closed, in ``unit``."""

    lo: float | None
    hi: float | None
    what: str
    unit: str
    lo_open: bool = False
    hi_open: bool = False

    def text(self) -> str:
        lo = "(-inf" if self.lo is None else f"{'(' if self.lo_open else '['}{self.lo:g}"
        hi = "inf)" if self.hi is None else f"{self.hi:g}{')' if self.hi_open else ']'}"
        return f"{lo}, {hi}"

    def contains(self, value) -> bool:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            return False
        above = self.lo is None or (value > self.lo if self.lo_open else value >= self.lo)
        below = self.hi is None or (value < self.hi if self.hi_open else value <= self.hi)
        return above and below

    def check(self, value, option: str) -> float:
        """``value`` if it is in range, else a one-line UsageError naming ``option``."""
        if not self.contains(value):
            raise UsageError(f"{option} = {value!r}: out of range, allowed {self.text()} {self.unit} ({self.what})")
        return value

    def help(self) -> str:
        return help_suffix(self.unit, self.text())


@dataclass(frozen=True)
class DeviceRange:
    """A range whose bounds depend on the device: ``bounds`` is their formula (its value is the
    check's, validation.cli.inputs, from this module's constants)."""

    bounds: str
    what: str
    unit: str

    def text(self) -> str:
        return self.bounds

    def help(self) -> str:
        return help_suffix(self.unit, self.bounds)


def help_suffix(unit: str, text: str) -> str:
    """What --help appends to an option's text: its unit and range."""
    return f"(unit: {unit}; range: {text})"


#: |V_DC| and |v_ac| at most this many static pull-in voltages: far beyond pull-in every run is
#: an immediate pull-in, and far enough beyond it the electrostatic force overflows
VOLTAGE_LIMIT_PULLINS = 10.0
#: excitation frequencies within this factor of the first mechanical frequency: at 1 Hz one
#: forcing period holds 35 000 natural periods
FREQ_LIMIT_FACTOR = 10.0
#: smallest quality factor: below 1/2 the first modes are overdamped (no ring-down to fit, and a
#: vanishing Q makes the transient arbitrarily stiff)
MIN_QUALITY_FACTOR = 0.5
#: largest transient length a command accepts (periods)
MAX_PERIODS_LIMIT = 100_000

#: FEM beam elements (every --elements, --frc-elements, --sweep-elements, --nonlinear-elements)
ELEMENTS = IntRange(1, 64, "FEM beam elements")
#: ROM modes per bending plane (every --modes)
MODES = IntRange(1, MAX_MODES, "ROM modes per bending plane")
#: rates checked against FEM orbits (rate --fem-check, the report's rate_points)
FEM_CHECK_RATES = IntRange(0, 20, "rates checked against FEM periodic orbits")
#: local worker processes (--workers)
WORKERS = IntRange(1, None, "local worker processes")

#: the solid's Netgen mesh size (maxh), its element order, clamped modes and grading layers
MESH_SIZE = FloatRange(0.5e-6, 50e-6, "solid mesh size (Netgen maxh)", "m")
ORDER = IntRange(2, 8, "solid element order")   # fem.solid.settings.ORDER_RANGE (that import loads exudyn)
SOLID_MODES = IntRange(1, 64, "clamped modes of the reduced solid")
GRADING_LEVELS = IntRange(0, 8, "solid mesh grading layers")

#: relative error tolerance (report and envelope --tolerance)
TOLERANCE = FloatRange(0.0, 1.0, "relative error tolerance", "relative", lo_open=True, hi_open=True)
#: new points of the envelope's contour refinement (envelope --budget) and its widest FRC window
#: (envelope --frc-max-span: detuning from the linear resonance; rom.frc.FrcOptions' span < 0.5)
REFINE_BUDGET = IntRange(0, 10000, "new points of the contour refinement", "points")
FRC_MAX_SPAN = FloatRange(0.03, 0.5, "widest FRC window, detuning from the linear resonance", "relative",
                          hi_open=True)
#: FEM time steps per forcing period (report --steps-per-period)
STEPS_PER_PERIOD = IntRange(20, None, "FEM time steps per forcing period", "steps")
#: forcing periods of one run (simulate --max-periods; report --max-periods, --sweep-max-periods)
PERIODS = IntRange(20, MAX_PERIODS_LIMIT, "forcing periods of one FEM run", "periods")
#: FEM-checked points per FRC (report --points)
CHECK_POINTS = IntRange(2, None, "FEM-checked points per FRC curve")
#: biases in a tuning sweep (tune --points; rom.tune)
TUNE_POINTS = IntRange(2, 2001, "biases in the tuning sweep")
#: a sweep's frequency step and bisection width (report --sweep-step-hz, --sweep-refine-hz)
SWEEP_HZ = FloatRange(0.0, None, "sweep frequency step", "Hz", lo_open=True)
#: an electrode voltage (every --vdc, --vdc-drive, --vac, --sweep-vac, folds --vac-max)
VOLTAGE = DeviceRange(f"|V| <= {VOLTAGE_LIMIT_PULLINS:g} V_pi (V_pi: the ROM's static pull-in voltage)",
                      "electrode voltage", "V")
#: a drive amplitude that must be positive (report and envelope --vac)
POSITIVE_VOLTAGE = DeviceRange(f"(0, {VOLTAGE_LIMIT_PULLINS:g} V_pi]", "drive amplitude", "V")
#: an excitation frequency (every --freq-hz, --freq-min-hz, --freq-max-hz)
FREQUENCY = DeviceRange(f"[f_1/{FREQ_LIMIT_FACTOR:g}, {FREQ_LIMIT_FACTOR:g} f_1] (f_1: the first mechanical "
                        "frequency)", "excitation frequency", "Hz")
#: the base spin rate (every --omega)
SPIN = DeviceRange("|Omega| < Omega_s (Omega_s: spin softening cancels the lower mechanical stiffness)",
                   "base spin rate", "rad/s")
#: the quality factor (every --q)
QUALITY = FloatRange(MIN_QUALITY_FACTOR, None, "quality factor of each first mode (underdamped)", "dimensionless")
#: the largest rate of a rate response and its fit range (rate --omega-max, --fit-max; rom.rate)
RATE_MAX = FloatRange(0.0, None, "largest spin rate of the rate response", "rad/s", lo_open=True)
RATE_FIT = DeviceRange("(0, --omega-max]", "scale-factor fit range", "rad/s")
#: tuning sweep ends (tune --vdc-from, --vdc-to; rom.tune: 0 <= from < to)
TUNE_BIAS = DeviceRange("0 <= --vdc-from < --vdc-to", "tuning sweep bias", "V")

#: option (or "command --option") -> its range (what --help and the checks share)
RANGES = {"--elements": ELEMENTS, "--frc-elements": ELEMENTS, "--sweep-elements": ELEMENTS,
          "--nonlinear-elements": ELEMENTS, "--modes": MODES, "--fem-check": FEM_CHECK_RATES, "--workers": WORKERS,
          "--tolerance": TOLERANCE, "--steps-per-period": STEPS_PER_PERIOD, "--max-periods": PERIODS,
          "--sweep-max-periods": PERIODS, "--points": CHECK_POINTS, "tune --points": TUNE_POINTS,
          "--sweep-step-hz": SWEEP_HZ, "--sweep-refine-hz": SWEEP_HZ,
          "--vdc": VOLTAGE, "--vdc-drive": VOLTAGE, "--vac": VOLTAGE, "--sweep-vac": VOLTAGE, "--vac-max": VOLTAGE,
          "--freq-hz": FREQUENCY, "--freq-min-hz": FREQUENCY, "--freq-max-hz": FREQUENCY,
          "--omega": SPIN, "--q": QUALITY, "--omega-max": RATE_MAX, "--fit-max": RATE_FIT,
          "--vdc-from": TUNE_BIAS, "--vdc-to": TUNE_BIAS,
          "--mesh-size": MESH_SIZE, "--mesh-sizes": MESH_SIZE, "--order": ORDER, "--orders": ORDER,
          "--mode-order": ORDER, "--mode-counts": SOLID_MODES, "--solid-modes": SOLID_MODES, "--grading-levels": GRADING_LEVELS,
          "simulate --max-periods": DeviceRange(f"[n_min, {MAX_PERIODS_LIMIT}] (n_min: the model's fewest periods)",
                                                "transient length", "periods"),
          "report --vac": POSITIVE_VOLTAGE, "envelope --vac": POSITIVE_VOLTAGE,
          "envelope --budget": REFINE_BUDGET, "envelope --frc-max-span": FRC_MAX_SPAN,
          "envelope --vdc": DeviceRange(f"[0, {VOLTAGE_LIMIT_PULLINS:g} V_pi]", "DC bias", "V")}


def range_for(command: str, option: str):
    """The range of ``option`` of ``command`` (its own entry first); None if the table has none."""
    return RANGES.get(f"{command} {option}", RANGES.get(option))
