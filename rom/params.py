"""Device parameters of the cantilever + eccentric tip-body gyroscope (SI units).

Defaults: Table 1 of the seed paper plus the operating point the seed leaves
out, fixed by gyroval as V_DC = 10 V, Omega = 100 rad/s, Q = 200, v_ac = 0.1 V.

Conventions (shared by rom/ and fem/): x along the beam, clamped at x = 0;
y = sense (v, p), z = drive (w, q); widths ``a`` along y, thicknesses ``b``
along z; tip body a box L_M x a_M x b_M with its CoM at x = L + e.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field, fields
from importlib import resources
from pathlib import Path
from typing import Any

import tomli_w

from .device import (DEVICE_FIELDS, OPERATING_KEYS, Device, OperatingPoint, ParameterError, check_known,
                     check_physical, field_spec as _spec)
from .modes import drive_plane, first_frequencies_hz, sense_plane, static_flexibility

__all__ = ["DeviceParams", "Device", "OperatingPoint", "ParameterError", "default_params", "load_params",
           "load_device", "device_toml", "check_derived"]


#: DeviceParams' fields in their historical order (to_dict, TOML, JSON "device")
_LEGACY_ORDER = ("beam_length_m", "beam_width_m", "beam_thickness_m", "tip_length_m", "tip_width_m",
                 "tip_thickness_m", "electrode_height_m", "gap_m", "eccentricity_m", "youngs_modulus_pa",
                 "density_kg_m3", "permittivity_f_m", "v_dc_v", "v_ac_v", "omega_rad_s", "quality_factor",
                 "rotary_inertia")


@dataclass(frozen=True)
class DeviceParams(Device):
    """The gyroscope: geometry, material, electrodes and operating point (SI). The combined
    view of a :class:`Device` and an :class:`OperatingPoint` (``.device``, ``.operating``,
    ``from_parts``); validated as a Device is.

    V_DC per electrode, defaulting to one value: ``v_dc_v`` is the sense electrode's bias and
    the drive electrode's too unless ``v_dc_drive_v`` gives its own (``DeviceParams(v_dc_v=10,
    v_dc_drive_v=12)``). ``replace(v_dc_v=...)`` without ``v_dc_drive_v`` sets both biases."""

    v_dc_v: float = field(default=10.0, metadata=_spec("DC bias on the sense electrode (and the drive one "
                                                       "unless v_dc_drive_v is given)", "float"))
    v_ac_v: float = field(default=0.1, metadata=_spec("AC amplitude on the drive electrode", "float"))
    omega_rad_s: float = field(default=100.0, metadata=_spec("base spin rate Omega about x", "float"))
    v_dc_drive_v: float = field(default=None, metadata=_spec("DC bias on the drive electrode (default: v_dc_v)",
                                                             "float"))

    def __post_init__(self) -> None:
        if self.v_dc_drive_v is None:  # one value on both electrodes
            object.__setattr__(self, "v_dc_drive_v", self.v_dc_v)
        super().__post_init__()

    @property
    def equal_biases(self) -> bool:
        return self.v_dc_v == self.v_dc_drive_v

    # --- the two parts -----------------------------------------------------------------
    @property
    def device(self) -> Device:
        """What is built (every field but the operating point)."""
        return Device(**{k: getattr(self, k) for k in DEVICE_FIELDS})

    @property
    def operating(self) -> OperatingPoint:
        """How it is run: the two electrode biases (one V_DC if equal), v_ac, Omega."""
        if self.equal_biases:
            return OperatingPoint(self.v_dc_v, v_ac_v=self.v_ac_v, omega_rad_s=self.omega_rad_s)
        return OperatingPoint(v_dc_sense_v=self.v_dc_v, v_dc_drive_v=self.v_dc_drive_v, v_ac_v=self.v_ac_v,
                              omega_rad_s=self.omega_rad_s)

    @property
    def parts(self) -> tuple[Device, OperatingPoint]:
        """(device, operating): the two arguments every model function takes."""
        return self.device, self.operating

    @classmethod
    def from_parts(cls, device: Device, op: OperatingPoint) -> "DeviceParams":
        """The combined view: v_dc_v = the sense bias, v_dc_drive_v = the drive bias."""
        return cls(**device.to_dict(), v_dc_v=op.v_dc_sense_v, v_ac_v=op.v_ac_v, omega_rad_s=op.omega_rad_s,
                   v_dc_drive_v=op.v_dc_drive_v)

    # --- conversion ----------------------------------------------------------------
    def replace(self, **changes: Any) -> "DeviceParams":
        """A copy with some fields changed (validated); ``v_dc_v`` without ``v_dc_drive_v``
        sets both electrode biases."""
        check_known(changes, _FIELD_NAMES)
        if "v_dc_v" in changes and "v_dc_drive_v" not in changes:
            changes = changes | {"v_dc_drive_v": changes["v_dc_v"]}
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """The fields in their historical order; ``poissons_ratio`` only when not its default,
        ``v_dc_drive_v`` (last) only when the drive bias differs from v_dc_v (equal biases,
        default Poisson's ratio: exactly today's keys)."""
        out = {name: getattr(self, name) for name in _LEGACY_ORDER}
        if self.poissons_ratio != _DEFAULT_POISSON:  # a key of the 3D solid only: today's keys at its default
            out["poissons_ratio"] = self.poissons_ratio
        return out if self.equal_biases else out | {"v_dc_drive_v": self.v_dc_drive_v}

    def to_toml(self) -> str:
        """TOML text in exactly the format :func:`load_params` reads (one [device] table)."""
        return tomli_w.dumps({"device": self.to_dict()})

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "DeviceParams":
        check_known(data, _FIELD_NAMES)
        return cls(**data)


_FIELD_NAMES = tuple(f.name for f in fields(DeviceParams))
_DEFAULT_POISSON = next(f.default for f in fields(Device) if f.name == "poissons_ratio")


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
    """Read a TOML file (``[device]`` and ``[operating]`` tables, or today's one ``[device]``
    table holding the operating point too), apply overrides (None: keep), validate. The
    combined view of :func:`load_device` (both electrode biases)."""
    device, op = load_device(path, **overrides)
    return DeviceParams.from_parts(device, op)


def load_device(path: str | Path | Any, **overrides: Any) -> tuple[Device, OperatingPoint]:
    """(Device, OperatingPoint) from a TOML file as :func:`load_params` reads it. Overrides may
    be any Device field or operating key: ``v_dc_v`` sets both electrode biases, then
    ``v_dc_sense_v`` / ``v_dc_drive_v`` one electrode's (the other keeps its bias)."""
    dev, op = _tables(path)
    given = {k: v for k, v in overrides.items() if v is not None}
    check_known(given, _FIELD_NAMES + OPERATING_KEYS[1:])
    if "v_dc_v" in given:
        op = {k: v for k, v in op.items() if k not in ("v_dc_sense_v", "v_dc_drive_v")} | {"v_dc_v": given["v_dc_v"]}
    op = _per_electrode(op, path)
    for key, value in given.items():
        if key != "v_dc_v":
            (op if key in OPERATING_KEYS else dev)[key] = value
    device = Device.from_dict(dev)
    # a file (and the CLI) describes a physical device: every field in its physical range
    # (rom.device.field_spec); code may build limits outside it (a vanishing tip body)
    check_physical(device, f" in '{path}'")
    check_derived(device, f" in '{path}'")
    return device, OperatingPoint.from_dict(_one_bias(op))


def check_derived(device: Device, where: str = "") -> None:
    """ParameterError unless the quantities every model is built from are finite and positive:
    the first exact frequency of each plane (rom.modes), each plane's parallel-plate static
    pull-in voltage sqrt(8 k g^3 / (27 eps A)) with k = E I / (L^3 f) (rom.statics), the tip
    mass. Fields each in their physical range can still combine into no device (a tip body
    10^9 times heavier than the beam: no beam mode with a moving end)."""
    ratio = device.tip_mass_kg / (device.density_kg_m3 * device.beam_area_m2 * device.beam_length_m)
    why = (f"tip-body to beam mass ratio {ratio:.3g}, beam length / width {device.beam_length_m / device.beam_width_m:.3g}"
           f", gap / length {device.gap_m / device.beam_length_m:.3g}")
    values = {"tip_mass_kg": device.tip_mass_kg}
    try:
        freqs = first_frequencies_hz(device, 1)
        for plane in (sense_plane(device), drive_plane(device)):
            plane.modes(1)      # the mode shape, normalised to a moving beam end (phi(1) = 1)
    except ValueError as exc:   # a mode that cannot exist (a NumericalFailure of the root search is exit 1)
        raise ParameterError(f"device{where}: no first beam mode ({exc}; {why}): not a physical device") from None
    for axis, plane, second_moment in (("sense", sense_plane(device), device.second_moment_z_m4),
                                       ("drive", drive_plane(device), device.second_moment_y_m4)):
        k = device.youngs_modulus_pa * second_moment / (device.beam_length_m**3 * static_flexibility(plane))
        values[f"{axis}_hz"] = float(freqs[axis][0])
        values[f"{axis}_pullin_v"] = math.sqrt(8 * k * device.gap_m**3 / (27 * device.permittivity_f_m
                                                                          * device.electrode_area_m2))
    for name, value in values.items():
        if not (math.isfinite(value) and value > 0):
            raise ParameterError(f"device{where}: {name} = {value!r}, must be finite and > 0 ({why}): not a "
                                 "physical device")


def _per_electrode(op: dict[str, Any], path: Any) -> dict[str, Any]:
    """The operating keys with a bias per electrode: ``v_dc_v`` is the default of both
    (DeviceParams' vocabulary: ``v_dc_v`` with ``v_dc_drive_v`` is sense + drive)."""
    if "v_dc_v" not in op:
        return dict(op)
    if "v_dc_sense_v" in op:
        raise ParameterError(f"parameter file '{path}': v_dc_v = {op['v_dc_v']!r} with v_dc_sense_v = "
                             f"{op['v_dc_sense_v']!r}: give one bias for both electrodes or the two biases")
    rest = {k: v for k, v in op.items() if k != "v_dc_v"}
    return {"v_dc_sense_v": op["v_dc_v"], "v_dc_drive_v": op.get("v_dc_drive_v", op["v_dc_v"])} | rest


def _one_bias(op: dict[str, Any]) -> dict[str, Any]:
    """Equal electrode biases as one ``v_dc_v`` (OperatingPoint takes one or both)."""
    if "v_dc_sense_v" in op and op.get("v_dc_sense_v") == op.get("v_dc_drive_v"):
        rest = {k: v for k, v in op.items() if k not in ("v_dc_sense_v", "v_dc_drive_v")}
        return {"v_dc_v": op["v_dc_sense_v"]} | rest
    return op


def _tables(path: str | Path | Any) -> tuple[dict[str, Any], dict[str, Any]]:
    """The file's device fields and operating-point keys, as two dicts."""
    try:
        data = tomllib.loads(_read_text(path))
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"parameter file '{path}' is not valid TOML: {exc}") from None
    extra = [k for k in data if k not in ("device", "operating")]
    if extra or "device" not in data:
        raise ParameterError(f"parameter file '{path}' must hold one table [device] (and optionally one [operating])"
                             + (f"; found '{extra[0]}'" if extra else ""))
    for name in data:
        if not isinstance(data[name], dict):
            raise ParameterError(f"parameter file '{path}': '{name}' must be a table [{name}]")
    dev = dict(data["device"])
    if "operating" not in data:  # today's single table: the operating point inside [device]
        check_known(dev, _FIELD_NAMES)
        return {k: v for k, v in dev.items() if k in DEVICE_FIELDS}, {k: v for k, v in dev.items()
                                                                    if k in OPERATING_KEYS}
    op = dict(data["operating"])
    for k in dev:
        if k in OPERATING_KEYS:
            where = "given in both [device] and [operating]" if k in op else "in [device]"
            raise ParameterError(f"parameter file '{path}': operating-point key '{k}' {where}; with an "
                                 f"[operating] table it belongs there only")
    return dev, op


def device_toml(device: Device, op: OperatingPoint) -> str:
    """TOML text with the tables [device] and [operating], as :func:`load_device` reads it."""
    return tomli_w.dumps({"device": device.to_dict(), "operating": op.to_dict()})
