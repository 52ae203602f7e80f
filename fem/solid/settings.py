"""Settings of the 3D solid model (docs/solid-model.md): mesh size, element order, material
law, electrode patch, reduced-basis size and the geometric mesh grading at the singular edges.

SI throughout. Cubic silicon constants: C11 = 165.7 GPa, C12 = 63.9 GPa, C44 = 79.6 GPa
(M. A. Hopcroft, W. D. Nix, T. W. Kenny, "What is the Young's modulus of silicon?",
J. Microelectromech. Syst. 19 (2010) 229-238, Table II).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, fields
from typing import Any

from gyroval.rom.errors import UsageError

MATERIALS = ("isotropic", "cubic")
CRYSTAL_DIRECTIONS = ("100", "110")
ELECTRODE_PATCHES = ("rom-area", "face")
ORDER_RANGE = (2, 8)


def _num(name: str, value: Any, lo: float, hi: float, lo_open: bool = True, hi_open: bool = False,
         integer: bool = False) -> None:
    kind = "an integer" if integer else "a real number"
    ok_type = isinstance(value, int) if integer else isinstance(value, (int, float))
    if isinstance(value, bool) or not ok_type:
        raise UsageError(f"{name} = {value!r}: must be {kind}")
    left, right = "(" if lo_open else "[", ")" if hi_open else "]"
    bad = (not math.isfinite(value) or (value <= lo if lo_open else value < lo)
           or (value >= hi if hi_open else value > hi))
    if bad:
        raise UsageError(f"{name} = {value!r}: out of range, allowed {left}{lo}, {hi}{right}")


def _choice(name: str, value: Any, allowed: tuple[str, ...]) -> None:
    if value not in allowed:
        raise UsageError(f"{name} = {value!r}: allowed {', '.join(repr(a) for a in allowed)}")


@dataclass(frozen=True)
class SolidSettings:
    """Discretisation and material options of the solid (SI).

    mesh_size_m: Netgen maxh (default half the 5 um section); order: polynomial degree p of
    the VectorH1 space (2..8); material: 'isotropic' (the device's E and poissons_ratio) or
    'cubic' (c11/c12/c44, beam axis along crystal_direction <100> or <110>); electrode_patch:
    'rom-area' (the ROM's A = e*h on the face, centred on the tip-body CoM) or 'face' (the
    whole face); solid_modes: size of the reduced basis; grading_levels / grading_factor:
    geometric refinement layers towards the clamp edges and the beam-tip junction edges
    (Netgen hp-refinement, element size ratio grading_factor per layer; 0 levels: none).
    """

    mesh_size_m: float = 2.5e-6
    order: int = 4
    material: str = "isotropic"
    c11_pa: float = 165.7e9
    c12_pa: float = 63.9e9
    c44_pa: float = 79.6e9
    crystal_direction: str = "110"
    electrode_patch: str = "rom-area"
    solid_modes: int = 6
    grading_levels: int = 2
    grading_factor: float = 0.125

    def __post_init__(self) -> None:
        _num("mesh_size_m", self.mesh_size_m, 0.0, 1.0)
        _num("order", self.order, ORDER_RANGE[0], ORDER_RANGE[1], lo_open=False, integer=True)
        _choice("material", self.material, MATERIALS)
        for name in ("c11_pa", "c12_pa", "c44_pa"):
            _num(name, getattr(self, name), 0.0, 1e13)
        # cubic stability (positive-definite stiffness): C11 > |C12|, C11 + 2 C12 > 0, C44 > 0
        if not (self.c11_pa > abs(self.c12_pa) and self.c11_pa + 2.0 * self.c12_pa > 0.0):
            raise UsageError(f"c11_pa = {self.c11_pa!r}, c12_pa = {self.c12_pa!r}: not a stable cubic crystal "
                             "(needs C11 > |C12| and C11 + 2 C12 > 0)")
        _choice("crystal_direction", self.crystal_direction, CRYSTAL_DIRECTIONS)
        _choice("electrode_patch", self.electrode_patch, ELECTRODE_PATCHES)
        _num("solid_modes", self.solid_modes, 1, 200, lo_open=False, integer=True)
        _num("grading_levels", self.grading_levels, 0, 8, lo_open=False, integer=True)
        _num("grading_factor", self.grading_factor, 0.0, 0.5)
        for f in fields(self):
            if f.type == "float":
                object.__setattr__(self, f.name, float(getattr(self, f.name)))

    def replace(self, **changes: Any) -> "SolidSettings":
        """A copy with some fields changed (validated)."""
        names = {f.name for f in fields(self)}
        for k in changes:
            if k not in names:
                raise UsageError(f"unknown solid setting '{k}' (valid: {', '.join(sorted(names))})")
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """The settings as a flat dict (echoed in JSON outputs)."""
        return {f.name: getattr(self, f.name) for f in fields(self)}
