"""The envelope's section of `gyroval report --envelope DIR` (Markdown; the report's HTML is the
same Markdown): read DIR/envelope.json of a `gyroval envelope --out DIR` run, copy its figures."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

from gyroval.rom.errors import UsageError

from gyroval.validation.envelope.settings import OUTCOMES
from gyroval.validation.report.base import ReportBase

FIGURES = ("envelope_modes.png", "envelope_smallest_n.png")


def load_for_report(directory: str | None) -> dict | None:
    """envelope.json of ``directory`` (--envelope) with the directory; None without the option."""
    if directory is None:
        return None
    path = Path(directory) / "envelope.json"
    if path.exists() and not path.is_file():   # a FIFO would block, a device never end
        raise UsageError(f"--envelope {directory}: {path} is not a regular file")
    try:
        doc = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise UsageError(f"--envelope {directory}: no readable envelope.json there (run gyroval envelope "
                         f"--out {directory} first; {exc.__class__.__name__})") from None
    if not isinstance(doc, dict) or not {"points", "tolerance", "settings"} <= set(doc):
        raise UsageError(f"--envelope {directory}: envelope.json lacks points, tolerance or settings")
    return {**doc, "directory": str(directory)}


def section(doc: dict, out: Path) -> tuple[list[str], list[str]]:
    """(Markdown lines, names of the figures copied into ``out``)."""
    s, tol = doc["settings"], doc["tolerance"]
    L = ["", "## Envelope: where the ROM can be trusted", "",
         f"From `gyroval envelope` in {doc['directory']}: V_DC {', '.join(f'{v:g}' for v in s['vdcs'])} V; v_ac "
         f"{', '.join(f'{v:g}' for v in s['vacs'])} V; Omega {', '.join(f'{v:g}' for v in s['omegas'])} rad/s; "
         f"FEM {s['elements']} elements; tolerance {tol:g}. Errors are ROM/FEM - 1 (docs/validation.md, \"Envelope\").",
         "", "| N | points | within tolerance | ok | dynamic pull-in | no equilibrium | failed | worst error (ok points) |",
         "|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for n in s["modes"]:
        pts = [p for p in doc["points"] if p["modes"] == n]
        c = {o: sum(p["outcome"] == o for p in pts) for o in OUTCOMES}
        w = [p["worst_rel_error"] for p in pts if p["worst_rel_error"] is not None]
        L.append(f"| {n} | {len(pts)} | {sum(p['within_tolerance'] for p in pts)} | {c['ok']} | {c['dynamic-pull-in']} | "
                 f"{c['no-equilibrium']} | {c['failed']} | {max(w):.3g} |" if w else
                 f"| {n} | {len(pts)} | 0 | {c['ok']} | {c['dynamic-pull-in']} | {c['no-equilibrium']} | {c['failed']} | — |")
    figs = []
    for name in FIGURES:
        src = Path(doc["directory"]) / name
        if src.is_file():
            shutil.copyfile(src, out / name)
            figs.append(name)
    L += [""] + [f"![{f}]({f})" for f in figs]
    return L, figs


class EnvelopeSection(ReportBase):
    """The --envelope section."""

    # --- sections ------------------------------------------------------------------------
    def envelope(self, doc: dict | None) -> tuple[list[str], list[str]] | None:
        """The envelope section (validation.report.envelope) from a `gyroval envelope` run's
        envelope.json (``doc``, None: no section): Markdown lines and the figures copied to out."""
        return section(doc, self.out) if doc else None
