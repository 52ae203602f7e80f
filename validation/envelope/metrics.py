"""The envelope in the baseline format of validation.baseline (docs/validation.md, "Envelope").

envelope_metrics.json holds one metric per point and N (``envelope.worst_rel_error.N<n>.<where>``,
kind "error"; a point that is no longer scored makes it missing) and per N the count of points
within tolerance (kind "count"), plus the FEM reference (the FEM results and the reference
ROM's probes they were computed at), so that `gyroval regress --baseline FILE` recomputes the ROM
side alone against it (no FEM run: validation.envelope.rescore) and compares with
validation.baseline.compare_to_baseline.
"""

from __future__ import annotations

import json
from pathlib import Path

from gyroval.rom.errors import UsageError
from gyroval.validation.baseline import check_document
from gyroval.validation.envelope.settings import EnvelopeSettings
from gyroval.validation.scoring.metric import metric


KIND = "gyroval-envelope"


ENVELOPE_SCHEMA = {"type": "object", "required": ["kind", "metrics", "device", "settings", "reference"],
                   "properties": {"kind": {"const": KIND}, "metrics": {"type": "object"},
                                  "device": {"type": "object"}, "settings": {"type": "object"},
                                  "reference": {"type": "object", "required": ["fem_pullin_v", "points"]}}}


_ORBIT_KEYS = ("outcome", "freq_hz", "p_max", "p_min", "q_max", "q_min", "mu_max")


def _where(p: dict) -> str:
    return f"omega{p['omega_rad_s']:g}_vdc{p['v_dc_v']:g}_vac{p['v_ac_v']:g}"


def metrics_of(points: list[dict], modes) -> dict[str, dict]:
    m = {}
    for p in points:
        if p["worst_rel_error"] is not None:
            m[f"envelope.worst_rel_error.N{p['modes']}.{_where(p)}"] = metric(
                p["worst_rel_error"], "1", f"worst |ROM/FEM - 1| of the envelope's errors, N = {p['modes']}, "
                f"{p['outcome']}", "error")
    for n in modes:
        pts = [p for p in points if p["modes"] == n]
        m[f"envelope.points_within_tolerance.N{n}"] = metric(
            sum(p["within_tolerance"] for p in pts), "count", f"grid points within tolerance, N = {n}", "count")
        m[f"envelope.points_scored.N{n}"] = metric(
            sum(p["worst_rel_error"] is not None for p in pts), "count", f"grid points scored, N = {n}", "value")
    return m


def envelope_metrics(doc: dict, reference: dict) -> dict:
    """envelope_metrics.json: the metrics, the device, the settings and the FEM reference."""
    return {"kind": KIND, "code_version": doc["code_version"], "device": doc["device"], "settings": doc["settings"],
            "tolerance": doc["tolerance"], "metrics": metrics_of(doc["points"], doc["settings"]["modes"]),
            "reference": reference}


def trim_orbit(o: dict) -> dict:
    return {k: o.get(k) for k in _ORBIT_KEYS}


_FOLD_KEYS = ("outcome", "freq_hz", "q_pp", "p_pp", "mu_max", "start_freq_hz", "message")


def trim_fold(f: dict) -> dict:
    """A FEM fold continuation's result as the reference keeps it."""
    return {k: f.get(k) for k in _FOLD_KEYS}


def is_envelope_file(path: str | None) -> bool:
    """True if ``path`` is an envelope_metrics.json or an envelope baseline (its "kind")."""
    if not path:
        return False
    try:
        return json.loads(Path(path).read_text()).get("kind") == KIND
    except (OSError, ValueError, AttributeError):
        return False


def load(path: str, option: str) -> dict:
    try:
        doc = json.loads(Path(path).read_text())
    except (OSError, ValueError) as exc:
        raise UsageError(f"{option} {path}: cannot read an envelope baseline ({exc})") from None
    if not isinstance(doc, dict):
        raise UsageError(f"{option} {path}: top level: expected an object")
    # regress.check_document checks a report's settings: the envelope's are EnvelopeSettings
    check_document({k: v for k, v in doc.items() if k != "settings"},
                   {**ENVELOPE_SCHEMA, "required": [k for k in ENVELOPE_SCHEMA["required"] if k != "settings"]},
                   f"{option} {path}")
    try:
        EnvelopeSettings(**{k: tuple(v) if isinstance(v, list) else v for k, v in doc.get("settings", {}).items()})
    except (TypeError, ValueError) as exc:
        raise UsageError(f"{option} {path}: settings: {exc}") from None
    return doc
