"""The one table of option ranges: every command's input checks (validation.cli), the settings
classes of the report, envelope and mode study, and the options' help read their bounds here.

``--elements`` is [1, 64] for every command: 64 ANCF cable elements put the beam's first-frequency
mesh error far below every ROM-FEM difference (docs/validation.md, "Mesh"), the finest mesh of the
default convergence study is 64, and the FEM's cost per period grows with the mesh (the dynamic
commands, which integrate thousands of periods, never need more). ``--modes`` is [1, MAX_MODES]
(rom.model: the exact modes of the N-mode ROM that are computed).

The solid's options (``--mesh-size``, ``--order``, ``--solid-modes``, ``--grading-levels``) are
sub-ranges of what fem.solid.settings.SolidSettings accepts: ``--mesh-size`` [0.5, 50] um (a
tenth of the 5 um section up to the tip body's length: finer meshes at order >= 2 exceed 10^7
dofs, coarser ones are the geometry itself), ``--order`` SolidSettings' ORDER_RANGE [2, 8], ``--solid-modes``
[1, 64] (the first frequencies are converged to 1e-9 from 2 clamped modes on,
docs/solid-model.md), ``--grading-levels`` [0, 8].
"""

from __future__ import annotations

from dataclasses import dataclass

import math

from gyroval.rom.errors import UsageError
from gyroval.rom.model import MAX_MODES


@dataclass(frozen=True)
class IntRange:
    """An integer option's closed range [lo, hi] (hi None: no upper bound) and what it counts."""

    lo: int
    hi: int | None
    what: str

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


@dataclass(frozen=True)
class FloatRange:
    """A real option's closed range [lo, hi] in ``unit`` and what it is."""

    lo: float
    hi: float
    what: str
    unit: str = ""

    def text(self) -> str:
        return f"[{self.lo:g}, {self.hi:g}]" + (f" {self.unit}" if self.unit else "")

    def contains(self, value) -> bool:
        return (isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
                and self.lo <= value <= self.hi)

    def check(self, value, option: str) -> float:
        """``value`` if it is in range, else a one-line UsageError naming ``option``."""
        if not self.contains(value):
            raise UsageError(f"{option} = {value}: out of range, allowed {self.text()} ({self.what})")
        return float(value)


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

#: option -> its range (what --help and the checks share)
RANGES = {"--elements": ELEMENTS, "--frc-elements": ELEMENTS, "--sweep-elements": ELEMENTS,
          "--nonlinear-elements": ELEMENTS, "--modes": MODES, "--fem-check": FEM_CHECK_RATES, "--workers": WORKERS,
          "--mesh-size": MESH_SIZE, "--order": ORDER, "--solid-modes": SOLID_MODES, "--grading-levels": GRADING_LEVELS}
