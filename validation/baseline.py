"""Regression against a stored baseline (docs/validation.md, "Regression"): the file checks, the
baseline made from a metrics file, the comparison. Knows no producer of metrics: the report's
and the envelope's file formats pass their own schema and part checks.

A baseline is a metrics file plus per-metric tolerances. Error metrics (kind
"error") regress when |value| > |baseline| + max(abs, rel |baseline|); count metrics
(kind "count", e.g. points where FEM settled) regress when they drop. ``abs`` is the metric's
noise floor (:func:`noise_floor`: what the run's own residuals cannot resolve), so a change
within the noise never reads as a regression and a 10 % change of a metric above ten floors
always does. A value that is not
finite (NaN, inf) in the run or in the baseline is a regression, a missing one is listed as
missing: neither ever passes. Because the baseline stores the FEM reference results, the ROM
side can be recomputed alone in seconds (no FEM run): `gyroval regress --baseline FILE`.

Files are checked against a JSON schema before use (:func:`check_document`): a malformed file is
a one-line :class:`UsageError` naming the file, the place in it and what is wrong.
"""

from __future__ import annotations

import copy
import json
import math
import re
from pathlib import Path
from typing import Callable

import jsonschema

from gyroval.rom.errors import UsageError


#: Default tolerances for a new baseline: an error may grow by 5 % of itself or by its noise
#: floor (at least 1e-8: eigen and static solves repeat to 2e-11 relative across OpenBLAS kernels,
#: docs/validation.md "Across machines")
DEFAULT_TOLERANCE = {"rel": 0.05, "abs": 1e-8}

#: accuracy of a Floquet multiplier from the FEM's finite-difference Arnoldi projection
#: (docs/fem-model.md); a ROM - FEM multiplier difference cannot resolve less than twice it
MULTIPLIER_ACCURACY = 1e-5

#: the leading multiplier also moves with the orbit's end point, which the Newton stop leaves
#: anywhere within the orbit tolerance: at 4 elements, 300 steps, orbit_tol 5e-8 it moved by up to
#: 1.4e-4 between OpenBLAS kernels and 1.1e-4 between two Newton end points (docs/validation.md,
#: "Across machines"), 2.9e3 x orbit_tol; the floor is about twice that spread
MULTIPLIER_TOL_GAIN = 5e3

#: an orbit with fixed-point residual r = ||P(z) - z|| / ||z|| has amplitudes good to about
#: r / (1 - |mu|); the checked orbits keep |mu| <= 0.99, so the amplitude noise is <= 100 r
ORBIT_RESIDUAL_GAIN = 100.0


NUMBER_OR_NULL = {"type": ["number", "null"]}


_TOLERANCE = {"type": "object", "minProperties": 1, "additionalProperties": False,
              "properties": {"rel": {"type": "number", "minimum": 0}, "abs": {"type": "number", "minimum": 0},
                             "floor": {"type": "string"}}}


METRIC_SCHEMA = {"type": "object", "required": ["value", "kind"],
           "properties": {"value": NUMBER_OR_NULL, "kind": {"enum": ["error", "count", "value", "cost"]},
                          "unit": {"type": "string"}, "definition": {"type": "string"}, "tolerance": _TOLERANCE}}

#: what every metrics file and baseline holds, whoever produced it: a table of metrics
_METRICS_TABLE = {"type": "object", "required": ["metrics"],
                  "properties": {"metrics": {"type": "object", "additionalProperties": METRIC_SCHEMA}}}


def read_json(path: str, option: str):
    """The JSON document at ``path`` (``option`` names it in errors: "--metrics", "--baseline");
    an unreadable file or invalid JSON is a UsageError naming ``option`` and the file."""
    try:
        return json.loads(Path(path).read_text())
    except IsADirectoryError:
        raise UsageError(f"{option} {path}: is a directory, not a file") from None
    except OSError as exc:
        raise UsageError(f"{option} {path}: cannot read ({exc.strerror})") from None
    except UnicodeDecodeError:
        raise UsageError(f"{option} {path}: not a text file") from None
    except json.JSONDecodeError as exc:
        raise UsageError(f"{option} {path}: not valid JSON ({exc})") from None


def check_document(doc, schema: dict, name: str, parts: dict[str, Callable[[dict], object]] | None = None) -> None:
    """Raise a one-line UsageError ``"<name>: <where>: <what>"`` unless ``doc`` fits ``schema``,
    its tolerances are finite and each of its ``parts`` present (``{"device": DeviceParams.from_dict}``)
    builds without a ValueError. Every document is first checked as a table of metrics (each an
    object with ``kind`` and ``value``), whatever ``schema`` says."""
    for sch in (_METRICS_TABLE, schema):
        err = jsonschema.exceptions.best_match(jsonschema.Draft202012Validator(sch).iter_errors(doc))
        if err is not None:
            raise UsageError(f"{name}: {_schema_error(err)}")
    for key, m in doc["metrics"].items():
        for k, v in m.get("tolerance", {}).items():
            if k != "floor" and not math.isfinite(v):
                raise UsageError(f"{name}: metrics/{key}/tolerance/{k}: {v} is not finite")
    for part, build in (parts or {}).items():
        if part in doc:
            try:
                build(doc[part])
            except ValueError as exc:  # ParameterError (a UsageError) or a ReportSettings range check
                raise UsageError(f"{name}: {part}: {exc}") from None


def _schema_error(err) -> str:
    where = "/".join(str(p) for p in err.absolute_path) or "top level"
    if err.validator == "type":
        want = err.validator_value if isinstance(err.validator_value, str) else " or ".join(err.validator_value)
        return f"{where}: expected {want}, got {_json_type(err.instance)}"
    return f"{where}: {err.message if len(err.message) <= 200 else err.message[:200] + ' ...'}"


def check_baseline(doc: dict, name: str) -> None:
    """A baseline (already through :func:`check_document`) that can check something: at least one
    metric, and a tolerance on every error or count metric with a finite value (what
    :func:`make_baseline` gives); otherwise a one-line UsageError naming the key."""
    if not doc["metrics"]:
        raise UsageError(f"{name}: metrics: the table is empty (a baseline must hold metrics to check)")
    for key, m in doc["metrics"].items():
        if m["kind"] in ("error", "count") and _finite(m["value"]) and "tolerance" not in m:
            raise UsageError(f"{name}: metrics/{key}: {m['kind']} metric without a tolerance (a baseline "
                             f"gives every finite error and count one: gyroval regress --create)")


def _json_type(obj) -> str:
    return {dict: "an object", list: "a list", str: "a string", bool: "a boolean", type(None): "null",
            int: "a number", float: "a number"}.get(type(obj), type(obj).__name__)


def _finite(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


#: a fold frequency difference of the model-form section (solid.fold<i>.<pair>.<mode>.<vac>, Hz)
#: resolves no less than 10 x the fold locator's vertex tolerance (fem.solid.folds, 1e-4 Hz)
SOLID_FOLD_FLOOR_HZ = 1e-3
_SOLID_FOLD = re.compile(r"^solid\.fold\d+\.[a-z_]+\.(?:equal_freq|detuning)\.vac.*$")

#: every multiplier difference: the report's, the solid section's (ROM, beam and calibrated ROM
#: against FEM or solid multipliers) and each N's
_MULTIPLIER = re.compile(r"(?:^|\.)frc\.max_multiplier_diff\.")
_RESIDUAL_OF = re.compile(r"(?:^|\.)frc\.max_rel_err(?:_unstable)?\.(?:abs_freq|detuning)\.(vac.*)$")


def noise_floor(name: str, doc: dict) -> tuple[float, str] | None:
    """(floor, source) of metric ``name`` in metrics file ``doc``: the smallest change its run's own
    residuals resolve (docs/validation.md, "Regression"); None: only DEFAULT_TOLERANCE's abs.

    * ``[<section>.]frc.max_multiplier_diff.*``: 2 MULTIPLIER_ACCURACY (finite-difference
      Arnoldi) or MULTIPLIER_TOL_GAIN x the run's ``settings.orbit_tol``, the larger (the solid
      section's ``solid.frc.max_multiplier_diff.<pair>.*`` too);
    * ``[modes.N<n>.]frc.max_rel_err*.<mode>.<vac>``: ORBIT_RESIDUAL_GAIN x the run's
      ``frc.max_orbit_residual.<vac>`` (the FEM orbits' fixed-point residual);
    * ``frc.transient_vs_orbit_max_rel.*``: the transients' steady-state tolerance ``steady_rtol``;
    * ``solid.fold<i>.<pair>.<mode>.<vac>`` (Hz): SOLID_FOLD_FLOOR_HZ.
    """
    metrics, settings = doc["metrics"], doc.get("settings") or {}
    if _SOLID_FOLD.match(name):
        return SOLID_FOLD_FLOOR_HZ, "10 x the fold locator's vertex tolerance (fem.solid.folds)"
    if _MULTIPLIER.search(name):
        tol = settings.get("orbit_tol")
        if _finite(tol) and MULTIPLIER_TOL_GAIN * tol > 2 * MULTIPLIER_ACCURACY:
            return MULTIPLIER_TOL_GAIN * tol, f"{MULTIPLIER_TOL_GAIN:g} x settings.orbit_tol (multiplier spread over Newton end points)"
        return 2 * MULTIPLIER_ACCURACY, "2 x finite-difference Arnoldi multiplier accuracy"
    m = _RESIDUAL_OF.search(name)
    if m:
        res = (metrics.get(f"frc.max_orbit_residual.{m.group(1)}") or {}).get("value")
        if _finite(res):
            return ORBIT_RESIDUAL_GAIN * abs(res), f"{ORBIT_RESIDUAL_GAIN:g} x frc.max_orbit_residual.{m.group(1)}"
    if name.startswith("frc.transient_vs_orbit_max_rel.") and _finite(settings.get("steady_rtol")):
        return float(settings["steady_rtol"]), "settings.steady_rtol (transient steady-state tolerance)"
    return None


def make_baseline(metrics: dict, tolerance: dict = DEFAULT_TOLERANCE) -> dict:
    """A baseline from a full metrics file (checked by its producer's schema first): every
    error/count metric with a finite value gets a tolerance, its ``abs`` raised to the metric's
    :func:`noise_floor` (named in ``floor``); one that is undefined in the run, e.g. a relative
    deflection at V_DC = 0, cannot be checked and gets none."""
    base = copy.deepcopy(metrics)
    for name, m in base["metrics"].items():
        if m["kind"] in ("error", "count") and _finite(m["value"]):
            m["tolerance"] = dict(tolerance)
            floor = noise_floor(name, metrics) if m["kind"] == "error" else None
            if floor is not None and floor[0] > m["tolerance"].get("abs", 0.0):
                m["tolerance"] |= {"abs": floor[0], "floor": floor[1]}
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
    if not result["checked"]:
        lines.append("FAILED: no metric was checked (a regression that checks nothing passes nothing)")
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
