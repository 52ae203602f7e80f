"""Device parameters of the cantilever + eccentric tip-body gyroscope (SI units).

Defaults: Table 1 of the seed paper plus the operating point the seed leaves
out, fixed by gyroval as V_DC = 10 V, Omega = 100 rad/s, Q = 200, v_ac = 0.1 V.

Conventions (shared by rom/ and fem/): x along the beam, clamped at x = 0;
y = sense (v, p), z = drive (w, q); widths ``a`` along y, thicknesses ``b``
along z; tip body a box L_M x a_M x b_M with its CoM at x = L + e.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import tomllib
from dataclasses import dataclass, field, fields
from importlib import resources
from pathlib import Path
from typing import Any

import tomli_w

from .errors import UsageError


class ParameterError(UsageError):
    """A device parameter is missing, unknown or out of its allowed range."""


def _spec(doc: str, kind: str, lo: float | None = None, lo_open: bool = True,
          hi: float | None = None) -> dict[str, Any]:
    """Field metadata: description, kind ('length', 'positive', 'voltage', ...)."""
    return {"doc": doc, "kind": kind, "lo": lo, "lo_open": lo_open, "hi": hi}


@dataclass(frozen=True)
class DeviceParams:
    """The gyroscope: geometry, material, electrodes and operating point (SI)."""

    beam_length_m: float = field(default=300e-6, metadata=_spec("beam length L", "float", 0.0))
    beam_width_m: float = field(default=5e-6, metadata=_spec("beam width a (along y, sense)", "float", 0.0))
    beam_thickness_m: float = field(default=5e-6, metadata=_spec("beam thickness b (along z, drive)", "float", 0.0))
    tip_length_m: float = field(default=50e-6, metadata=_spec("tip body length L_M (along x)", "float", 0.0))
    tip_width_m: float = field(default=20e-6, metadata=_spec("tip body width a_M (along y)", "float", 0.0))
    tip_thickness_m: float = field(default=5e-6, metadata=_spec("tip body thickness b_M (along z)", "float", 0.0))
    electrode_height_m: float = field(default=5e-6, metadata=_spec("electrode height h (area = e*h)", "float", 0.0))
    gap_m: float = field(default=2e-6, metadata=_spec("electrode gap g at the tip-body CoM", "float", 0.0))
    eccentricity_m: float = field(default=25e-6, metadata=_spec("beam end to tip-body CoM distance e", "float", 0.0, lo_open=False))
    youngs_modulus_pa: float = field(default=160e9, metadata=_spec("Young's modulus E", "float", 0.0))
    density_kg_m3: float = field(default=2330.0, metadata=_spec("density rho", "float", 0.0))
    permittivity_f_m: float = field(default=8.854e-12, metadata=_spec("permittivity eps0", "float", 0.0))
    v_dc_v: float = field(default=10.0, metadata=_spec("DC bias on both electrodes", "float"))
    v_ac_v: float = field(default=0.1, metadata=_spec("AC amplitude on the drive electrode", "float"))
    omega_rad_s: float = field(default=100.0, metadata=_spec("base spin rate Omega about x", "float"))
    quality_factor: float = field(default=200.0, metadata=_spec("mechanical Q of each first mode", "float", 0.0))
    rotary_inertia: bool = field(default=True, metadata=_spec("include beam rotary inertia (Rayleigh beam)", "bool"))

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            _check(f, value)
            if f.metadata["kind"] == "float":
                object.__setattr__(self, f.name, float(value))  # TOML integers -> float
        if self.eccentricity_m > self.tip_length_m:
            # the model joins the tip body rigidly to the beam end with its CoM at x = L + e; past
            # one body length the "tip body" floats detached from the beam (no physical device)
            raise ParameterError(f"eccentricity_m = {self.eccentricity_m!r}: out of range, allowed "
                                 f"[0, tip_length_m = {self.tip_length_m!r}] (the tip body's CoM lies "
                                 f"at most one body length beyond the beam end)")

    # --- derived quantities (SI) -------------------------------------------------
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

    # --- conversion ----------------------------------------------------------------
    def replace(self, **changes: Any) -> "DeviceParams":
        """A copy with some fields changed (validated)."""
        unknown = [k for k in changes if k not in _FIELD_NAMES]
        if unknown:
            raise ParameterError(_unknown_message(unknown[0]))
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        return {f.name: getattr(self, f.name) for f in fields(self)}

    def to_toml(self) -> str:
        """TOML text in exactly the format :func:`load_params` reads."""
        return tomli_w.dumps({"device": self.to_dict()})

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "DeviceParams":
        unknown = [k for k in data if k not in _FIELD_NAMES]
        if unknown:
            raise ParameterError(_unknown_message(unknown[0]))
        return cls(**data)


_FIELD_NAMES = tuple(f.name for f in fields(DeviceParams))


def _unknown_message(name: str) -> str:
    close = difflib.get_close_matches(name, _FIELD_NAMES, n=1, cutoff=0.4)
    hint = f"; did you mean '{close[0]}'?" if close else ""
    return f"unknown parameter '{name}'{hint} (valid: {', '.join(_FIELD_NAMES)})"


def _check(f: dataclasses.Field, value: Any) -> None:
    meta = f.metadata
    if meta["kind"] == "bool":
        if not isinstance(value, bool):
            raise ParameterError(f"{f.name} = {value!r}: must be true or false")
        return
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterError(f"{f.name} = {value!r}: must be a real number")
    if not math.isfinite(value):
        raise ParameterError(f"{f.name} = {value!r}: must be finite ({_range_text(meta)})")
    lo, hi = meta["lo"], meta["hi"]
    if lo is not None and (value <= lo if meta["lo_open"] else value < lo):
        raise ParameterError(f"{f.name} = {value!r}: out of range, allowed {_range_text(meta)}")
    if hi is not None and value > hi:
        raise ParameterError(f"{f.name} = {value!r}: out of range, allowed {_range_text(meta)}")


def _range_text(meta: dict[str, Any]) -> str:
    lo, hi = meta["lo"], meta["hi"]
    if lo is None and hi is None:
        return "any finite value"
    left = "(" if meta["lo_open"] else "["
    return f"{left}{lo if lo is not None else '-inf'}, {hi if hi is not None else 'inf'})"


#: Smallest length a parameter file may give (m): below it the device is no MEMS device and the
#: electrostatic and modal formulas over- or underflow (issue 11). Code may build smaller ones
#: (tests take the bare-beam limit with a 1e-15 m tip body); files and the CLI may not.
MIN_FILE_LENGTH_M = 1e-9


#: the geometry fields held to MIN_FILE_LENGTH_M (the eccentricity may be 0: CoM at the beam end)
GEOMETRY_FIELDS = ("beam_length_m", "beam_width_m", "beam_thickness_m", "tip_length_m", "tip_width_m",
                   "tip_thickness_m", "electrode_height_m", "gap_m")


def _check_file_lengths(device: DeviceParams, path: Any) -> None:
    for name in GEOMETRY_FIELDS:
        value = getattr(device, name)
        if value < MIN_FILE_LENGTH_M:
            raise ParameterError(f"{name} = {value!r} in '{path}': out of range, allowed "
                                 f"[{MIN_FILE_LENGTH_M:g}, inf) m")


def _read_text(path: str | Path | Any) -> str:
    """The file's text; only regular files (a FIFO or device would block or never end)."""
    if hasattr(path, "read_text") and not isinstance(path, Path):
        return path.read_text()  # a package resource
    p = Path(path)
    try:
        if not p.is_file():
            what = ("a directory" if p.is_dir() else "not a regular file") if p.exists() else None
            if what is None:
                raise FileNotFoundError(2, "No such file or directory")
            raise ParameterError(f"cannot read parameter file '{path}': {what}")
        return p.read_text(encoding="utf-8")
    except OSError as exc:
        raise ParameterError(f"cannot read parameter file '{path}': {exc.strerror}") from None
    except UnicodeDecodeError:
        raise ParameterError(f"parameter file '{path}' is not UTF-8 text (TOML)") from None


def default_params() -> DeviceParams:
    """The seed's device (Table 1) at gyroval's documented operating point."""
    return load_params(resources.files("gyroval.rom") / "data" / "table1.toml")


def load_params(path: str | Path | Any, **overrides: Any) -> DeviceParams:
    """Read a TOML file (table ``[device]``), apply overrides, validate."""
    text = _read_text(path)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"parameter file '{path}' is not valid TOML: {exc}") from None
    extra = [k for k in data if k != "device"]
    if extra or "device" not in data:
        raise ParameterError(f"parameter file '{path}' must hold one table [device]"
                             + (f"; found '{extra[0]}'" if extra else ""))
    if not isinstance(data["device"], dict):
        raise ParameterError(f"parameter file '{path}': 'device' must be a table [device]")
    device = DeviceParams.from_dict(dict(data["device"]) | {k: v for k, v in overrides.items() if v is not None})
    _check_file_lengths(device, path)
    return device
