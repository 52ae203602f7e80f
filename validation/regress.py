"""ROM-accuracy regression against a stored baseline (docs/validation.md, "Regression").

A baseline is a report's metrics.json plus per-metric tolerances. Error metrics (kind
"error") regress when |value| > |baseline| + max(abs, rel |baseline|); count metrics
(kind "count", e.g. points where FEM settled) regress when they drop. A value that is not
finite (NaN, inf) in the run or in the baseline is a regression, a missing one is listed as
missing: neither ever passes. Because the baseline stores the FEM reference results, the ROM
side can be recomputed alone in seconds (no FEM run): `gyroval regress --baseline FILE`.

Files are checked against a JSON schema before use (:func:`load_json`): a malformed file is a
one-line :class:`UsageError` naming the file, the place in it and what is wrong.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math
from pathlib import Path

import jsonschema

from gyroval.rom.errors import UsageError

from gyroval.rom.frc import gyroscope_problem
from gyroval.rom.model import MAX_MODES, GyroscopeROM
from gyroval.rom.params import DeviceParams
from gyroval.rom.interface import RomModel
from gyroval.rom.continuation import periodic_orbit
from gyroval.rom.simulate import orbit_extrema

from .compare import EXTREMA
from .report import ReportSettings, build_metrics, score_check

#: Default tolerances for a new baseline: an error may grow by 5 % of itself or by 1e-8,
#: whichever is larger (run-to-run scatter of the FEM transients' steady state is < 1e-6
#: relative, but the baseline's FEM numbers are fixed, so only the ROM side moves).
DEFAULT_TOLERANCE = {"rel": 0.05, "abs": 1e-8}


_NUMBER_OR_NULL = {"type": ["number", "null"]}
_TOLERANCE = {"type": "object", "minProperties": 1, "additionalProperties": False,
              "properties": {"rel": {"type": "number", "minimum": 0}, "abs": {"type": "number", "minimum": 0}}}
_METRIC = {"type": "object", "required": ["value", "kind"],
           "properties": {"value": _NUMBER_OR_NULL, "kind": {"enum": ["error", "count", "value", "cost"]},
                          "unit": {"type": "string"}, "definition": {"type": "string"}, "tolerance": _TOLERANCE}}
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
                  "properties": {"metrics": {"type": "object", "additionalProperties": _METRIC},
                                 "settings": _SETTINGS, "device": {"type": "object"}, "reference": _REFERENCE}}
BASELINE_SCHEMA = {**METRICS_SCHEMA, "required": ["metrics", "device", "settings", "reference"]}


def load_json(path: str, option: str) -> dict:
    """The metrics file (``option`` "--metrics") or baseline ("--baseline") at ``path``, checked:
    readable JSON, the schema, finite tolerances, a valid device and settings. Anything wrong is a
    UsageError naming ``option``, the file and the place in it."""
    try:
        doc = json.loads(Path(path).read_text())
    except IsADirectoryError:
        raise UsageError(f"{option} {path}: is a directory, not a file") from None
    except OSError as exc:
        raise UsageError(f"{option} {path}: cannot read ({exc.strerror})") from None
    except UnicodeDecodeError:
        raise UsageError(f"{option} {path}: not a text file") from None
    except json.JSONDecodeError as exc:
        raise UsageError(f"{option} {path}: not valid JSON ({exc})") from None
    check_document(doc, BASELINE_SCHEMA if option == "--baseline" else METRICS_SCHEMA, f"{option} {path}")
    return doc


def check_document(doc, schema: dict, name: str) -> None:
    """Raise a one-line UsageError ``"<name>: <where>: <what>"`` unless ``doc`` fits ``schema``."""
    err = jsonschema.exceptions.best_match(jsonschema.Draft202012Validator(schema).iter_errors(doc))
    if err is not None:
        where = "/".join(str(p) for p in err.absolute_path) or "top level"
        if err.validator == "type":
            want = err.validator_value if isinstance(err.validator_value, str) else " or ".join(err.validator_value)
            what = f"expected {want}, got {_json_type(err.instance)}"
        else:
            what = err.message if len(err.message) <= 200 else err.message[:200] + " ..."
        raise UsageError(f"{name}: {where}: {what}")
    for key, m in doc["metrics"].items():
        for k, v in m.get("tolerance", {}).items():
            if not math.isfinite(v):
                raise UsageError(f"{name}: metrics/{key}/tolerance/{k}: {v} is not finite")
    for part, build in (("device", DeviceParams.from_dict), ("settings", report_settings)):
        if part in doc:
            try:
                build(doc[part])
            except ValueError as exc:  # ParameterError (a UsageError) or a ReportSettings range check
                raise UsageError(f"{name}: {part}: {exc}") from None


def _json_type(obj) -> str:
    return {dict: "an object", list: "a list", str: "a string", bool: "a boolean", type(None): "null",
            int: "a number", float: "a number"}.get(type(obj), type(obj).__name__)


def report_settings(settings: dict) -> ReportSettings:
    return ReportSettings(**{k: tuple(v) if isinstance(v, list) else v for k, v in settings.items()})


def _finite(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def make_baseline(metrics: dict, tolerance: dict = DEFAULT_TOLERANCE) -> dict:
    """A baseline from a report's full metrics.json: every error/count metric with a finite value
    gets a tolerance (one that is undefined in the run, e.g. a relative deflection at V_DC = 0,
    cannot be checked and gets none)."""
    check_document(metrics, BASELINE_SCHEMA, "--metrics (a baseline needs a report's full metrics.json)")
    base = copy.deepcopy(metrics)
    for m in base["metrics"].values():
        if m["kind"] in ("error", "count") and _finite(m["value"]):
            m["tolerance"] = dict(tolerance)
    return base


def compare_to_baseline(run: dict, baseline: dict) -> dict:
    """{"checked": [...], "worse": [{metric, value, baseline, allowed, reason}], "missing": [...]}.

    Every baseline metric with a tolerance is checked; ``reason`` is "worse", "not finite" (the
    run's value is NaN or inf) or "baseline not finite" (the baseline's value is null, NaN or inf).
    """
    checked, worse, missing = [], [], []
    for name, b in baseline["metrics"].items():
        if "tolerance" not in b:
            continue
        r = run["metrics"].get(name)
        value = None if r is None else r["value"]
        if not _finite(b["value"]):
            worse.append({"metric": name, "value": value, "baseline": b["value"], "allowed": None,
                          "reason": "baseline not finite"})
            continue
        if value is None:
            missing.append(name)
            continue
        checked.append(name)
        if not _finite(value):
            worse.append({"metric": name, "value": value, "baseline": b["value"], "allowed": None,
                          "reason": "not finite"})
            continue
        tol = b["tolerance"]
        if b["kind"] == "error":
            allowed = abs(b["value"]) + max(tol.get("abs", 0.0), tol.get("rel", 0.0) * abs(b["value"]))
            if abs(value) > allowed:
                worse.append({"metric": name, "value": value, "baseline": b["value"], "allowed": allowed,
                              "reason": "worse"})
        elif b["kind"] == "count" and value < b["value"]:
            worse.append({"metric": name, "value": value, "baseline": b["value"], "allowed": b["value"],
                          "reason": "worse"})
    return {"checked": checked, "worse": worse, "missing": missing}


def summary_lines(result: dict) -> list[str]:
    """The text of `gyroval regress`: a count, then one line per worse or missing metric."""
    def g(v) -> str:
        return "null" if v is None else f"{v:.6g}"

    lines = [f"{len(result['checked'])} metrics checked, {len(result['worse'])} worse than the baseline"]
    for w in result["worse"]:
        if w["reason"] == "worse":
            lines.append(f"WORSE {w['metric']}: {g(w['value'])} vs baseline {g(w['baseline'])} "
                         f"(allowed {g(w['allowed'])})")
        elif w["reason"] == "not finite":
            lines.append(f"WORSE {w['metric']}: {g(w['value'])} is not finite (baseline {g(w['baseline'])})")
        else:
            lines.append(f"WORSE {w['metric']}: the baseline's value {g(w['baseline'])} is not finite "
                         f"(a baseline must hold a number for every metric with a tolerance)")
    return lines + [f"missing {k}" for k in result["missing"]]


def rom_metrics_against_baseline(baseline: dict, params: DeviceParams | None = None,
                                 rom: GyroscopeROM | None = None) -> dict:
    """Recompute the ROM side of the baseline's metrics against its stored FEM reference (the ROM
    with the baseline's ``modes``[0] modes per plane, and the per-N errors for all its ``modes``)."""
    params = params or DeviceParams.from_dict(baseline["device"])
    modes = list(baseline.get("modes") or [1])
    rom = rom or GyroscopeROM(params, n_modes=modes[0])
    model, op = RomModel.of_rom(rom), params.operating   # its statics and frequencies: the protocol's
    ref = copy.deepcopy(baseline["reference"])
    lin = ref["linear"]
    for row in lin["rows"]:
        f = model.frequencies(op.replace(omega_rad_s=row["omega_rad_s"], v_dc_v=row["v_dc_v"]))
        for ax in ("sense", "drive"):
            row[f"rom_{ax}_hz"] = getattr(f, f"{ax}_hz")
            row[f"{ax}_rel_diff"] = (row[f"rom_{ax}_hz"] / row[f"fem_{ax}_hz"] - 1) if row[f"fem_{ax}_hz"] else None
    stat = ref["static"]
    for row in stat["rows"]:
        st = model.statics(op.replace(v_dc_v=row["v_dc_v"]))
        d = st.sense_deflection_m if st.has_equilibrium else None
        row["rom_sense_deflection_m"] = d
        row["rel_diff"] = (d / row["fem_sense_deflection_m"] - 1) if d and row["fem_sense_deflection_m"] else None
    stat["rom_pullin_v"] = model.statics(op).pullin_voltage_v
    stat["pullin_rel_diff"] = stat["rom_pullin_v"] / stat["fem_pullin_v"] - 1 if stat.get("fem_pullin_v") else None
    ratio = model.frequencies(op).drive_hz / ref["fem_linear_drive_hz"]
    problem = gyroscope_problem(rom)
    checks = []
    for row in ref["frc_checks"]:
        par = rom.par(row["freq_hz"], row["vac_v"])
        try:  # the current ROM's orbit at this point, from the stored orbit
            x = periodic_orbit(problem, par, x_guess=row["rom_x0"])
            row.update({f"rom_{k}": v for k, v in orbit_extrema(rom, x, par).items()})
            row["rom_x0"] = list(x)
        except (RuntimeError, FloatingPointError):  # the ROM lost this orbit: its metrics go missing
            row.update({f"rom_{k}": float("nan") for k in EXTREMA})
        checks.append(score_check(rom, problem, row, ratio))
    frc = {"curves": [], "checks": checks, "fem_linear_drive_hz": ref["fem_linear_drive_hz"],
           "folds": ref.get("fem_folds") or [], "modes": modes}
    settings = report_settings(baseline["settings"])
    # the --rate section's metrics are the stored ones (not recomputed here: `regress --metrics` guards them)
    return build_metrics(params, settings, lin, stat, {**ref["mesh"], "rows": []}, frc, {}, rate=ref.get("rate"))

