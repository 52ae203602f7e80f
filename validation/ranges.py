"""The one table of option ranges: every command's input checks (validation.cli), the settings
classes of the report, envelope and mode study, and the options' help read their bounds here.

``--elements`` is [1, 64] for every command: 64 ANCF cable elements put the beam's first-frequency
mesh error far below every ROM-FEM difference (docs/validation.md, "Mesh"), the finest mesh of the
default convergence study is 64, and the FEM's cost per period grows with the mesh (the dynamic
commands, which integrate thousands of periods, never need more). ``--modes`` is [1, MAX_MODES]
(rom.model: the exact modes of the N-mode ROM that are computed).
"""

from __future__ import annotations

from dataclasses import dataclass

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


#: FEM beam elements (every --elements, --frc-elements, --sweep-elements, --nonlinear-elements)
ELEMENTS = IntRange(1, 64, "FEM beam elements")
#: ROM modes per bending plane (every --modes)
MODES = IntRange(1, MAX_MODES, "ROM modes per bending plane")
#: rates checked against FEM orbits (rate --fem-check, the report's rate_points)
FEM_CHECK_RATES = IntRange(0, 20, "rates checked against FEM periodic orbits")
#: local worker processes (--workers)
WORKERS = IntRange(1, None, "local worker processes")

#: option -> its range (what --help and the checks share)
RANGES = {"--elements": ELEMENTS, "--frc-elements": ELEMENTS, "--sweep-elements": ELEMENTS,
          "--nonlinear-elements": ELEMENTS, "--modes": MODES, "--fem-check": FEM_CHECK_RATES, "--workers": WORKERS}
