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


#: the public name of the metric constructor (for the sections' own metric modules: validation.report_rate)
metric = _metric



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


_DONE = ("steady", "converged")
#: a transient "ends on the orbit" within this relative distance (docs/validation.md)
ON_ORBIT_REL = 1e-4   # a settled FEM result: transient (older baselines) or periodic orbit


def _check_metrics(vac: float, rows: list[dict]) -> dict[str, dict]:
    """The point-by-point metrics of one drive level (docs/validation.md, section 3)."""
    m: dict[str, dict] = {}
    for mode in ("abs_freq", "detuning"):
        # every stable point whose FEM orbit converged counts; one without its error makes the max missing
        errs = [(r.get(mode) or {}).get("max_rel") for r in rows if r["rom_stable"] and r["fem_outcome"] in _DONE]
        m[f"frc.max_rel_err.{mode}.vac{vac:g}"] = _metric(
            compare.max_abs(errs), "1",
            f"largest |FEM - ROM| / orbit scale over the stable checked points where the FEM periodic orbit "
            f"converged, v_ac = {vac:g} V "
            f"({'equal excitation frequency' if mode == 'abs_freq' else 'equal detuning'})", "error")
        unst = [(r.get(mode) or {}).get("max_rel") for r in rows if not r["rom_stable"] and r["fem_outcome"] in _DONE]
        if unst:
            m[f"frc.max_rel_err_unstable.{mode}.vac{vac:g}"] = _metric(
                compare.max_abs(unst), "1", f"as frc.max_rel_err.{mode}, over the unstable checked points", "error")
    stable_rows = [r for r in rows if r["rom_stable"]]
    m[f"frc.stable_points_steady.vac{vac:g}"] = _metric(
        sum(r["fem_outcome"] in _DONE for r in stable_rows), "count",
        "stable ROM points where the FEM periodic orbit converged", "count")
    m[f"frc.points_checked.vac{vac:g}"] = _metric(len(rows), "count", "ROM points checked by FEM periodic orbits",
                                                  "count")
    m[f"frc.fem_orbits_not_converged.vac{vac:g}"] = _metric(
        sum(r["fem_outcome"] == "not-converged" for r in rows), "count",
        "checked points whose FEM orbit solve did not converge (target 0; a point past the FEM's fold, where "
        "the orbit does not exist, is 'beyond-fem-fold' instead)", "value")
    m[f"frc.fem_orbits_beyond_fold.vac{vac:g}"] = _metric(
        sum(r["fem_outcome"] == "beyond-fem-fold" for r in rows), "count",
        "checked points past a FEM fold (the ROM's orbit there has no FEM counterpart)", "value")
    m[f"frc.fem_orbits_beyond_fold_detuned_converged.vac{vac:g}"] = _metric(
        sum((r.get("fem_detuned") or {}).get("outcome") == "converged" for r in rows), "count",
        "of the points past a FEM fold: those whose FEM orbit at equal detuning (FEM frequency f / ratio) "
        "converged (compared in the table's equal-detuning columns)", "value")
    m[f"frc.fem_orbits_converged.vac{vac:g}"] = _metric(
        sum(r["fem_outcome"] in _DONE for r in rows), "count",
        "checked points (stable and unstable) where the FEM periodic orbit converged", "count")
    m[f"frc.rom_orbits_found.vac{vac:g}"] = _metric(
        sum(all(math.isfinite(r[f"rom_{k}"]) for k in compare.EXTREMA) for r in rows), "count",
        "checked points at which the ROM has its orbit (a regressed ROM may lose some)", "count")
    orb = [r for r in rows if r.get("fem_multiplier") is not None and r["fem_outcome"] in _DONE]
    if orb:
        m[f"frc.stability_agreement.vac{vac:g}"] = _metric(
            sum(bool(r.get("stability_agrees")) for r in orb), "count",
            "checked points where the FEM orbit's stability (largest |mu| < 1) equals the ROM's", "count")
        m[f"frc.max_multiplier_diff.vac{vac:g}"] = _metric(
            compare.max_abs(r["fem_multiplier"] - r["rom_multiplier"] for r in orb), "1",
            "largest |max|mu_FEM| - max|mu_ROM|| (largest Floquet multiplier modulus) over the converged "
            "orbits (not recomputed by gyroval regress)", "error")
        m[f"frc.max_orbit_residual.vac{vac:g}"] = _metric(
            max(r["fem_residual"] for r in orb), "1", "largest relative residual ||P(z) - z|| / ||z|| of the "
            "converged FEM orbits")
        m[f"frc.fem_orbit_periods.vac{vac:g}"] = _metric(
            sum(r.get("fem_periods") or 0 for r in rows), "count",
            "one-period FEM integrations of all orbit solves (Newton + multipliers)", "cost")
    m.update(_transient_metrics(vac, rows))
    both = {r["fem_branch"] for r in rows if r["role"].startswith("bistable")}
    m[f"frc.bistable_branches_reached.vac{vac:g}"] = _metric(
        len(both & {"lower", "upper"}), "count", "stable branches of the bistable band on which FEM settled",
        "count")
    return m


def _transient_metrics(vac: float, rows: list[dict]) -> dict[str, dict]:
    """The plain transients at a few check points against the FEM orbits."""
    m: dict[str, dict] = {}
    tr = [r for r in rows if r.get("transient") and r["rom_stable"]]
    if tr:
        m[f"frc.transient_vs_orbit_max_rel.vac{vac:g}"] = _metric(
            compare.max_abs(((r["transient"].get("vs_orbit") or {}).get("max_rel")) for r in tr), "1",
            "largest |transient - FEM orbit| / orbit scale of the extrema at the stable points with a plain "
            "transient (its last period; not recomputed by gyroval regress)", "error")
        m[f"frc.transients_on_orbit.vac{vac:g}"] = _metric(
            sum(((r["transient"].get("vs_orbit") or {}).get("max_rel") or 1.0) <= ON_ORBIT_REL for r in tr), "count",
            f"stable points whose plain transient ended within {ON_ORBIT_REL:g} of the orbit scale of the FEM orbit "
            "(FEM-ROM differences are ~1e-4 .. 1e-3)", "count")
    unst = [r for r in rows if not r["rom_stable"] and r.get("departure")]
    if unst:
        m[f"frc.unstable_starts_left.vac{vac:g}"] = _metric(
            sum(r["departure"]["verdict"].startswith("left to") for r in unst), "count",
            "FEM runs started on unstable ROM orbits that left them and settled on a stable branch", "count")
    for r in unst:
        if r["role"] == "unstable" and r["departure"]["growth_per_period"]:
            m[f"frc.unstable_growth_rel_diff.vac{vac:g}"] = _metric(
                (r["departure"]["growth_per_period"] - 1) / (r["rom_multiplier"] - 1) - 1, "1",
                "FEM growth rate per period of the departure from the mid-branch unstable ROM orbit "
                "relative to the ROM's (mu - 1), minus 1 (not recomputed by gyroval regress)")
            m[f"frc.unstable_growth_vs_fem_multiplier_rel_diff.vac{vac:g}"] = _metric(
                r["departure"].get("growth_vs_fem_rel_diff"), "1",
                "the same growth rate relative to the FEM orbit's (mu_FEM - 1), minus 1 (not recomputed by "
                "gyroval regress)")
    return m


def fold_metrics(folds: list[dict] | None) -> dict[str, dict]:
    """FEM folds from orbits next to the ROM folds (docs/validation.md, "FEM folds"); numbered by
    increasing ROM fold frequency, as frc.rom_fold<i>_hz. Not recomputed by gyroval regress."""
    m: dict[str, dict] = {}
    by_vac: dict[float, list[dict]] = {}
    for fd in folds or []:
        by_vac.setdefault(fd["vac_v"], []).append(fd)
    for vac, fds in by_vac.items():
        for i, fd in enumerate(sorted(fds, key=lambda d: d["rom_fold_hz"])):
            tag = f"fold{i + 1}"
            fem, rom = fd["fem"], fd["rom_fit"]
            ratio = fd["freq_ratio_rom_over_fem"]
            m[f"frc.fem_{tag}_hz.vac{vac:g}"] = _metric(
                fem["freq_hz"], "Hz", "FEM fold frequency: where the FEM orbits' largest |mu| crosses 1, on the "
                "parabola f(q_pp) through the orbits on both sides (compare.fold_from_orbits)")
            m[f"frc.fem_{tag}_minus_rom_fold_hz.vac{vac:g}"] = _metric(
                None if fem["freq_hz"] is None else fem["freq_hz"] * ratio - fd["rom_fold_hz"], "Hz",
                "FEM fold at equal detuning (x f_lin,ROM / f_lin,FEM) minus the ROM fold")
            m[f"frc.fem_{tag}_q_pp_rel_diff.vac{vac:g}"] = _metric(
                None if fem["q_pp"] is None else fem["q_pp"] / fd["rom_fold_q_pp"] - 1, "1",
                "FEM/ROM - 1 of the q peak-to-peak amplitude at the fold")
            m[f"frc.{tag}_fit_method_error_hz.vac{vac:g}"] = _metric(
                None if rom["freq_hz"] is None else rom["freq_hz"] - fd["rom_fold_hz"], "Hz",
                "the same fold fit on ROM orbits at the same probes minus the ROM's continuation fold (the "
                "method's own error)")
            m[f"frc.fem_{tag}_orbits_converged.vac{vac:g}"] = _metric(
                fd["orbits_converged"], "count", f"FEM orbits converged of the {fd['orbits']} probing the fold",
                "value")
            m.update(_continuation_fold_metrics(tag, vac, fd.get("continuation")))
    return m


#: (metric suffix, key of the fold dict, unit, definition) of the continuation folds
_CONTINUATION_FOLD = (
    ("hz", "freq_hz", "Hz", "FEM fold frequency located by the fold event of a short Newton-Picard continuation "
     "of FEM orbits (fem.frc.fem_fold)"),
    ("minus_rom_fold_hz", "minus_rom_fold_hz", "Hz", "that fold at equal detuning (x f_lin,ROM / f_lin,FEM) minus "
     "the ROM fold"),
    ("q_pp_rel_diff", "q_pp_rel_diff", "1", "FEM/ROM - 1 of q peak-to-peak at the fold (continuation)"),
    ("mesh_residual_hz", "mesh_residual_hz", "Hz", "the FEM's mesh error at the fold: first-frequency error of the "
     "mesh x fold frequency"),
    ("integrator_residual_hz", "integrator_residual_hz", "Hz", "residual of the integrator's period correction at "
     "the fold: 2 |R - 1| |f_fold - f_lin,FEM|"),
)


def _continuation_fold_metrics(tag: str, vac: float, c: dict | None) -> dict[str, dict]:
    """The FEM fold located by the Newton-Picard continuation's fold event (fem.frc.fem_fold)."""
    if c is None:
        return {}
    m = {f"frc.fem_{tag}_continuation_{suffix}.vac{vac:g}": _metric(c.get(key), unit, text)
         for suffix, key, unit, text in _CONTINUATION_FOLD}
    m[f"frc.fem_{tag}_continuation_periods.vac{vac:g}"] = _metric(
        c.get("periods"), "count", "one-period FEM integrations of the fold continuation", "cost")
    return m


def mode_metrics(per: dict | None) -> dict[str, dict]:
    """Per-N errors (validation.mode_frc.per_mode) as metrics modes.N<n>.<report metric name>."""
    from .mode_frc import metric_name

    return {metric_name(r): _metric(r["error"], "1", f"ROM with {r['modes']} modes per plane / FEM - 1 of "
                                    f"{r['quantity']} (docs/validation.md, ROM accuracy against mode count)", "error")
            for r in (per or {}).get("rows", [])}


def build_metrics(params, settings, lin, stat, mesh, frc, timings, sweeps: dict | None = None,
                  rate: dict | None = None) -> dict:
    """metrics.json: every number with unit and definition (docs/validation.md). With several mode
    counts (frc["modes"], the first the report's ROM) also every error per N (mode_metrics); with
    ``rate`` (the --rate section, validation.report_rate) its ``rate.*`` metrics."""
    from .report_rate import rate_metrics

    m: dict[str, dict] = {}
    modes = list(frc.get("modes") or [1])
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
        m.update(_check_metrics(vac, rows))
    m.update(fold_metrics(frc.get("folds")))
    m.update(sweep_metrics(sweeps))
    m.update(rate_metrics(rate))
    per = None
    if len(modes) > 1:
        from .mode_frc import per_mode

        per = per_mode(params, modes, lin, stat, frc)
        m.update(mode_metrics(per))
    for k, v in timings.items():
        m[f"cost.{k.lower().replace(' ', '_')}_s"] = _metric(v, "s", f"wall time: {k}", "cost")
    reference = {"linear": lin, "static": stat, "mesh": {k: v for k, v in mesh.items() if k != "rows"},
                 "fem_folds": frc.get("folds") or [],
                 "frc_checks": frc["checks"], "fem_linear_drive_hz": frc["fem_linear_drive_hz"]}
    if sweeps:
        reference["sweeps"] = sweeps
    if rate:
        reference["rate"] = rate
    if per:
        reference["modes"] = per
    return {"metrics_version": METRICS_VERSION, "code_version": code_version(), "device": params.to_dict(),
            "settings": asdict(settings), "metrics": m, "reference": reference, "modes": modes}
