"""ROM-accuracy regression against a stored baseline (docs/validation.md, "Regression").

A baseline is a report's metrics.json plus per-metric tolerances. Error metrics (kind
"error") regress when |value| > |baseline| + max(abs, rel |baseline|); count metrics
(kind "count", e.g. points where FEM settled) regress when they drop. Because the
baseline stores the FEM reference results, the ROM side can be recomputed alone in
seconds (no FEM run): `gyroval regress --baseline FILE`.
"""

from __future__ import annotations

import copy
import json
from pathlib import Path

from gyroval.rom.frequencies import linear_frequencies
from gyroval.rom.frc import gyroscope_problem
from gyroval.rom.model import GyroscopeROM
from gyroval.rom.params import DeviceParams
from gyroval.rom.statics import static_equilibrium
from gyroval.rom.continuation import periodic_orbit
from gyroval.rom.simulate import orbit_extrema

from .compare import EXTREMA
from .report import ReportSettings, build_metrics, score_check

#: Default tolerances for a new baseline: an error may grow by 5 % of itself or by 1e-8,
#: whichever is larger (run-to-run scatter of the FEM transients' steady state is < 1e-6
#: relative, but the baseline's FEM numbers are fixed, so only the ROM side moves).
DEFAULT_TOLERANCE = {"rel": 0.05, "abs": 1e-8}


def load_json(path: str, option: str) -> dict:
    try:
        return json.loads(Path(path).read_text())
    except OSError as exc:
        raise ValueError(f"{option} {path}: cannot read ({exc.strerror})") from None
    except json.JSONDecodeError as exc:
        raise ValueError(f"{option} {path}: not valid JSON ({exc})") from None


def make_baseline(metrics: dict, tolerance: dict = DEFAULT_TOLERANCE) -> dict:
    """A baseline from a report's metrics.json: every error/count metric gets a tolerance."""
    base = copy.deepcopy(metrics)
    for m in base["metrics"].values():
        if m["kind"] in ("error", "count"):
            m["tolerance"] = dict(tolerance)
    return base


def compare_to_baseline(run: dict, baseline: dict) -> dict:
    """{"checked": [...], "worse": [{metric, value, baseline, allowed}], "missing": [...]}."""
    checked, worse, missing = [], [], []
    for name, b in baseline["metrics"].items():
        if "tolerance" not in b or b["value"] is None:
            continue
        r = run["metrics"].get(name)
        if r is None or r["value"] is None:
            missing.append(name)
            continue
        checked.append(name)
        tol = b["tolerance"]
        if b["kind"] == "error":
            allowed = abs(b["value"]) + max(tol.get("abs", 0.0), tol.get("rel", 0.0) * abs(b["value"]))
            if abs(r["value"]) > allowed:
                worse.append({"metric": name, "value": r["value"], "baseline": b["value"], "allowed": allowed})
        elif b["kind"] == "count" and r["value"] < b["value"]:
            worse.append({"metric": name, "value": r["value"], "baseline": b["value"], "allowed": b["value"]})
    return {"checked": checked, "worse": worse, "missing": missing}


def rom_metrics_against_baseline(baseline: dict, params: DeviceParams | None = None,
                                 rom: GyroscopeROM | None = None) -> dict:
    """Recompute the ROM side of the baseline's metrics against its stored FEM reference."""
    params = params or DeviceParams.from_dict(baseline["device"])
    rom = rom or GyroscopeROM(params)
    ref = copy.deepcopy(baseline["reference"])
    lin = ref["linear"]
    for row in lin["rows"]:
        p = params.replace(omega_rad_s=row["omega_rad_s"], v_dc_v=row["v_dc_v"])
        f = linear_frequencies(p, rom.at_operating_point(omega_rad_s=p.omega_rad_s, v_dc_v=p.v_dc_v))
        for ax in ("sense", "drive"):
            row[f"rom_{ax}_hz"] = f[f"{ax}_hz"]
            row[f"{ax}_rel_diff"] = (f[f"{ax}_hz"] / row[f"fem_{ax}_hz"] - 1) if row[f"fem_{ax}_hz"] else None
    stat = ref["static"]
    for row in stat["rows"]:
        st = static_equilibrium(rom, row["v_dc_v"])
        d = st.sense.deflection_m if st.has_equilibrium else None
        row["rom_sense_deflection_m"] = d
        row["rel_diff"] = (d / row["fem_sense_deflection_m"] - 1) if d and row["fem_sense_deflection_m"] else None
    stat["rom_pullin_v"] = static_equilibrium(rom).pullin_voltage_v
    stat["pullin_rel_diff"] = stat["rom_pullin_v"] / stat["fem_pullin_v"] - 1 if stat.get("fem_pullin_v") else None
    ratio = linear_frequencies(params, rom)["drive_hz"] / ref["fem_linear_drive_hz"]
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
    frc = {"curves": [], "checks": checks, "fem_linear_drive_hz": ref["fem_linear_drive_hz"]}
    settings = ReportSettings(**{k: tuple(v) if isinstance(v, list) else v for k, v in baseline["settings"].items()})
    return build_metrics(params, settings, lin, stat, {**ref["mesh"], "rows": []}, frc, {})

