"""The model-form section's metrics (``solid.*``) and Markdown (validation.report.solid computes
the section; docs/validation.md, "Model form: beam against solid")."""

from __future__ import annotations

from gyroval.validation.report.base import fmt
from gyroval.validation.report.solid import DETUNED_PAIRS
from gyroval.validation.report.solid_folds import PAIRS, render_solid_folds, solid_fold_metrics
from gyroval.validation.scoring.errors import SETTLED, max_abs
from gyroval.validation.scoring.metric import metric

def solid_metrics(sol: dict | None) -> dict[str, dict]:
    """``solid.<tag>.<pair>`` (model/reference - 1 of every row, PAIRS), per v_ac the largest
    check-point extrema error and multiplier difference of each pair over the stable points
    where both orbits exist, the orbits converged, and the solid's mesh error; none when the
    section did not run (docs/validation.md, "Model form: beam against solid")."""
    if not sol or sol.get("skipped"):
        return {}
    m: dict[str, dict] = {}
    names = {key: text for key, _, _, text in PAIRS}
    for r in sol["rows"]:
        at = (f" at V_DC = {r['v_dc_v']:g} V" if r["v_dc_v"] is not None else "") + (
            f", Omega = {r['omega_rad_s']:g} rad/s" if r["unit"] == "Hz" else "")
        for key, err in r["errors"].items():
            m[f"solid.{r['tag']}.{key}"] = metric(err, "1", f"{names[key]}: relative difference of the {r['quantity']}{at}",
                                                 "error")
    m["solid.solid_pullin_v"] = metric(sol["solid"]["pullin_v"], "V", "the solid's static pull-in voltage")
    vac = sol["vac_v"]
    stable = [c for c in sol["checks"] if c["rom_stable"]]
    for key, _, _, text in PAIRS:
        m[f"solid.frc.max_rel_err.{key}.vac{vac:g}"] = metric(
            max_abs(c["errors"][key] for c in stable if c["errors"][key] is not None), "1",
            f"{text}: largest |model - reference| / reference orbit scale of the four extrema over the stable "
            f"check points where both orbits exist, equal excitation frequency, v_ac = {vac:g} V", "error")
        m[f"solid.frc.max_multiplier_diff.{key}.vac{vac:g}"] = metric(
            max_abs(c["mu_diff"][key] for c in sol["checks"] if c["mu_diff"][key] is not None), "1",
            f"{text}: largest |max|mu| - max|mu|| (Floquet multiplier moduli) over the check points where both exist",
            "error")
    for key, _, _, text in (p for p in PAIRS if p[0] in DETUNED_PAIRS):
        m[f"solid.frc.max_rel_err.detuning.{key}.vac{vac:g}"] = metric(
            max_abs(c["errors_detuned"][key] for c in stable if (c.get("errors_detuned") or {}).get(key) is not None),
            "1", f"{text}: as solid.frc.max_rel_err.{key}, every model at equal detuning (the beam orbit's "
            "detuning from its linear drive frequency at the bias)", "error")
    m[f"solid.frc.orbits_converged_detuning.vac{vac:g}"] = metric(
        sum((c.get("solid_detuned") or {}).get("outcome") in SETTLED for c in sol["checks"]), "count",
        f"check points (v_ac = {vac:g} V) where the solid's periodic orbit at equal detuning converged", "count")
    m[f"solid.frc.beyond_solid_fold.vac{vac:g}"] = metric(
        sum(c.get("solid_outcome") == "beyond-solid-fold" for c in sol["checks"]), "count",
        "check points past a fold of the solid at equal frequency (no solid orbit on that branch there)", "value")
    m.update(solid_fold_metrics(sol))
    m[f"solid.frc.orbits_converged.vac{vac:g}"] = metric(
        sum(c["solid"]["outcome"] in SETTLED for c in sol["checks"]), "count",
        f"check points (v_ac = {vac:g} V) where the solid's periodic orbit converged", "count")
    m[f"solid.frc.calibrated_orbits_found.vac{vac:g}"] = metric(
        sum(c["calibrated_outcome"] == "converged" for c in sol["checks"]), "count",
        "check points where the solid-calibrated ROM has its orbit", "count")
    m["solid.mesh_freq_rel_error"] = metric(sol["mesh"]["freq_rel"], "1", "the report's solid against the converged "
                                            "solid: largest first-frequency error (Omega = 0, V_DC = 0; mesh)", "value")
    m["solid.mesh_pullin_rel_error"] = metric(sol["mesh"]["pullin_rel"], "1", "the report's solid against the "
                                              "converged solid: static pull-in (mesh)", "value")
    return m


def _e(v) -> str:
    return fmt(v, "+.2e")


def render_solid(sol: dict | None) -> list[str]:
    """The section's Markdown: the three-way table (values and the PAIRS errors), the check points,
    the errors' sources and the solid's own mesh error."""
    if not sol:
        return []
    L = ["", "## Model form: beam FEM against the 3D solid", ""]
    if sol.get("skipped"):
        return L + [f"Not computed: {sol['skipped']}.", ""]
    st, mesh = sol["settings"], sol["mesh"]
    L += [f"Solid (fem.solid, reduced): maxh {st['mesh_size_m'] * 1e6:g} um, order {st['order']}, "
          f"{st['grading_levels']} grading layers, {st['solid_modes']} clamped + 2 static modes "
          f"({sol['dofs']} DOFs), {st['steps_per_period']} steps per period. Each error is model/reference - 1 "
          "and names its source: truncation = the ROM's modes against the beam FEM (its mesh error in section 1 "
          "below it), model form = the beam's assumptions against the solid, mesh = the solid's own "
          f"discretisation: {fmt(mesh['freq_rel'], '+.1e')} in the first frequencies and "
          f"{fmt(mesh['pullin_rel'], '+.1e')} in the pull-in against the converged solid "
          f"({mesh['reference'] or 'no converged reference for this device'}): "
          "a model-form difference is known to that. The calibrated ROM is the single-mode ROM with each plane's "
          "modal stiffness and mass fitted to the solid's frequencies at rest and at V_DC (rom.calibration, "
          "docs/solid-model.md, C1-C4): its frequency rows at Omega = 0, V_DC = 0 and V_DC are fitted; every "
          "other row is a prediction.", "",
          "| quantity | Omega (rad/s) | V_DC (V) | ROM | beam FEM | solid | calibrated ROM | ROM vs beam "
          "(truncation) | beam vs solid (model form) | ROM vs solid | calibrated vs solid |",
          "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in sol["rows"]:
        spec = ".4f" if r["unit"] == "Hz" else ".6e" if r["unit"] == "m" else ".5f"
        e = r["errors"]
        L.append(f"| {r['quantity']} ({r['unit']}) | {r['omega_rad_s']:g} | {fmt(r['v_dc_v'], 'g')} | "
                 f"{fmt(r['rom'], spec)} | {fmt(r['beam'], spec)} | {fmt(r['solid'], spec)} | "
                 f"{fmt(r['calibrated'], spec)} | {_e(e['truncation'])} | {_e(e['model_form'])} | "
                 f"{_e(e['rom_vs_solid'])} | {_e(e['calibrated_vs_solid'])} |")
    L += ["", f"Periodic orbits at the check points of v_ac = {sol['vac_v']:g} V, at equal excitation frequency and at "
              "equal detuning (every model at the beam orbit's detuning from the beam's linear drive frequency at the "
              "bias: the ROM at f x f_lin,ROM / f_lin,beam as in section 3, the solid at f x f_lin,solid / "
              "f_lin,beam; the calibrated ROM, whose f_lin is the solid's, at equal frequency only; solid: Newton-Krylov on its one-period map from the ROM orbit mapped "
              "onto its first modes; integrator period error corrected in the excitation; residual <= the report's "
              "orbit tolerance). Errors: the largest of the four extrema's |model - reference| / reference orbit "
              "scale, at equal frequency / at equal detuning; mu: the largest Floquet multiplier modulus (equal "
              "frequency). A point past a fold of the solid (beyond-solid-fold) has no solid orbit on its branch at "
              "that frequency: it is compared at equal detuning only.", "",
          "| f (Hz) | role | solid outcome (equal f / equal detuning) | q_max ROM / beam / solid / calibrated | "
          "mu ROM / beam / solid / calibrated | ROM vs beam | beam vs solid | ROM vs solid | calibrated vs solid |",
          "|---:|---|---|---|---|---:|---:|---:|---:|"]
    for c in sol["checks"]:
        q = " / ".join(fmt((c["extrema"].get(k) or {}).get("q_max"), ".5f") for k in ("rom", "beam", "solid", "calibrated"))
        mu = " / ".join(fmt(c["mu"].get(k), ".5f") for k in ("rom", "beam", "solid", "calibrated"))
        e, ed = c["errors"], c.get("errors_detuned") or {}
        out = c.get("solid_outcome", c["solid"]["outcome"])
        if c.get("solid_detuned"):
            out += f" / {c['solid_detuned']['outcome']}"
        cells = " | ".join(f"{_e(e[k])} / {_e(ed.get(k))}" for k in ("truncation", "model_form", "rom_vs_solid",
                                                                     "calibrated_vs_solid"))
        L.append(f"| {c['freq_hz']:.3f} | {c['role']} | {out} | {q} | {mu} | {cells} |")
    return L + render_solid_folds(sol) + [""]
