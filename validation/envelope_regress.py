"""The envelope in the baseline format of validation.regress (docs/validation.md, "Envelope").

envelope_metrics.json holds one metric per point and N (``envelope.worst_rel_error.N<n>.<where>``,
kind "error"; a point that is no longer scored makes it missing) and per N the count of points
within tolerance (kind "count"), plus the FEM reference (the FEM results and the reference
ROM's probes they were computed at), so that `gyroval regress --baseline FILE` recomputes the ROM
side alone against it (no FEM run) and compares with validation.regress.compare_to_baseline.
"""

from __future__ import annotations

import copy
import json
from pathlib import Path

from gyroval.rom.errors import UsageError
from gyroval.rom.params import DeviceParams

from .regress import DEFAULT_TOLERANCE, check_document

KIND = "gyroval-envelope"
ENVELOPE_SCHEMA = {"type": "object", "required": ["kind", "metrics", "device", "settings", "reference"],
                   "properties": {"kind": {"const": KIND}, "metrics": {"type": "object"},
                                  "device": {"type": "object"}, "settings": {"type": "object"},
                                  "reference": {"type": "object", "required": ["fem_pullin_v", "points"]}}}
_ORBIT_KEYS = ("outcome", "freq_hz", "p_max", "p_min", "q_max", "q_min", "mu_max")


def _where(p: dict) -> str:
    return f"omega{p['omega_rad_s']:g}_vdc{p['v_dc_v']:g}_vac{p['v_ac_v']:g}"


def _metric(value, unit: str, definition: str, kind: str) -> dict:
    return {"value": value, "unit": unit, "definition": definition, "kind": kind}


def metrics_of(points: list[dict], modes) -> dict[str, dict]:
    m = {}
    for p in points:
        if p["worst_rel_error"] is not None:
            m[f"envelope.worst_rel_error.N{p['modes']}.{_where(p)}"] = _metric(
                p["worst_rel_error"], "1", f"worst |ROM/FEM - 1| of the envelope's errors, N = {p['modes']}, "
                f"{p['outcome']}", "error")
    for n in modes:
        pts = [p for p in points if p["modes"] == n]
        m[f"envelope.points_within_tolerance.N{n}"] = _metric(
            sum(p["within_tolerance"] for p in pts), "count", f"grid points within tolerance, N = {n}", "count")
        m[f"envelope.points_scored.N{n}"] = _metric(
            sum(p["worst_rel_error"] is not None for p in pts), "count", f"grid points scored, N = {n}", "value")
    return m


def envelope_metrics(doc: dict, reference: dict) -> dict:
    """envelope_metrics.json: the metrics, the device, the settings and the FEM reference."""
    return {"kind": KIND, "code_version": doc["code_version"], "device": doc["device"], "settings": doc["settings"],
            "tolerance": doc["tolerance"], "metrics": metrics_of(doc["points"], doc["settings"]["modes"]),
            "reference": reference}


def trim_orbit(o: dict) -> dict:
    return {k: o.get(k) for k in _ORBIT_KEYS}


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
    from .envelope import EnvelopeSettings
    try:
        EnvelopeSettings(**{k: tuple(v) if isinstance(v, list) else v for k, v in doc.get("settings", {}).items()})
    except (TypeError, ValueError) as exc:
        raise UsageError(f"{option} {path}: settings: {exc}") from None
    return doc


def make_baseline(metrics: dict, tolerance: dict = DEFAULT_TOLERANCE) -> dict:
    """A baseline from envelope_metrics.json: every error and count metric gets a tolerance."""
    base = copy.deepcopy(metrics)
    for m in base["metrics"].values():
        if m["kind"] in ("error", "count") and m["value"] is not None:
            m["tolerance"] = dict(tolerance)
    return base


def rom_against_reference(baseline: dict, params: DeviceParams | None = None) -> dict:
    """The envelope's metrics with the ROM recomputed (in this process) against the stored FEM."""
    from .envelope import EnvelopeSettings, score_point
    from .tasks import execute

    params = params or DeviceParams.from_dict(baseline["device"])
    s = EnvelopeSettings(**{k: tuple(v) if isinstance(v, list) else v for k, v in baseline["settings"].items()})
    ref = baseline["reference"]
    points = []
    for rp in ref["points"]:
        dev = params.replace(v_dc_v=rp["v_dc_v"], v_ac_v=rp["v_ac_v"], omega_rad_s=rp["omega_rad_s"]).to_dict()
        fem = ref["fem_by_vdc"][f"{rp['v_dc_v']:g}"]
        for n in s.modes:
            rom = execute("gyroval.validation.envelope_points:rom_point", {"device": dev, "n_modes": n, "probes": False})
            points.append(score_point(rom, rp["rom_ref"], fem["modes"], fem["static"], ref["fem_pullin_v"], rp["orbits"],
                                      (rp["v_dc_v"], rp["v_ac_v"], rp["omega_rad_s"], n), s.tolerance))
    return {"metrics": metrics_of(points, s.modes)}


def regress_command(args) -> tuple[dict, str, bool]:
    """`gyroval regress` on an envelope file: --create writes a baseline from envelope_metrics.json;
    otherwise the run (--metrics, or the ROM recomputed against the baseline's FEM reference) is
    compared with the baseline. Returns (JSON result, text, whether it failed)."""
    from gyroval.validation import cli_checks as checks

    from .regress import compare_to_baseline, summary_lines
    from .tasks import atomic_write_text

    if args.create:
        if Path(args.baseline).is_dir():
            raise UsageError(f"--baseline {args.baseline}: is a directory (--create writes a file)")
        checks.check_out_dir(str(Path(args.baseline).parent), "--baseline")
        base = make_baseline(load(checks.check_input_file(args.metrics, "--metrics"), "--metrics"))
        atomic_write_text(Path(args.baseline), json.dumps(base, indent=1) + "\n")
        n = sum("tolerance" in m for m in base["metrics"].values())
        return ({"baseline": args.baseline, "metrics_with_tolerance": n},
                f"wrote envelope baseline {args.baseline} ({n} metrics with tolerances)", False)
    baseline = load(checks.check_input_file(args.baseline, "--baseline"), "--baseline")
    if args.metrics:
        run = load(checks.check_input_file(args.metrics, "--metrics"), "--metrics")
    else:
        run = rom_against_reference(baseline)
    result = compare_to_baseline(run, baseline)
    return result, "\n".join(summary_lines(result)), bool(result["worse"] or result["missing"])
