"""The report's outputs: metrics.json, CSV tables, figures, report.md (the sections' Markdown in
the report's order) and report.html (the same Markdown converted by the ``markdown`` library,
tables extension, into one self-contained page, figures embedded as base64 data URIs)."""

from __future__ import annotations

import base64
import csv
import io
import json
import re
from pathlib import Path

import markdown

from gyroval.validation import plots
from gyroval.validation.jsonutil import jsonable
from gyroval.validation.report.base import fmt
from gyroval.validation.report.folds import render_folds
from gyroval.validation.report.frc import render_frc
from gyroval.validation.report.linear import render_linear
from gyroval.validation.report.mode_counts import render_modes
from gyroval.validation.report.rate import render_rate
from gyroval.validation.report.solid import render_solid
from gyroval.validation.report.statics import render_statics
from gyroval.validation.report.sweeps import render_sweeps
from gyroval.validation.tasks.task import atomic_write_text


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
                  envelope: tuple[list[str], list[str]] | None = None, rate: dict | None = None,
                  solid: dict | None = None) -> None:
    """Everything into ``out``; ``device_source`` names the device in the report ("built-in
    Table 1", or a TOML file's path and content hash); ``envelope``: the envelope section's
    Markdown lines and figure names (ReportSections.envelope), appended; ``rate``: the --rate
    section (validation.report.rate)."""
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
    md = render_markdown(metrics, lin, stat, mesh, frc, list(figs), sweeps, device_source=device_source, rate=rate,
                         solid=solid)
    if envelope:
        md += "\n".join(envelope[0]) + "\n"
        figs.update({name: out / name for name in envelope[1]})
    atomic_write_text(out / "report.md", md)
    atomic_write_text(out / "report.html", render_html(md, {k: out / k for k in figs}))


def render_markdown(metrics: dict, lin: dict, stat: dict, mesh: dict, frc: dict, figures: list[str],
                    sweeps: dict | None = None, device_source: str | None = None, rate: dict | None = None,
                    solid: dict | None = None) -> str:
    m = metrics["metrics"]
    s = metrics["settings"]
    L = ["# gyroval report", "",
         f"Device: {device_source or 'as listed in metrics.json (device)'}, V_DC = {metrics['device']['v_dc_v']:g} V, "
         f"Omega = {metrics['device']['omega_rad_s']:g} rad/s, Q = {metrics['device']['quality_factor']:g}. "
         f"FEM: exudyn, {s['elements']} ANCF cable elements, {s['steps_per_period']} steps per period "
         f"(integrator period error corrected in the excitation). Code {metrics['code_version']}."
         + (" **Quick run** (coarse settings)." if s["quick"] else ""), "",
         "Errors are ROM relative to FEM; metric definitions in docs/validation.md.", "",]
    L += render_linear(lin, mesh, s)
    L += render_statics(stat)
    L += render_frc(metrics, lin, mesh, frc)
    L += render_folds(frc.get("folds") or [])
    L += render_sweeps(sweeps, s, mesh)
    L += render_modes(metrics.get("reference", {}).get("modes"))
    L += render_rate(rate)
    L += render_solid(solid)
    L += ["", "## 4. Summary metrics", "", "| metric | value | unit |", "|---|---:|---|"]
    for k, v in m.items():
        if v["kind"] in ("error", "value", "count"):
            L.append(f"| {k} | {fmt(v['value'], '.4g')} | {v['unit']} |")
    L += ["", "## 5. Cost", "", "| stage | wall time (s) |", "|---|---:|"]
    for k, v in m.items():
        if v["kind"] == "cost":
            L.append(f"| {k[5:-2]} | {fmt(v['value'], '.1f')} |")
    L += ["", "## Figures", ""] + [f"![{f}]({f})" for f in figures]
    return "\n".join(L) + "\n"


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
    def embed(m: re.Match) -> str:
        data = base64.b64encode(Path(figures[m[2]]).read_bytes()).decode()
        return f"![{m[1]}](data:image/png;base64,{data})"

    body = markdown.markdown(_FIGURE.sub(embed, md), extensions=["tables"], output_format="html")
    return HTML_PAGE.format(body=body)
