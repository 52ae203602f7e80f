"""The report's outputs: metrics.json, verdict.json, CSV tables, figures, report.md and
report.html (the same Markdown converted by the ``markdown`` library, tables extension, into one
self-contained page, figures embedded as base64 data URIs). The page's order: the verdict
(validation.report.verdict), the key figures (FRC overlay, error plot), the sections in the
report's order, the other figures, the raw metrics grouped by section with units and
definitions (validation.report.units), the cost."""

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
from gyroval.validation.report.solid_output import render_solid
from gyroval.validation.report.statics import render_statics
from gyroval.validation.report.sweeps import render_sweeps
from gyroval.validation.report.units import display_unit
from gyroval.validation.report.verdict import render_verdict, report_verdict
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
    verdict = report_verdict(metrics, lin, stat, mesh, frc)
    atomic_write_text(out / "verdict.json", json.dumps(jsonable(verdict), indent=1))
    md = render_markdown(metrics, lin, stat, mesh, frc, list(figs), sweeps, device_source=device_source, rate=rate,
                         verdict=verdict, solid=solid)
    if envelope:
        md += "\n".join(envelope[0]) + "\n"
        figs.update({name: out / name for name in envelope[1]})
    atomic_write_text(out / "report.md", md)
    atomic_write_text(out / "report.html", render_html(md, {k: out / k for k in figs}))


#: the figures shown right after the verdict (the others follow the sections)
KEY_FIGURES = ("frc_overlay.png", "frc_errors.png")

#: the raw metrics' groups: name prefix -> heading, in the page's order (others: under their prefix)
METRIC_GROUPS = {"linear": "Linear frequencies", "static": "Statics", "mesh": "Mesh", "frc": "Frequency response",
                 "sweep": "Frequency sweeps", "rate": "Rate response", "modes": "Per mode count",
                 "solid": "Model form (beam against solid)"}


def render_markdown(metrics: dict, lin: dict, stat: dict, mesh: dict, frc: dict, figures: list[str],
                    sweeps: dict | None = None, device_source: str | None = None, rate: dict | None = None,
                    verdict: dict | None = None, solid: dict | None = None) -> str:
    """report.md: the device line, the verdict (``verdict``: verdict.report_verdict), the key
    figures, the sections (the model-form section last: ``solid``, validation.report.solid), the other figures, the raw metrics by group, the cost."""
    m = metrics["metrics"]
    s = metrics["settings"]
    L = render_head(metrics, device_source, verdict)
    key = [f for f in KEY_FIGURES if f in figures]
    L += ["## Key figures", ""] + [f"![{f}]({f})" for f in key] + [""]
    L += ["Errors below are ROM relative to FEM; metric definitions in docs/validation.md. The FEM's integrator "
          "period error is corrected in the excitation.", ""]
    L += render_linear(lin, mesh, s)
    L += render_statics(stat)
    L += render_frc(metrics, lin, mesh, frc)
    L += render_folds(frc.get("folds") or [])
    L += render_sweeps(sweeps, s, mesh)
    L += render_modes(metrics.get("reference", {}).get("modes"))
    L += render_rate(rate)
    L += render_solid(solid)
    rest = [f for f in figures if f not in key]
    if rest:
        L += ["", "## Figures", ""] + [f"![{f}]({f})" for f in rest]
    L += render_raw_metrics(m)
    L += ["", "## Cost", "", "| stage | wall time (s) |", "|---|---:|"]
    for k, v in m.items():
        if v["kind"] == "cost" and k.startswith("cost."):
            L.append(f"| {k[5:-2]} | {fmt(v['value'], '.1f')} |")
    return "\n".join(L) + "\n"


def render_head(metrics: dict, device_source: str | None, verdict: dict | None) -> list[str]:
    """The page's first screen: the title, the device line and the verdict."""
    s = metrics["settings"]
    L = ["# gyroval report", "",
         f"Device: {device_source or 'as listed in metrics.json (device)'}, V_DC = {metrics['device']['v_dc_v']:g} V, "
         f"Omega = {metrics['device']['omega_rad_s']:g} rad/s, Q = {metrics['device']['quality_factor']:g}. "
         f"FEM: exudyn, {s['elements']} ANCF cable elements, {s['steps_per_period']} steps per period. "
         f"Code {metrics['code_version']}." + (" **Quick run** (coarse settings)." if s["quick"] else ""), ""]
    return L + (render_verdict(verdict) if verdict else [])


def _cell(text: str) -> str:
    """Text for a Markdown table cell (a literal | escaped)."""
    return text.replace("|", "\\|")


def render_raw_metrics(m: dict) -> list[str]:
    """Every error, value and count of metrics.json under its section's heading: name, value, unit
    (units.display_unit: a ratio says what it is relative to), definition."""
    groups: dict[str, list[str]] = {}
    for k, v in m.items():
        if v["kind"] in ("error", "value", "count"):
            groups.setdefault(k.split(".", 1)[0], []).append(k)
    L = ["", "## Raw metrics", "", "The names of metrics.json (`gyroval regress` compares them); definitions also "
         "in docs/validation.md.", ""]
    for g in sorted(groups, key=lambda g: (list(METRIC_GROUPS).index(g) if g in METRIC_GROUPS else len(METRIC_GROUPS), g)):
        L += [f"### {METRIC_GROUPS.get(g, g)} (`{g}.*`)", "", "| metric | value | unit | definition |", "|---|---:|---|---|"]
        for k in groups[g]:
            v = m[k]
            L.append(f"| {k} | {fmt(v['value'], '.4g')} | {_cell(display_unit(k, v['unit']))} | {_cell(v['definition'])} |")
        L.append("")
    return L


#: the page around the converted Markdown (one template: title, style, body)
HTML_PAGE = """<!doctype html>
<html><head><meta charset="utf-8"><title>gyroval report</title>
<style>body{{font-family:sans-serif;max-width:1100px;margin:2em auto;}}table{{border-collapse:collapse;font-size:0.85em}}
td,th{{border:1px solid #bbb;padding:2px 6px;text-align:left}}img{{max-width:100%}}</style></head>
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
