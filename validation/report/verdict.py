"""The report's verdict, its first table: per quantity the ROM's error against the FEM, the FEM's
own residual for that quantity beside it, the tolerance and whether the ROM is within it; and
one sentence naming what limits the ROM here (truncation, model form, or the FEM's residual).
Definitions: docs/validation.md, "Verdict".

A row is *within* when |error| + residual <= tolerance, *outside* when |error| - residual >
tolerance, *undecided* in between (the FEM cannot tell at this tolerance), *missing* without
the error. Truncation and model form are told apart by the same FEM results re-scored with more
modes: the ROM with N' = N + 2 modes per plane for the frequencies and statics (seconds), and
for the FRC extrema the per-N rows of ``report --modes`` when the report ran with several.
"""

from __future__ import annotations

import copy
import math

from gyroval.rom.continuation.newton_krylov import RITZ_TOL
from gyroval.rom.model import MAX_MODES, GyroscopeROM
from gyroval.rom.params import DeviceParams
from gyroval.validation.report.base import fmt
from gyroval.validation.report.mode_counts import linear_static_rows
from gyroval.validation.report.settings import ReportSettings
from gyroval.validation.scoring.errors import SETTLED, rel_diff

#: the verdict's columns (verdict.csv and the table)
COLUMNS = ("quantity", "where", "rom_error", "fem_residual", "residual_source", "tolerance", "status")


def _pullin_rtol() -> float:
    """Relative bracket width of the FEM's pull-in bisection (fem.statics.static_pullin's rtol)."""
    from gyroval.fem.statics import PULLIN_RTOL   # fem loads exudyn

    return float(PULLIN_RTOL)


def status(error: float | None, residual: float | None, tolerance: float) -> str:
    """within / outside / undecided / missing of one row (module docstring)."""
    if error is None or not math.isfinite(error):
        return "missing"
    r = residual if residual is not None and math.isfinite(residual) else 0.0
    if abs(error) + r <= tolerance:
        return "within"
    if abs(error) - r > tolerance:
        return "outside"
    return "undecided"


def _row(quantity: str, where: str, error, residual, source: str, tolerance: float, **extra) -> dict:
    return {"quantity": quantity, "where": where, "rom_error": error, "fem_residual": residual,
            "residual_source": source, "tolerance": tolerance, "status": status(error, residual, tolerance), **extra}


def _worst(pairs: list[tuple[float | None, object]]):
    """(value, tag) of the largest |value|; (None, tag of the first missing) if any is missing."""
    for v, tag in pairs:
        if v is None or not math.isfinite(v):
            return None, tag
    return max(pairs, key=lambda p: abs(p[0])) if pairs else (None, None)


def _of(n: int) -> str:
    """'worst of n: ' before the place of a row's worst value (nothing for one value)."""
    return f"worst of {n}: " if n > 1 else ""


def _linear_static_rows(lin: dict, stat: dict, mesh: dict, device: dict, tol: float, wider: dict | None) -> list[dict]:
    """Frequencies, static deflection, pull-in voltage and margin; ``wider``: the same rows re-scored
    with N' modes (mode_counts.linear_static_rows) for the truncation split."""
    e_mesh = mesh.get("residual_rel_error")
    rows = []
    for ax in ("sense", "drive"):
        err, r = _worst([(r[f"{ax}_rel_diff"], r) for r in lin["rows"]])
        where = (_of(len(lin["rows"])) + f"Omega = {r['omega_rad_s']:g} rad/s, V_DC = {r['v_dc_v']:g} V"
                 if r else "no rows")
        more = wider and wider["linear"].get((ax, r["omega_rad_s"], r["v_dc_v"])) if r else None
        rows.append(_row(f"first {ax} frequency", where, err, e_mesh, "mesh", tol, wider_error=more))
    defl = [r for r in stat["rows"] if r["v_dc_v"] != 0]
    err, r = _worst([(r["rel_diff"], r) for r in defl])
    # deflection ~ 1/k while a frequency ~ sqrt(k): twice the first-frequency mesh error
    rows.append(_row("static deflection (sense CoM)", _of(len(defl)) + f"V_DC = {r['v_dc_v']:g} V" if r else "-",
                     err, None if e_mesh is None else 2 * e_mesh, "mesh", tol,
                     wider_error=wider and wider["static"].get(r["v_dc_v"]) if r else None))
    # the pull-in voltage ~ sqrt(k): the first-frequency mesh error; beside it the bisection's half-width
    bis = 0.5 * _pullin_rtol()
    res, src = (e_mesh, "mesh") if e_mesh is not None and e_mesh > bis else (bis, "solver (bisection)")
    rows.append(_row("static pull-in voltage", f"ROM {stat['rom_pullin_v']:.4f} V, FEM {fmt(stat['fem_pullin_v'], '.4f')} V",
                     stat["pullin_rel_diff"], res, src, tol, wider_error=wider and wider["pullin"]))
    v = device["v_dc_v"]
    fem_pi, rom_pi = stat.get("fem_pullin_v"), stat["rom_pullin_v"]
    margin = rel_diff(1 - v / rom_pi, 1 - v / fem_pi) if fem_pi else None
    ratio = v / fem_pi / (1 - v / fem_pi) if fem_pi and v < fem_pi else None   # d ln(margin) / d ln(V_pi)
    more = None
    if wider and wider["pullin"] is not None and fem_pi:
        more = rel_diff(1 - v / (fem_pi * (1 + wider["pullin"])), 1 - v / fem_pi)
    rows.append(_row("pull-in margin 1 - V_DC/V_pi", f"V_DC = {v:g} V", margin,
                     None if ratio is None else ratio * res, src, tol, wider_error=more))
    return rows


def _branch(c: dict) -> str:
    return "unstable" if not c["rom_stable"] else c["fem_branch"]


def _frc_rows(frc: dict, mesh: dict, tol: float) -> list[dict]:
    """FRC extrema per drive level and branch, at equal detuning (the linear frequency offset is the
    frequency rows'); residual: the FEM orbits' ||P(z) - z|| / ||z|| or the mesh error, the larger."""
    e_mesh = mesh.get("residual_rel_error") or 0.0
    rows = []
    order = {"single": 0, "lower": 1, "upper": 2, "unstable": 3}
    for vac in sorted({c["vac_v"] for c in frc["checks"]}):
        at = [c for c in frc["checks"] if c["vac_v"] == vac]
        groups: dict[str, list[dict]] = {}
        for c in at:
            if c["fem_outcome"] in SETTLED or c["fem_outcome"] in ("not-converged", "failed"):
                groups.setdefault(_branch(c), []).append(c)
        beyond = sum(c["fem_outcome"] == "beyond-fem-fold" for c in at)
        for br in sorted(groups, key=lambda b: (order.get(b, 9), b)):
            cs = groups[br]
            err, _ = _worst([((c.get("detuning") or {}).get("max_rel") if isinstance(c.get("detuning"), dict)
                              else None, c) for c in cs])
            same_f, _ = _worst([((c.get("abs_freq") or {}).get("max_rel"), c) for c in cs])
            solver = max((c.get("fem_residual") or 0.0 for c in cs), default=0.0)
            res, src = (solver, "solver (orbit)") if solver >= e_mesh else (e_mesh, "mesh")
            where = (f"v_ac = {vac:g} V, {br} branch, {len(cs)} point{'s' * (len(cs) > 1)}"
                     f"; same f: {fmt(same_f, '.1e')}" + (f"; {beyond} past the FEM fold" if beyond and br == "single" else ""))
            rows.append(_row("FRC extrema", where, err, res, src, tol, key=("frc", vac)))
    return rows


def _fold_rows(frc: dict, mesh: dict, tol: float) -> list[dict]:
    """Each FEM fold: its frequency at equal detuning relative to the fold's distance from the
    linear resonance (the envelope's fold error), and its q peak-to-peak amplitude."""
    f_lin = frc["rom_linear_drive_hz"]
    e_mesh = mesh.get("residual_rel_error") or 0.0
    rows = []
    by_vac: dict[float, list[dict]] = {}
    for fd in frc.get("folds") or []:
        by_vac.setdefault(fd["vac_v"], []).append(fd)
    for vac, fds in sorted(by_vac.items()):
        for i, fd in enumerate(sorted(fds, key=lambda d: d["rom_fold_hz"])):
            shift = fd["rom_fold_hz"] - f_lin
            c = fd.get("continuation") or {}
            if c.get("minus_rom_fold_hz") is not None:      # the fold on the one-period map
                d, how = c["minus_rom_fold_hz"], "direct fold solve" if c.get("method") == "direct" else "continuation"
                cand = [(c.get("mesh_residual_hz"), "mesh"), (c.get("integrator_residual_hz"), "integrator"),
                        (c.get("fit_error_hz"), "fold fit"), (c.get("location_residual_hz"), "fold location")]
                r_hz, src = max(((v, s) for v, s in cand if v is not None), default=(None, "mesh"))
                amp, amp_fit = (None if c.get("q_pp_rel_diff") is None else 1 / (1 + c["q_pp_rel_diff"]) - 1), None
            else:                                           # the fit through FEM orbits on both sides
                ff = fd["fem"]["freq_hz"]
                d, how = (None if ff is None else ff * fd["freq_ratio_rom_over_fem"] - fd["rom_fold_hz"]), "orbit fit"
                fit = fd["rom_fit"]["freq_hz"]
                r_hz, src = (None if fit is None else abs(fit - fd["rom_fold_hz"])), "fit method"
                amp, amp_fit = (rel_diff(q := fd["rom_fold_q_pp"], fd["fem"]["q_pp"]), rel_diff(q, fd["rom_fit"]["q_pp"]))
            where = f"v_ac = {vac:g} V, fold {i + 1} at {fd['rom_fold_hz']:.2f} Hz ({how})"
            err = None if d is None or shift == 0 else -d / shift
            rows.append(_row("fold frequency (shift from f_lin)", where + f"; ROM - FEM {fmt(None if d is None else -d, '+.3f')} Hz",
                             err, None if r_hz is None or shift == 0 else r_hz / abs(shift), src, tol))
            # the orbit fit's q_pp carries its method error (fit on ROM orbits), the direct solve's its location's
            res, src_a = max((fd.get("max_residual") or 0.0, "solver (orbit)"), (e_mesh, "mesh"), (abs(amp_fit or 0.0),
                             "fit method"), (c.get("q_pp_residual_rel") or 0.0, "fold location"))
            rows.append(_row("fold amplitude q_pp", where, amp, res, src_a, tol))
    return rows


def _stability_rows(frc: dict, tol: float) -> list[dict]:
    """Per drive level: the stability labels (fraction of converged FEM orbits whose label differs
    from the ROM's; tolerance 0) and the largest |max|mu_FEM| - max|mu_ROM|| (|mu| ~ 1: absolute)."""
    rows = []
    for vac in sorted({c["vac_v"] for c in frc["checks"]}):
        orb = [c for c in frc["checks"] if c["vac_v"] == vac and c["fem_outcome"] in SETTLED
               and c.get("fem_multiplier") is not None]
        if not orb:
            rows.append(_row("stability labels", f"v_ac = {vac:g} V: no converged FEM orbit", None, RITZ_TOL,
                             "solver (Arnoldi)", 0.0))
            continue
        bad = [c for c in orb if not c.get("stability_agrees")]
        # a disagreement within the multipliers' accuracy of |mu| = 1 is undecided, not outside
        close = all(abs(c["fem_multiplier"] - 1) <= RITZ_TOL for c in bad)
        err = len(bad) / len(orb)
        r = _row("stability labels", f"v_ac = {vac:g} V: {len(orb) - len(bad)} of {len(orb)} agree", err,
                 RITZ_TOL, "solver (Arnoldi)", 0.0)
        # labels are discrete: within when all agree, undecided when every disagreement is within the
        # multipliers' accuracy of |mu| = 1, else outside
        r["status"] = "within" if not bad else "undecided" if close else "outside"
        rows.append(r)
        err, c = _worst([(c["fem_multiplier"] - c["rom_multiplier"], c) for c in orb])
        rows.append(_row("Floquet multiplier max abs(mu)", f"v_ac = {vac:g} V, {_of(len(orb))}at "
                         f"{c['freq_hz']:.2f} Hz ({c['role']})", err, RITZ_TOL, "solver (Arnoldi)", tol))
    return rows


def wider_rom_rows(params, n: int, lin: dict, stat: dict) -> tuple[int, dict] | None:
    """(N', the frequency and static errors of the N'-mode ROM) against the same FEM rows, N' = N + 2
    (at most MAX_MODES); None when N is already MAX_MODES."""
    n2 = min(n + 2, MAX_MODES)
    if n2 == n:
        return None
    rows = linear_static_rows(params, GyroscopeROM(params, n_modes=n2), copy.deepcopy(lin), copy.deepcopy(stat))
    out = {"linear": {}, "static": {}, "pullin": None}
    for r in rows:
        if r["quantity"].startswith("linear."):
            out["linear"][(r["quantity"].split(".")[1].split("_")[0], r["omega_rad_s"], r["v_dc_v"])] = r["error"]
        elif r["quantity"] == "static.sense_deflection_rel_diff":
            out["static"][r["v_dc_v"]] = r["error"]
        else:
            out["pullin"] = r["error"]
    return n2, out


def _per_vac_frc(per: dict | None, n: int) -> tuple[int | None, dict]:
    """From report --modes' per-N rows: (the largest N, {vac: (error at N, error at that N)})."""
    if not per or len(per.get("modes") or []) < 2:
        return None, {}
    n2 = max(per["modes"])
    got: dict[tuple, float | None] = {}
    for r in per["rows"]:
        if r["quantity"] == "frc.max_rel_err.detuning":
            got[(r["modes"], r["vac_v"])] = r["error"]
    return n2, {vac: (got.get((n, vac)), got.get((n2, vac))) for (m, vac) in got if m == n}


def build_verdict(metrics: dict, lin: dict, stat: dict, mesh: dict, frc: dict, tolerance: float,
                  wider: tuple[int, dict] | None = None) -> dict:
    """{"tolerance", "modes", "rows", "limit"}: the verdict rows (COLUMNS, plus ``wider_error``: the
    error with N' modes) and the sentence naming what limits the ROM. ``wider``: wider_rom_rows()."""
    n = int((metrics.get("modes") or [1])[0])
    n2, wide = wider if wider else (None, None)
    nf, per_vac = _per_vac_frc(metrics.get("reference", {}).get("modes"), n)
    per_vac = {vac: e2 for vac, (e1, e2) in per_vac.items()}
    rows = _linear_static_rows(lin, stat, mesh, metrics["device"], tolerance, wide)
    frc_rows = _frc_rows(frc, mesh, tolerance)
    for r in frc_rows:   # the per-N FRC error belongs to the drive level's worst branch
        vac = r["key"][1]
        worst = max((x for x in frc_rows if x["key"] == r["key"] and x["rom_error"] is not None),
                    key=lambda x: abs(x["rom_error"]), default=None)
        if worst is r and vac in per_vac:
            r["wider_error"], r["wider_modes"] = per_vac[vac], nf
    for r in rows:
        r["wider_modes"] = n2
    rows += frc_rows + _fold_rows(frc, mesh, tolerance) + _stability_rows(frc, tolerance)
    for r in rows:
        r.pop("key", None)
        r.setdefault("wider_error", None)
        r.setdefault("wider_modes", None)
    return {"tolerance": tolerance, "modes": n, "rows": rows, "limit": limit_sentence(rows, n, tolerance),
            "model_form": model_form_sentence(metrics.get("metrics", {}), tolerance)}


#: the model-form section's metrics the verdict quotes (validation.report.solid): the ROM's error
#: against the 3D solid, the beam's (model form) and the calibrated ROM's
_SOLID_ROWS = (("first frequencies", ("solid.sense_hz.omega0_vdc0", "solid.drive_hz.omega0_vdc0")),
               ("pull-in", ("solid.pullin",)),
               ("1 V FRC extrema (equal frequency, of the orbit scale)", ("solid.frc.max_rel_err",)),
               ("at equal detuning", ("solid.frc.max_rel_err.detuning",)))


def _solid_value(m: dict, stem: str, pair: str) -> float | None:
    key = f"{stem}.{pair}" if not stem.startswith("solid.frc.") else f"{stem}.{pair}.vac1"
    v = (m.get(key) or {}).get("value")
    return v if isinstance(v, (int, float)) and math.isfinite(v) else None


def _solid_fold_part(m: dict) -> tuple[str, float] | None:
    """(text, worst) of the 1 V folds (validation.report.solid_folds): ROM - solid at equal
    detuning relative to the ROM fold's shift from its linear drive frequency (as the FEM folds'
    rows), the beam model's part beside it; None without solid folds."""
    def v(key):
        x = (m.get(key) or {}).get("value")
        return x if isinstance(x, (int, float)) and math.isfinite(x) else None
    rom, beam = [], []
    for i in (1, 2):
        shift = v(f"solid.fold{i}.rom_shift_hz.vac1")
        r, b = v(f"solid.fold{i}.rom_vs_solid.detuning.vac1"), v(f"solid.fold{i}.model_form.detuning.vac1")
        if shift:
            rom += [r / shift] if r is not None else []
            beam += [b / shift] if b is not None else []
    if not rom:
        return None
    worst = max(rom, key=abs)
    return (f"1 V folds (equal detuning, of their shift from f_lin) {worst:+.1e}"
            + (f" (beam model {max(beam, key=abs):+.1e})" if beam else ""), worst)


def model_form_sentence(m: dict, tolerance: float) -> str | None:
    """One sentence on the ROM against the device as a 3D solid (the model-form section's
    ``solid.*`` metrics; None without them): per quantity the worst |ROM - solid| and the beam's
    own part of it (model form), against ``tolerance``, beside the solid's mesh error."""
    if not any(k.startswith("solid.") for k in m):
        return None
    parts, outside = [], []
    for name, stems in _SOLID_ROWS:
        rom = [v for st in stems if (v := _solid_value(m, st, "rom_vs_solid")) is not None]
        beam = [v for st in stems if (v := _solid_value(m, st, "model_form")) is not None]
        if not rom:
            continue
        worst = max(rom, key=abs)
        text = f"{name} {worst:+.1e}" + (f" (beam model {max(beam, key=abs):+.1e})" if beam else "")
        parts.append(text)
        if abs(worst) > tolerance:
            outside.append(name)
    fold = _solid_fold_part(m)
    if fold:
        parts.append(fold[0])
        if abs(fold[1]) > tolerance:
            outside.append("folds")
    if not parts:
        return None
    mesh = (m.get("solid.mesh_freq_rel_error") or {}).get("value")
    verdict = (f"outside the tolerance in {', '.join(outside)}" if outside else "within the tolerance")
    return (f"Against the device as a 3D solid (model form, section \"Model form\"; the solid's own mesh error "
            f"{fmt(mesh, '.0e')}): ROM - solid {'; '.join(parts)}: {verdict}.")


def error_source(row: dict) -> tuple[str, float]:
    """(the largest error source of a row, its size): truncation |e_N - e_N'|, model form
    |e_N'| - residual, or the FEM's residual; without the N' error: the residual if it is the larger,
    else "truncation or model form"."""
    e, r = abs(row["rom_error"]), row["fem_residual"] or 0.0
    w = row.get("wider_error")
    if w is None:
        return (row["residual_source"], r) if r >= e else ("truncation or model form", e)
    parts = {"truncation": abs(row["rom_error"] - w), "model form": max(abs(w) - r, 0.0), row["residual_source"]: r}
    name = max(parts, key=parts.get)
    return name, parts[name]


def limit_sentence(rows: list[dict], n: int, tolerance: float) -> str:
    """One sentence: the row furthest outside the tolerance (or, all within, the largest error
    relative to the tolerance) and its largest error source."""
    scored = [r for r in rows if r["rom_error"] is not None and r["tolerance"] > 0]
    missing = [r for r in rows if r["status"] == "missing"]
    if not scored:
        return "No quantity has both a ROM and a FEM value: nothing limits the ROM that this report could measure."
    top = max(scored, key=lambda r: abs(r["rom_error"]) / r["tolerance"])
    src, _ = error_source(top)
    head = ("What limits the ROM here" if top["status"] in ("outside", "undecided")
            else "All within tolerance; the largest error relative to it")
    text = (f"{head}: **{src}** — {top['quantity']} ({top['where']}) is off by {top['rom_error']:+.2e} with "
            f"N = {n} mode{'s' * (n > 1)} per plane")
    if top.get("wider_error") is not None:
        text += f", {top['wider_error']:+.2e} with N = {top['wider_modes']}"
    text += f", beside a FEM {top['residual_source']} residual of {fmt(top['fem_residual'], '.1e')}"
    w = top.get("wider_error")
    if src == "truncation" and w is not None and abs(w) + (top["fem_residual"] or 0.0) <= tolerance:
        text += f" (`--modes {top['wider_modes']}` brings it within {tolerance:g})"
    elif src == "truncation or model form":
        text += " (`--modes 1 3` separates truncation from model form)"
    text += "."
    if missing:
        text += f" {len(missing)} quantit{'ies' if len(missing) > 1 else 'y'} missing (not within tolerance)."
    return text


_MARK = {"within": "within", "outside": "**outside**", "undecided": "undecided", "missing": "**missing**"}


def render_verdict(verdict: dict) -> list[str]:
    """The verdict's Markdown: the count, the sentence, the table."""
    rows, tol = verdict["rows"], verdict["tolerance"]
    counts = {s: sum(r["status"] == s for r in rows) for s in _MARK}
    within = counts["within"] == len(rows)
    L = ["## Verdict", "",
         f"**{'Within' if within else 'Not within'} tolerance {tol:g}** (relative, `--tolerance`): "
         f"{counts['within']} of {len(rows)} quantities within"
         + "".join(f", {counts[s]} {s}" for s in ("outside", "undecided", "missing") if counts[s]) + ". "
         + verdict["limit"] + (" " + verdict["model_form"] if verdict.get("model_form") else ""), "",
         "| quantity | where | ROM error | FEM residual | tolerance | verdict |",
         "|---|---|---:|---:|---:|---|"]
    for r in rows:
        L.append(f"| {r['quantity']} | {r['where']} | {fmt(r['rom_error'], '+.1e')} | "
                 f"{fmt(r['fem_residual'], '.0e')} {r['residual_source']} | {r['tolerance']:g} | {_MARK[r['status']]} |")
    return L + ["", "ROM error: ROM/FEM - 1 (fold frequency: (ROM - FEM) / (f_fold - f_lin); labels: fraction "
                    "that differ; multipliers: absolute). Within: |error| + residual <= tolerance; outside: "
                    "|error| - residual > tolerance; undecided between (docs/validation.md, \"Verdict\").", ""]


def verdict_text(verdict: dict) -> str:
    """The verdict as plain text lines (the `gyroval report` summary on stdout)."""
    rows = verdict["rows"]
    ok = sum(r["status"] == "within" for r in rows)
    out = [f"verdict: {ok} of {len(rows)} within tolerance {verdict['tolerance']:g}"]
    w = max(len(r["quantity"]) for r in rows) if rows else 0
    for r in rows:
        out.append(f"  {r['status']:<9} {r['quantity']:<{w}}  {fmt(r['rom_error'], '+.2e'):>10}  "
                   f"(FEM {r['residual_source']} {fmt(r['fem_residual'], '.1e')})  {r['where']}")
    out.append("  " + verdict["limit"].replace("**", ""))
    if verdict.get("model_form"):
        out.append("  " + verdict["model_form"])
    return "\n".join(out)


def report_verdict(metrics: dict, lin: dict, stat: dict, mesh: dict, frc: dict) -> dict:
    """The verdict of a report run: its tolerance (settings.tolerance), the frequency and static
    rows also re-scored with N + 2 modes (the truncation split)."""
    tolerance = metrics["settings"].get("tolerance", ReportSettings.tolerance)
    n = int((metrics.get("modes") or [1])[0])
    wider = wider_rom_rows(DeviceParams.from_dict(metrics["device"]), n, lin, stat)
    return build_verdict(metrics, lin, stat, mesh, frc, tolerance, wider)
