"""What is built and how it is run: :class:`Device` and :class:`OperatingPoint` (SI, frozen,
validated). A model is built from a Device and evaluated at an OperatingPoint
(docs/layout.md, "The shared vocabulary"); ``rom.params.DeviceParams`` is their combined
legacy view.

Defaults: Table 1 of the seed paper; the operating point the seed leaves out is gyroval's
V_DC = 10 V on both electrodes, v_ac = 0.1 V, Omega = 100 rad/s (Q = 200 is a device field).
Conventions as in rom/params.py: y = sense, z = drive; widths along y, thicknesses along z.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
from dataclasses import dataclass, field, fields
from typing import Any

from .errors import UsageError


class ParameterError(UsageError):
    """A device parameter is missing, unknown or out of its allowed range."""


def field_spec(doc: str, kind: str, lo: float | None = None, lo_open: bool = True,
               hi: float | None = None, hi_open: bool = False,
               physical: tuple[float, float, str] | None = None) -> dict[str, Any]:
    """Field metadata: description, kind ('float' or 'bool'), allowed range (lo, hi) of any
    value code may build (limits such as a vanishing tip body included) and ``physical``:
    (lo, hi, why), the closed range of a physical device, which parameter files and the CLI
    are held to (:func:`check_physical`)."""
    return {"doc": doc, "kind": kind, "lo": lo, "lo_open": lo_open, "hi": hi, "hi_open": hi_open,
            "physical": physical}


def range_text(meta: dict[str, Any]) -> str:
    """The allowed range of a field as text, e.g. '(0.0, inf)'."""
    lo, hi = meta["lo"], meta["hi"]
    if lo is None and hi is None:
        return "any finite value"
    left = "(" if meta["lo_open"] else "["
    right = ")" if hi is None or meta.get("hi_open") else "]"
    return f"{left}{lo if lo is not None else '-inf'}, {hi if hi is not None else 'inf'}{right}"


def check_field(f: dataclasses.Field, value: Any) -> None:
    """Raise ParameterError naming the field, its value and the allowed range."""
    meta = f.metadata
    if meta["kind"] == "bool":
        if not isinstance(value, bool):
            raise ParameterError(f"{f.name} = {value!r}: must be true or false")
        return
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterError(f"{f.name} = {value!r}: must be a real number")
    if not math.isfinite(value):
        raise ParameterError(f"{f.name} = {value!r}: must be finite ({range_text(meta)})")
    lo, hi = meta["lo"], meta["hi"]
    if (lo is not None and (value <= lo if meta["lo_open"] else value < lo)) or (
            hi is not None and (value >= hi if meta.get("hi_open") else value > hi)):
        raise ParameterError(f"{f.name} = {value!r}: out of range, allowed {range_text(meta)}")


def physical_range_text(meta: dict[str, Any]) -> str:
    """The physical range of a field as text, e.g. '[1e-09, 1] (a MEMS device: ...)'."""
    lo, hi, why = meta["physical"]
    return f"[{lo:g}, {hi:g}] ({why})"


def check_physical(obj: Any, where: str = "") -> None:
    """ParameterError for the first field outside its physical range (field_spec), naming the
    field, its value (``where``: e.g. " in 'device.toml'"), the range and its reason."""
    for f in fields(obj):
        meta = f.metadata
        if meta.get("physical") is None:
            continue
        lo, hi, _ = meta["physical"]
        value = getattr(obj, f.name)
        if not lo <= value <= hi:
            raise ParameterError(f"{f.name} = {value!r}{where}: out of range, allowed {physical_range_text(meta)}")


def validate_fields(obj: Any) -> None:
    """Check every field of a frozen dataclass and store floats as float (TOML integers)."""
    for f in fields(obj):
        value = getattr(obj, f.name)
        check_field(f, value)
        if f.metadata["kind"] == "float":
            object.__setattr__(obj, f.name, float(value))


def unknown_message(name: str, valid: tuple[str, ...]) -> str:
    close = difflib.get_close_matches(name, valid, n=1, cutoff=0.4)
    hint = f"; did you mean '{close[0]}'?" if close else ""
    return f"unknown parameter '{name}'{hint} (valid: {', '.join(valid)})"


def check_known(names, valid: tuple[str, ...]) -> None:
    """ParameterError for the first name not in ``valid`` (with a close match as hint)."""
    for k in names:
        if k not in valid:
            raise ParameterError(unknown_message(k, valid))


class DeviceGeometry:
    """Derived quantities (SI) of a device's geometry and material fields."""

    beam_length_m: float
    beam_width_m: float
    beam_thickness_m: float
    tip_length_m: float
    tip_width_m: float
    tip_thickness_m: float
    electrode_height_m: float
    eccentricity_m: float
    density_kg_m3: float

    def check_eccentricity(self) -> None:
        # the model joins the tip body rigidly to the beam end with its CoM at x = L + e; past
        # one body length the "tip body" floats detached from the beam (no physical device)
        if self.eccentricity_m > self.tip_length_m:
            raise ParameterError(f"eccentricity_m = {self.eccentricity_m!r}: out of range, allowed "
                                 f"[0, tip_length_m = {self.tip_length_m!r}] (the tip body's CoM lies "
                                 f"at most one body length beyond the beam end)")

    @property
    def beam_area_m2(self) -> float:
        """Cross-section area a*b."""
        return self.beam_width_m * self.beam_thickness_m

    @property
    def beam_mass_per_length_kg_m(self) -> float:
        return self.density_kg_m3 * self.beam_area_m2

    @property
    def second_moment_y_m4(self) -> float:
        """I_y = a b^3 / 12: bending in z (drive, w)."""
        return self.beam_width_m * self.beam_thickness_m**3 / 12.0

    @property
    def second_moment_z_m4(self) -> float:
        """I_z = b a^3 / 12: bending in y (sense, v)."""
        return self.beam_thickness_m * self.beam_width_m**3 / 12.0

    @property
    def tip_mass_kg(self) -> float:
        """M = rho L_M a_M b_M."""
        return self.density_kg_m3 * self.tip_length_m * self.tip_width_m * self.tip_thickness_m

    @property
    def tip_inertia_kg_m2(self) -> tuple[float, float, float]:
        """(J11, J22, J33): box moments about its CoM, about x, y, z."""
        m, lx, ly, lz = self.tip_mass_kg, self.tip_length_m, self.tip_width_m, self.tip_thickness_m
        return (m * (ly**2 + lz**2) / 12.0, m * (lx**2 + lz**2) / 12.0, m * (lx**2 + ly**2) / 12.0)

    @property
    def electrode_area_m2(self) -> float:
        """A = e*h, as in the seed's eq. (2)."""
        return self.eccentricity_m * self.electrode_height_m


_S = field_spec

#: physical ranges (field_spec): every derived quantity (modes, kappa, nu, pull-in voltage, the
#: FEM's internal um/us/ng units) stays finite and non-zero in float64 over them
_LENGTH = (1e-9, 1.0, "a MEMS device: from 1 nm to 1 m")
_ECCENTRICITY = (1e-9, 1.0, "from 1 nm to 1 m, and > 0: the electrode area is e*h")
_MODULUS = (1e3, 1e13, "solids from soft gels, ~1 kPa, to beyond diamond, 1.2 TPa")
_DENSITY = (0.1, 1e5, "solids from aerogels, ~0.2 kg/m^3, to beyond osmium, 22 600 kg/m^3")
_PERMITTIVITY = (8.8e-12, 1e-9, "a gap medium: relative permittivity from 1 (vacuum, gas) to ~110 (liquids)")


def _positive(default: float, doc: str, physical: tuple[float, float, str] | None = None, **spec: Any) -> Any:
    """A real field > 0 (``spec``: more field_spec keywords) with its ``physical`` range."""
    return field(default=default, metadata=_S(doc, "float", 0.0, physical=physical, **spec))


def _length(default: float, doc: str, physical: tuple[float, float, str] = _LENGTH, **spec: Any) -> Any:
    """A length field, m: > 0, physically within _LENGTH unless ``physical`` says otherwise."""
    return _positive(default, doc, physical, **spec)


@dataclass(frozen=True)
class Device(DeviceGeometry):
    """What is built: geometry, material, Q and the rotary-inertia switch (SI)."""

    beam_length_m: float = _length(300e-6, "beam length L")
    beam_width_m: float = _length(5e-6, "beam width a (along y, sense)")
    beam_thickness_m: float = _length(5e-6, "beam thickness b (along z, drive)")
    tip_length_m: float = _length(50e-6, "tip body length L_M (along x)")
    tip_width_m: float = _length(20e-6, "tip body width a_M (along y)")
    tip_thickness_m: float = _length(5e-6, "tip body thickness b_M (along z)")
    electrode_height_m: float = _length(5e-6, "electrode height h (area = e*h)")
    gap_m: float = _length(2e-6, "electrode gap g at the tip-body CoM")
    eccentricity_m: float = _length(25e-6, "beam end to tip-body CoM distance e", lo_open=False,
                                    physical=_ECCENTRICITY)
    youngs_modulus_pa: float = _positive(160e9, "Young's modulus E", _MODULUS)
    poissons_ratio: float = field(default=0.22, metadata=_S("Poisson's ratio nu (isotropic stand-in for silicon; "
                                                            "the 3D solid only)", "float", -1.0, hi=0.5, hi_open=True))
    density_kg_m3: float = _positive(2330.0, "density rho", _DENSITY)
    permittivity_f_m: float = _positive(8.854e-12, "permittivity eps0", _PERMITTIVITY)
    quality_factor: float = _positive(200.0, "mechanical Q of each first mode")
    rotary_inertia: bool = field(default=True, metadata=_S("include beam rotary inertia (Rayleigh beam)", "bool"))

    def __post_init__(self) -> None:
        validate_fields(self)
        self.check_eccentricity()

    def replace(self, **changes: Any) -> "Device":
        """A copy with some fields changed (validated)."""
        check_known(changes, DEVICE_FIELDS)
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        return {f.name: getattr(self, f.name) for f in fields(self)}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "Device":
        check_known(data, DEVICE_FIELDS)
        return cls(**data)


DEVICE_FIELDS = tuple(f.name for f in fields(Device))


@dataclass(frozen=True, init=False)
class OperatingPoint:
    """How the device is run: DC bias per electrode, drive AC amplitude, base spin (SI).

    ``OperatingPoint(v_dc_v=10.0)`` puts one bias on both electrodes;
    ``OperatingPoint(v_dc_sense_v=12.0, v_dc_drive_v=8.0)`` gives each its own (both needed).
    """

    v_dc_sense_v: float = field(metadata=_S("DC bias on the sense electrode (y)", "float"))
    v_dc_drive_v: float = field(metadata=_S("DC bias on the drive electrode (z)", "float"))
    v_ac_v: float = field(metadata=_S("AC amplitude on the drive electrode", "float"))
    omega_rad_s: float = field(metadata=_S("base spin rate Omega about x", "float"))

    def __init__(self, v_dc_v: float | None = None, *, v_dc_sense_v: float | None = None,
                 v_dc_drive_v: float | None = None, v_ac_v: float = 0.1, omega_rad_s: float = 100.0):
        separate = (v_dc_sense_v, v_dc_drive_v)
        if v_dc_v is not None and any(v is not None for v in separate):
            raise ParameterError(f"v_dc_v = {v_dc_v!r} with v_dc_sense_v = {v_dc_sense_v!r}, v_dc_drive_v = "
                                 f"{v_dc_drive_v!r}: give one bias for both electrodes or the two biases")
        if (v_dc_sense_v is None) != (v_dc_drive_v is None):
            raise ParameterError(f"v_dc_sense_v = {v_dc_sense_v!r}, v_dc_drive_v = {v_dc_drive_v!r}: "
                                 "give both electrode biases (or one v_dc_v for both)")
        if v_dc_sense_v is None:
            v_dc_sense_v = v_dc_drive_v = 10.0 if v_dc_v is None else v_dc_v
        for name, value in (("v_dc_sense_v", v_dc_sense_v), ("v_dc_drive_v", v_dc_drive_v),
                            ("v_ac_v", v_ac_v), ("omega_rad_s", omega_rad_s)):
            object.__setattr__(self, name, value)
        validate_fields(self)

    @property
    def equal_biases(self) -> bool:
        return self.v_dc_sense_v == self.v_dc_drive_v

    @property
    def v_dc_v(self) -> float:
        """The one bias of both electrodes; ParameterError when they differ."""
        if not self.equal_biases:
            raise ParameterError(f"v_dc_sense_v = {self.v_dc_sense_v!r} != v_dc_drive_v = {self.v_dc_drive_v!r}:"
                                 " this operating point has no single V_DC")
        return self.v_dc_sense_v

    def replace(self, **changes: Any) -> "OperatingPoint":
        """A copy with some fields changed (validated); ``v_dc_v`` sets both biases."""
        check_known(changes, OPERATING_KEYS)
        data = {"v_ac_v": self.v_ac_v, "omega_rad_s": self.omega_rad_s}
        if "v_dc_v" not in changes:
            data |= {"v_dc_sense_v": self.v_dc_sense_v, "v_dc_drive_v": self.v_dc_drive_v}
        return OperatingPoint(**(data | changes))

    def to_dict(self) -> dict[str, float]:
        """Table [operating]: one ``v_dc_v`` when the biases are equal, else the two."""
        head = ({"v_dc_v": self.v_dc_sense_v} if self.equal_biases
                else {"v_dc_sense_v": self.v_dc_sense_v, "v_dc_drive_v": self.v_dc_drive_v})
        return head | {"v_ac_v": self.v_ac_v, "omega_rad_s": self.omega_rad_s}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "OperatingPoint":
        check_known(data, OPERATING_KEYS)
        return cls(**data)


#: keys an [operating] table (or a legacy [device] table) may give for the operating point
OPERATING_KEYS = ("v_dc_v", "v_dc_sense_v", "v_dc_drive_v", "v_ac_v", "omega_rad_s")
