"""The report's outputs: metrics.json, CSV tables, figures, report.md and report.html.

report.md is written here line by line; report.html is the same Markdown converted by the
``markdown`` library (tables extension) into one self-contained page, figures embedded as
base64 data URIs.
"""

from __future__ import annotations

import base64
import csv
import io
import json
import re
from pathlib import Path

from .jsonutil import jsonable
from .tasks import atomic_write_text


def _csv(path: Path, rows: list[dict]) -> None:
    if not rows:
        return
    flat = [{k: (json.dumps(v) if isinstance(v, (dict, list)) else v) for k, v in r.items()} for r in rows]
    keys = list(dict.fromkeys(k for r in flat for k in r))
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=keys)
    w.writeheader()
    w.writerows(flat)
    atomic_write_text(path, buf.getvalue())


def write_outputs(out: Path, metrics: dict, lin: dict, stat: dict, mesh: dict, frc: dict,
                  sweeps: dict | None = None, device_source: str | None = None,
                  envelope: tuple[list[str], list[str]] | None = None, rate: dict | None = None) -> None:
    """Everything into ``out``; ``device_source`` names the device in the report ("built-in
    Table 1", or a TOML file's path and content hash); ``envelope``: the envelope section's
    Markdown lines and figure names (ReportSections.envelope), appended; ``rate``: the --rate
    section (validation.report_rate)."""
    from . import plots

    atomic_write_text(out / "metrics.json", json.dumps(jsonable(metrics), indent=1))
    _csv(out / "linear.csv", lin["rows"])
    _csv(out / "static.csv", stat["rows"])
    _csv(out / "convergence.csv", mesh.get("rows", []))
    _csv(out / "frc_checks.csv", [{k: v for k, v in r.items()} for r in frc["checks"]])
    figs = {"frc_overlay.png": plots.plot_frc_overlay(frc["curves"], frc["checks"], out / "frc_overlay.png"),
            "frc_errors.png": plots.plot_check_errors(frc["checks"], out / "frc_errors.png")}
    if mesh.get("rows"):
        figs["convergence.png"] = plots.plot_convergence(mesh["rows"], out / "convergence.png")
    if sweeps and not sweeps.get("skipped"):
        rows = [{"model": model, "direction": d, **st} for model in ("fem", "rom") for d in ("up", "down")
                for st in sweeps[model][d]["steps"]]
        _csv(out / "sweeps.csv", rows)
        curve = next(c for c in frc["curves"] if c["vac_v"] == sweeps["vac_v"])
        figs["sweeps.png"] = plots.plot_sweeps(curve, sweeps, out / "sweeps.png")
    if rate:
        _csv(out / "rate_checks.csv", [{"v_ac_v": lv["v_ac_v"], "freq_hz": lv["freq_hz"], **r}
                                       for lv in rate["levels"] for r in lv["rates"]])
    md = render_markdown(metrics, lin, stat, mesh, frc, list(figs), sweeps, device_source=device_source, rate=rate)
    if envelope:
        md += "\n".join(envelope[0]) + "\n"
        figs.update({name: out / name for name in envelope[1]})
    atomic_write_text(out / "report.md", md)
    atomic_write_text(out / "report.html", render_html(md, {k: out / k for k in figs}))


def _fmt(v, spec=".3e"):
    return "—" if v is None else format(v, spec)


def render_markdown(metrics: dict, lin: dict, stat: dict, mesh: dict, frc: dict, figures: list[str],
                    sweeps: dict | None = None, device_source: str | None = None, rate: dict | None = None) -> str:
    from .report_rate import render_rate

    m = metrics["metrics"]
    s = metrics["settings"]
    L = ["# gyroval report", "",
         f"Device: {device_source or 'as listed in metrics.json (device)'}, V_DC = {metrics['device']['v_dc_v']:g} V, "
         f"Omega = {metrics['device']['omega_rad_s']:g} rad/s, Q = {metrics['device']['quality_factor']:g}. "
         f"FEM: exudyn, {s['elements']} ANCF cable elements, {s['steps_per_period']} steps per period "
         f"(integrator period error corrected in the excitation). Code {metrics['code_version']}."
         + (" **Quick run** (coarse settings)." if s["quick"] else ""), "",
         "Errors are ROM relative to FEM; metric definitions in docs/validation.md.", "",
         "## 1. Linear frequencies", "",
         "| Omega (rad/s) | V_DC (V) | method | ROM sense (Hz) | FEM sense (Hz) | ROM/FEM-1 | ROM drive (Hz) | FEM drive (Hz) | ROM/FEM-1 |",
         "|---:|---:|---|---:|---:|---:|---:|---:|---:|"]
    for r in lin["rows"]:
        L.append(f"| {r['omega_rad_s']:g} | {r['v_dc_v']:g} | {r['method']} | {r['rom_sense_hz']:.4f} | "
                 f"{_fmt(r['fem_sense_hz'], '.4f')} | {_fmt(r['sense_rel_diff'], '+.2e')} | {r['rom_drive_hz']:.4f} | "
                 f"{_fmt(r['fem_drive_hz'], '.4f')} | {_fmt(r['drive_rel_diff'], '+.2e')} |")
    L += ["", f"FEM mesh error in the first frequency at {s['elements']} elements (vs exact): "
              f"{_fmt(mesh.get('residual_rel_error'), '.2e')} — every ROM-vs-FEM difference below this is mesh noise.", "",
          "## 2. Statics", "",
          "| V_DC (V) | ROM CoM deflection (m) | FEM CoM deflection (m) | ROM/FEM-1 |", "|---:|---:|---:|---:|"]
    for r in stat["rows"]:
        L.append(f"| {r['v_dc_v']:g} | {_fmt(r['rom_sense_deflection_m'])} | {_fmt(r['fem_sense_deflection_m'])} | "
                 f"{_fmt(r['rel_diff'], '+.2e')} |")
    L += ["", f"Static pull-in: ROM {stat['rom_pullin_v']:.5f} V, FEM {_fmt(stat['fem_pullin_v'], '.5f')} V, "
              f"exact beam {stat['beam_pullin_v']:.5f} V (ROM/FEM-1 = {_fmt(stat['pullin_rel_diff'], '+.2e')}).", "",
          "## 3. Frequency response, point by point", "",
          f"ROM linear drive frequency {frc['rom_linear_drive_hz']:.4f} Hz, FEM {frc['fem_linear_drive_hz']:.4f} Hz; "
          f"equal-detuning comparisons evaluate the ROM at f x {frc['freq_ratio_rom_over_fem']:.9f}.", ""]
    L += _residuals_note(metrics, lin, mesh)
    for c in frc["curves"]:
        folds = sorted(sp["freq_hz"] for sp in c["special_points"] if sp["type"] == "fold")
        L.append(f"* v_ac = {c['vac_v']:g} V: {len(c['points'])} ROM points, {len(folds)} folds"
                 + (f" at {', '.join(f'{f:.3f}' for f in folds)} Hz" if folds else "")
                 + ("" if c["points"] else f" (no orbit reachable: {c.get('stop_reason', '')}; not scored)"))
    L += ["", "Every point: the FEM periodic orbit (Newton-Krylov on the FEM one-period map from the ROM "
              "orbit mapped onto the beam; residual ||P(z) - z|| / ||z||; periods = one-period integrations, "
              "Newton + Arnoldi multipliers) and its largest Floquet multiplier modulus beside the ROM's.", "",
          "| v_ac (V) | f (Hz) | role | FEM outcome | residual | periods | ROM max abs(mu) | FEM max abs(mu) | "
          "stable ROM / FEM | FEM branch | max rel err (same f) | max rel err (same detuning) |",
          "|---:|---:|---|---|---:|---:|---:|---:|---|---|---:|---:|"]
    yn = {True: "yes", False: "no", None: "-"}
    for r in frc["checks"]:
        a = r["abs_freq"]["max_rel"] if r.get("abs_freq") else None
        d = r["detuning"].get("max_rel") if isinstance(r.get("detuning"), dict) else None
        L.append(f"| {r['vac_v']:g} | {r['freq_hz']:.3f} | {r['role']} | {r['fem_outcome']} | "
                 f"{_fmt(r.get('fem_residual'), '.1e')} | {r['fem_periods']} | {_fmt(r['rom_multiplier'], '.6f')} | "
                 f"{_fmt(r.get('fem_multiplier'), '.6f')} | {yn[r['rom_stable']]} / {yn[r.get('fem_stable')]} | "
                 f"{r['fem_branch']} | {_fmt(a, '.2e')} | {_fmt(d, '.2e')} |")
    L += _render_transients(frc["checks"])
    L += _render_folds(frc.get("folds") or [])
    L += render_sweeps(sweeps, s, mesh)
    L += render_modes(metrics.get("reference", {}).get("modes"))
    L += render_rate(rate)
    L += ["", "## 4. Summary metrics", "", "| metric | value | unit |", "|---|---:|---|"]
    for k, v in m.items():
        if v["kind"] in ("error", "value", "count"):
            L.append(f"| {k} | {_fmt(v['value'], '.4g')} | {v['unit']} |")
    L += ["", "## 5. Cost", "", "| stage | wall time (s) |", "|---|---:|"]
    for k, v in m.items():
        if v["kind"] == "cost":
            L.append(f"| {k[5:-2]} | {_fmt(v['value'], '.1f')} |")
    L += ["", "## Figures", ""] + [f"![{f}]({f})" for f in figures]
    return "\n".join(L) + "\n"


def render_modes(per: dict | None) -> list[str]:
    """The ROM-FEM errors per mode count (validation.mode_frc.per_mode: report --modes 1 2 3), one
    row per quantity, one column per N, with the quantity's floor (FEM orbit residual or the fold
    fit's own error) beside them; what the numbers mean is in docs/validation.md."""
    if not per or len(per.get("modes", [])) < 2:
        return []
    from .mode_frc import metric_name

    modes = list(per["modes"])
    table: dict[str, dict] = {}
    for r in per["rows"]:
        name = metric_name(r).split(".", 2)[2]   # drop "modes.N<n>."
        entry = table.setdefault(name, {"floor": None})
        entry[r["modes"]] = r["error"]
        if r.get("floor") is not None:
            entry["floor"] = r["floor"]
    L = ["", "### ROM accuracy against mode count", "",
         f"Every error above repeated for N = {', '.join(map(str, modes))} modes per plane against the same FEM "
         "results (metrics `modes.N<n>.*`). Where N = 3 stays above the floor, docs/validation.md "
         "(\"FRC check points per N\") says why: the single-mode floor is truncation; near resonance and next "
         "to the folds what remains does not change with N or with the mesh.", "",
         "| quantity | " + " | ".join(f"N = {n}" for n in modes) + " | floor |",
         "|---|" + "---:|" * (len(modes) + 1)]
    for name, e in table.items():
        L.append(f"| {name} | " + " | ".join(_fmt(e.get(n), "+.2e") for n in modes) + f" | {_fmt(e['floor'], '.1e')} |")
    return L


def _render_transients(checks: list[dict]) -> list[str]:
    """The plain transients (the independent check of the orbits)."""
    tr = [r for r in checks if r.get("transient")]
    if not tr:
        return []
    L = ["", "Plain FEM transients from the ROM orbit (independent check): a stable one must settle on the FEM "
             "orbit; from an unstable one the departure grows per period at the FEM multiplier.", "",
         "| v_ac (V) | f (Hz) | role | outcome | periods (max) | branch | max rel diff to orbit | "
         "growth / FEM mu / ROM mu | verdict |", "|---:|---:|---|---|---:|---|---:|---|---|"]
    for r in tr:
        t, dep = r["transient"], r.get("departure") or {}
        vs = (t.get("vs_orbit") or {}).get("max_rel")
        growth = (f"{_fmt(dep.get('growth_per_period'), '.5f')} / {_fmt(dep.get('fem_multiplier'), '.5f')} / "
                  f"{_fmt(r['rom_multiplier'], '.5f')}") if dep else "-"
        L.append(f"| {r['vac_v']:g} | {r['freq_hz']:.3f} | {r['role']} | {t['outcome']} | {t['periods']} "
                 f"({t['max_periods']}) | {t['branch']} | {_fmt(vs, '.2e')} | {growth} | {dep.get('verdict', '-')} |")
    return L


def _render_folds(folds: list[dict]) -> list[str]:
    """FEM folds from orbits next to the ROM folds."""
    if not folds:
        return []
    L = ["", "FEM folds: FEM orbits on both sides of each ROM fold (at equal detuning, 2 frequencies x 2 "
             "branches); the fold is where the largest multiplier crosses 1, on the parabola f(q_pp) through "
             "them. The same fit on ROM orbits gives the method's error.", "",
         "| v_ac (V) | ROM fold (Hz) | FEM fold (Hz) | FEM at equal detuning - ROM (Hz) | parabola vertex (Hz) | "
         "q_pp ROM / FEM | fit on ROM - ROM fold (Hz) | orbits converged | max residual |",
         "|---:|---:|---:|---:|---:|---|---:|---:|---:|"]
    for fd in sorted(folds, key=lambda d: (d["vac_v"], d["rom_fold_hz"])):
        fem, rom = fd["fem"], fd["rom_fit"]
        ff = fem["freq_hz"]
        diff = None if ff is None else ff * fd["freq_ratio_rom_over_fem"] - fd["rom_fold_hz"]
        err = None if rom["freq_hz"] is None else rom["freq_hz"] - fd["rom_fold_hz"]
        L.append(f"| {fd['vac_v']:g} | {fd['rom_fold_hz']:.4f} | {_fmt(ff, '.4f')} | {_fmt(diff, '+.4f')} | "
                 f"{_fmt(fem['vertex_freq_hz'], '.4f')} | {fd['rom_fold_q_pp']:.5f} / {_fmt(fem['q_pp'], '.5f')} | "
                 f"{_fmt(err, '+.4f')} | {fd['orbits_converged']} / {fd['orbits']} | {_fmt(fd['max_residual'], '.1e')} |")
    cont = [fd for fd in sorted(folds, key=lambda d: (d["vac_v"], d["rom_fold_hz"])) if fd.get("continuation")]
    if cont:
        L += ["", "FEM folds located by the fold event of a short Newton-Picard continuation of FEM orbits "
                  "(fem.frc.fem_fold), from the stable ROM orbit 0.5 Hz before each ROM fold, with the FEM's own "
                  "residuals there (mesh: first-frequency error x fold frequency; integrator: 2 |R - 1| "
                  "|f_fold - f_lin,FEM|).", "",
              "| v_ac (V) | ROM fold (Hz) | FEM fold (Hz) | FEM at equal detuning - ROM (Hz) | q_pp FEM/ROM - 1 | "
              "mesh residual (Hz) | integrator residual (Hz) | mu at fold | points | periods | outcome |",
              "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|"]
        for fd in cont:
            c = fd["continuation"]
            L.append(f"| {fd['vac_v']:g} | {fd['rom_fold_hz']:.4f} | {_fmt(c.get('freq_hz'), '.4f')} | "
                     f"{_fmt(c.get('minus_rom_fold_hz'), '+.4f')} | {_fmt(c.get('q_pp_rel_diff'), '+.2e')} | "
                     f"{_fmt(c.get('mesh_residual_hz'), '.4f')} | {_fmt(c.get('integrator_residual_hz'), '.4f')} | "
                     f"{_fmt(c.get('mu_max'), '.7f')} | {c.get('points')} | {c.get('periods')} | {c.get('outcome')} |")
    return L


def _residuals_note(metrics: dict, lin: dict, mesh: dict) -> list[str]:
    """The FEM's own errors, to read next to the ROM-vs-FEM differences (docs/validation.md)."""
    q = metrics["device"]["quality_factor"]
    out = []
    res = mesh.get("residual_rel_error")
    if res is not None:
        out.append(f"FEM residuals: mesh error {res:.1e} in the first frequency; a frequency error e moves an "
                   f"orbit by at most ~2 Q e = {2 * q * res:.1e} of its amplitude (at resonance).")
    out.append("Per-period extrema are refined between time steps by the parabola vertex (error < (2 pi/N)^4/24 "
               "at N steps per period); the integrator's period error is corrected in the excitation.")
    return out + [""]


def render_sweeps(sweeps: dict | None, settings: dict, mesh: dict | None = None) -> list[str]:
    """Markdown of the sweep section (a line saying how to run it without --sweep)."""
    if not sweeps:
        return ["", "### Frequency sweeps", "", "Not run (`gyroval report --sweep` runs them)."]
    if sweeps.get("skipped"):
        return ["", "### Frequency sweeps", "", f"Skipped: {sweeps['skipped']}."]
    p = sweeps["plan"]
    f_lo, f_hi = sweeps["rom_folds_hz"]
    row = next((r for r in (mesh or {}).get("rows", []) if r["n_elements"] == sweeps["elements"]), None)
    mesh_note = "" if row is None else (
        f" (mesh error {max(abs(row['sense_rel_error']), abs(row['drive_rel_error'])):.1e}, "
        f"{max(abs(row['sense_rel_error']), abs(row['drive_rel_error'])) * f_hi:.2f} Hz)")
    L = ["", f"### Frequency sweeps, v_ac = {sweeps['vac_v']:g} V", "",
         f"Stepwise sweeps from {p['f_start_hz']:.1f} to {p['f_stop_hz']:.1f} Hz and back in {p['step_hz']:g} Hz "
         f"steps, each step continuing from the previous step's final state; a jump (q peak-to-peak change "
         f"> {p['jump_rel']:.0%}) is bisected to {p['refine_hz']:g} Hz. FEM: {sweeps['elements']} elements{mesh_note}, "
         f"{sweeps['steps_per_period']} steps per period; ROM: the same protocol on the ROM (its jumps minus its "
         f"folds are the protocol's own delay). ROM folds: {f_lo:.3f} and {f_hi:.3f} Hz "
         f"(width {f_hi - f_lo:.3f} Hz).", "",
         "| model | up jump (Hz) | down jump (Hz) | width (Hz) | ± (Hz) | steps | periods | wall (s) |",
         "|---|---:|---:|---:|---:|---:|---:|---:|"]
    for model in ("fem", "rom"):
        r = sweeps[model]
        L.append(f"| {model.upper()} | {_fmt(r['up_jump_hz'], '.3f')} | {_fmt(r['down_jump_hz'], '.3f')} | "
                 f"{_fmt(r['width_hz'], '.3f')} | {_fmt(r['width_uncertainty_hz'], '.3f')} | "
                 f"{len(r['up']['steps']) + len(r['down']['steps'])} | {r['up']['periods'] + r['down']['periods']} | "
                 f"{r['up']['wall_s'] + r['down']['wall_s']:.1f} |")
    ratio = sweeps["freq_ratio_rom_over_fem"]
    fu, fd = sweeps["fem"]["up_jump_hz"], sweeps["fem"]["down_jump_hz"]
    if fu is not None and fd is not None:
        L += ["", f"FEM jumps at equal detuning (x {ratio:.9f}): up {fu * ratio:.3f} Hz "
                  f"({fu * ratio - f_hi:+.3f} from the ROM's upper fold), down {fd * ratio:.3f} Hz "
                  f"({fd * ratio - f_lo:+.3f} from the lower fold). Wall times are summed task times "
                  f"(the sweeps run in parallel)."]
    return L


#: the page around the converted Markdown (one template: title, style, body)
HTML_PAGE = """<!doctype html>
<html><head><meta charset="utf-8"><title>gyroval report</title>
<style>body{{font-family:sans-serif;max-width:1100px;margin:2em auto;}}table{{border-collapse:collapse;font-size:0.85em}}
td,th{{border:1px solid #bbb;padding:2px 6px;text-align:right}}img{{max-width:100%}}</style></head>
<body>
{body}
</body></html>
"""

_FIGURE = re.compile(r"!\[([^\]]*)\]\(([^)\s]+)\)")


def render_html(md: str, figures: dict[str, Path]) -> str:
    """Self-contained HTML of the report's Markdown (``markdown`` library, tables extension);
    each figure ``![name](name)`` is embedded as a base64 data URI."""
    import markdown

    def embed(m: re.Match) -> str:
        data = base64.b64encode(Path(figures[m[2]]).read_bytes()).decode()
        return f"![{m[1]}](data:image/png;base64,{data})"

    body = markdown.markdown(_FIGURE.sub(embed, md), extensions=["tables"], output_format="html")
    return HTML_PAGE.format(body=body)
