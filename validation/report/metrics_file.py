"""The report's metrics.json as a file: its schema (the settings are exactly ReportSettings'
fields, the FEM reference what gyroval regress reads) and its checked loading (a malformed file is
a one-line UsageError naming the option, the file and the place in it)."""

from __future__ import annotations

import dataclasses

from gyroval.rom.model import MAX_MODES
from gyroval.rom.params import DeviceParams
from gyroval.validation.baseline import METRIC_SCHEMA, NUMBER_OR_NULL as _NUMBER_OR_NULL, check_document, read_json
from gyroval.validation.report.settings import ReportSettings
from gyroval.validation.scoring.errors import EXTREMA


_FIELD_TYPES = {"int": {"type": "integer"}, "float": {"type": "number"}, "bool": {"type": "boolean"},
                "float | None": _NUMBER_OR_NULL,
                "tuple[float, ...]": {"type": "array", "items": {"type": "number"}},
                "tuple[int, ...]": {"type": "array", "items": {"type": "integer"}}}


#: the report settings a metrics file may hold: exactly ReportSettings' fields and types
_SETTINGS = {"type": "object", "additionalProperties": False,
             "properties": {f.name: _FIELD_TYPES.get(f.type, {}) for f in dataclasses.fields(ReportSettings)}}


def _rows(required: tuple[str, ...], **props) -> dict:
    """Schema of a list of table rows, each an object with ``required`` keys of types ``props``."""
    return {"type": "array", "items": {"type": "object", "required": list(required), "properties": props}}


#: what rom_metrics_against_baseline reads from the stored FEM reference
_REFERENCE = {"type": "object", "required": ["linear", "static", "mesh", "frc_checks", "fem_linear_drive_hz"],
              "properties": {
                  "linear": {"type": "object", "required": ["rows"], "properties": {"rows": _rows(
                      ("omega_rad_s", "v_dc_v", "fem_sense_hz", "fem_drive_hz", "method"),
                      omega_rad_s={"type": "number"}, v_dc_v={"type": "number"}, fem_sense_hz=_NUMBER_OR_NULL,
                      fem_drive_hz=_NUMBER_OR_NULL, method={"type": "string"})}},
                  "static": {"type": "object", "required": ["rows", "fem_pullin_v"], "properties": {
                      "fem_pullin_v": _NUMBER_OR_NULL, "rows": _rows(
                          ("v_dc_v", "fem_sense_deflection_m"), v_dc_v={"type": "number"},
                          fem_sense_deflection_m=_NUMBER_OR_NULL)}},
                  "mesh": {"type": "object", "required": ["residual_rel_error"],
                           "properties": {"residual_rel_error": _NUMBER_OR_NULL}},
                  "frc_checks": _rows(
                      ("vac_v", "freq_hz", "rom_x0", "role", "rom_stable", "fem_outcome", "fem_branch",
                       *(f"fem_{k}" for k in EXTREMA)),
                      vac_v={"type": "number"}, freq_hz={"type": "number"},
                      rom_x0={"type": "array", "items": {"type": "number"}, "minItems": 4, "maxItems": 4 * MAX_MODES},
                      role={"type": "string"}, rom_stable={"type": "boolean"}, fem_outcome={"type": ["string", "null"]},
                      fem_branch={"type": "string"}, rom_multiplier=_NUMBER_OR_NULL,
                      departure={"type": ["object", "null"], "properties": {
                          "verdict": {"type": "string"}, "growth_per_period": _NUMBER_OR_NULL}},
                      **{f"fem_{k}": _NUMBER_OR_NULL for k in EXTREMA}),
                  "fem_linear_drive_hz": {"type": "number"}}}


#: a report's metrics.json (what `--metrics` needs) and a baseline (a full metrics.json + tolerances)
METRICS_SCHEMA = {"type": "object", "required": ["metrics"],
                  "properties": {"metrics": {"type": "object", "additionalProperties": METRIC_SCHEMA},
                                 "settings": _SETTINGS, "device": {"type": "object"}, "reference": _REFERENCE}}


BASELINE_SCHEMA = {**METRICS_SCHEMA, "required": ["metrics", "device", "settings", "reference"]}


def report_settings(settings: dict) -> ReportSettings:
    return ReportSettings(**{k: tuple(v) if isinstance(v, list) else v for k, v in settings.items()})


#: the parts of a metrics file checked beyond the schema: they must build
PARTS = {"device": DeviceParams.from_dict, "settings": lambda settings: report_settings(settings)}


def load_json(path: str, option: str) -> dict:
    """The metrics file (``option`` "--metrics") or baseline ("--baseline") at ``path``, checked:
    readable JSON, the schema, finite tolerances, a valid device and settings. Anything wrong is a
    UsageError naming ``option``, the file and the place in it."""
    doc = read_json(path, option)
    check_document(doc, BASELINE_SCHEMA if option == "--baseline" else METRICS_SCHEMA, f"{option} {path}", PARTS)
    return doc


def check_baseline_source(metrics: dict) -> None:
    """A baseline is made from a report's full metrics.json (device, settings, FEM reference)."""
    check_document(metrics, BASELINE_SCHEMA, "--metrics (a baseline needs a report's full metrics.json)", PARTS)
