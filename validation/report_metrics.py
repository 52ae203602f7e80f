"""metrics.json of the report: every number with its unit, definition and kind
(error, value, count, cost); definitions in docs/validation.md. gyroval regress recomputes
the ROM side of these with :func:`build_metrics`."""

from __future__ import annotations

import math
from dataclasses import asdict

from . import compare
from .tasks import code_version

METRICS_VERSION = 1


def _metric(value, unit: str, definition: str, kind: str = "value") -> dict:
    v = None if value is None or (isinstance(value, float) and not math.isfinite(value)) else float(value)
    return {"value": v, "unit": unit, "definition": definition, "kind": kind}



def sweep_metrics(sweeps: dict) -> dict[str, dict]:
    """The sweep section's metrics (docs/validation.md, "Sweeps")."""
    m: dict[str, dict] = {}
    if not sweeps or sweeps.get("skipped"):
        return m
    tag = f"vac{sweeps['vac_v']:g}"
    f_lo, f_hi = sweeps["rom_folds_hz"]
    ratio = sweeps["freq_ratio_rom_over_fem"]
    m[f"sweep.rom_fold_width_hz.{tag}"] = _metric(f_hi - f_lo, "Hz", "ROM hysteresis width: upper - lower fold frequency")
    for model, name in (("fem", "FEM"), ("rom", "ROM")):
        r = sweeps[model]
        for d, fold, word in (("up", f_hi, "upper"), ("down", f_lo, "lower")):
            j = r[f"{d}_jump_hz"]
            m[f"sweep.{model}_{d}_jump_hz.{tag}"] = _metric(j, "Hz", f"{name} {d}-sweep jump frequency (bisected)")
            diff = None if j is None else (j * ratio if model == "fem" else j) - fold
            m[f"sweep.{model}_{d}_jump_minus_rom_fold_hz.{tag}"] = _metric(
                diff, "Hz", f"{name} {d}-sweep jump minus the ROM's {word} fold"
                + (" (FEM at equal detuning: jump x f_lin,ROM / f_lin,FEM)" if model == "fem" else
                   " (the sweep protocol's own delay and resolution)"), "error" if model == "fem" else "value")
        m[f"sweep.{model}_width_hz.{tag}"] = _metric(r["width_hz"], "Hz", f"{name} hysteresis width: up jump - down jump")
        m[f"sweep.{model}_periods.{tag}"] = _metric(r["up"]["periods"] + r["down"]["periods"], "count",
                                                    f"{name} forcing periods integrated by both sweeps", "cost")
        m[f"sweep.{model}_steps.{tag}"] = _metric(len(r["up"]["steps"]) + len(r["down"]["steps"]), "count",
                                                  f"{name} sweep steps (grid + bisection), both directions", "cost")
    return m


def build_metrics(params, settings, lin, stat, mesh, frc, timings, sweeps: dict | None = None) -> dict:
    """metrics.json: every number with unit and definition (docs/validation.md)."""
    m: dict[str, dict] = {}
    for r in lin["rows"]:
        tag = f"omega{r['omega_rad_s']:g}_vdc{r['v_dc_v']:g}"
        for ax in ("sense", "drive"):
            m[f"linear.{ax}_rel_diff.{tag}"] = _metric(
                r[f"{ax}_rel_diff"], "1", f"ROM/FEM - 1 of the first {ax} frequency at Omega = {r['omega_rad_s']:g} rad/s, "
                f"V_DC = {r['v_dc_v']:g} V ({r['method']})", "error")
        if r.get("exact_sense_hz"):
            for ax in ("sense", "drive"):
                m[f"linear.fem_vs_exact_{ax}.{tag}"] = _metric(
                    r[f"fem_{ax}_hz"] / r[f"exact_{ax}_hz"] - 1, "1",
                    f"FEM/exact - 1 of the first {ax} frequency (mesh error)", "error")
    for r in stat["rows"]:
        m[f"static.sense_deflection_rel_diff.vdc{r['v_dc_v']:g}"] = _metric(
            r["rel_diff"], "1", f"ROM/FEM - 1 of the static CoM deflection (sense) at V_DC = {r['v_dc_v']:g} V", "error")
    m["static.pullin_rel_diff"] = _metric(stat["pullin_rel_diff"], "1", "ROM/FEM - 1 of the static pull-in voltage",
                                          "error")
    m["static.rom_pullin_v"] = _metric(stat["rom_pullin_v"], "V", "ROM static pull-in voltage (closed form)")
    m["static.fem_pullin_v"] = _metric(stat["fem_pullin_v"], "V", "FEM static pull-in voltage (bisection)")
    m["mesh.residual_rel_error"] = _metric(mesh["residual_rel_error"], "1",
                                           "FEM first-frequency error vs exact at the validation mesh", "error")

    for c in frc["curves"]:
        for i, sp in enumerate(sorted((sp for sp in c["special_points"] if sp["type"] == "fold"),
                                      key=lambda s: s["freq_hz"])):
            m[f"frc.rom_fold{i + 1}_hz.vac{c['vac_v']:g}"] = _metric(sp["freq_hz"], "Hz", "ROM fold frequency")
    for vac in settings.vacs:
        rows = [r for r in frc["checks"] if r["vac_v"] == vac]
        for mode in ("abs_freq", "detuning"):
            # every stable point where FEM settled counts; one without its error makes the max missing
            errs = [(r.get(mode) or {}).get("max_rel") for r in rows if r["rom_stable"] and r["fem_outcome"] == "steady"]
            m[f"frc.max_rel_err.{mode}.vac{vac:g}"] = _metric(
                compare.max_abs(errs), "1",
                f"largest |FEM - ROM| / orbit scale over the stable checked points where FEM reached "
                f"steady state, v_ac = {vac:g} V "
                f"({'equal excitation frequency' if mode == 'abs_freq' else 'equal detuning'})", "error")
        stable_rows = [r for r in rows if r["rom_stable"]]
        m[f"frc.stable_points_steady.vac{vac:g}"] = _metric(
            sum(r["fem_outcome"] == "steady" for r in stable_rows), "count", "stable ROM points where FEM settled", "count")
        m[f"frc.points_checked.vac{vac:g}"] = _metric(len(rows), "count", "ROM points checked by FEM transients", "count")
        m[f"frc.rom_orbits_found.vac{vac:g}"] = _metric(
            sum(all(math.isfinite(r[f"rom_{k}"]) for k in compare.EXTREMA) for r in rows), "count",
            "checked points at which the ROM has its orbit (a regressed ROM may lose some)", "count")
        unst = [r for r in rows if not r["rom_stable"] and r.get("departure")]
        m[f"frc.unstable_starts_left.vac{vac:g}"] = _metric(
            sum(r["departure"]["verdict"].startswith("left to") for r in unst), "count",
            "FEM runs started on unstable ROM orbits that left them and settled on a stable branch", "count")
        for r in unst:
            if r["role"] == "unstable" and r["departure"]["growth_per_period"]:
                m[f"frc.unstable_growth_rel_diff.vac{vac:g}"] = _metric(
                    (r["departure"]["growth_per_period"] - 1) / (r["rom_multiplier"] - 1) - 1, "1",
                    "FEM growth rate per period of the departure from the mid-branch unstable ROM orbit "
                    "relative to the ROM's (mu - 1), minus 1 (not recomputed by gyroval regress)")
        both = {r["fem_branch"] for r in rows if r["role"].startswith("bistable")}
        m[f"frc.bistable_branches_reached.vac{vac:g}"] = _metric(
            len(both & {"lower", "upper"}), "count", "stable branches of the bistable band on which FEM settled",
            "count")
    m.update(sweep_metrics(sweeps))
    for k, v in timings.items():
        m[f"cost.{k.lower().replace(' ', '_')}_s"] = _metric(v, "s", f"wall time: {k}", "cost")
    reference = {"linear": lin, "static": stat, "mesh": {k: v for k, v in mesh.items() if k != "rows"},
                 "frc_checks": frc["checks"], "fem_linear_drive_hz": frc["fem_linear_drive_hz"]}
    if sweeps:
        reference["sweeps"] = sweeps
    return {"metrics_version": METRICS_VERSION, "code_version": code_version(), "device": params.to_dict(),
            "settings": asdict(settings), "metrics": m, "reference": reference}
