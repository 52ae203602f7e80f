"""metrics.json of the report: every number with its unit, definition and kind (error, value,
count, cost), each section's from its own module, in the report's order; definitions in
docs/validation.md. gyroval regress recomputes the ROM side of these (validation.report.rescore)."""

from __future__ import annotations

from dataclasses import asdict

from gyroval.validation.report.folds import fold_metrics
from gyroval.validation.report.frc import frc_metrics
from gyroval.validation.report.linear import linear_metrics
from gyroval.validation.report.mesh import mesh_metrics
from gyroval.validation.report.mode_counts import mode_metrics, per_mode
from gyroval.validation.report.rate import rate_metrics
from gyroval.validation.report.solid_output import solid_metrics
from gyroval.validation.report.statics import static_metrics
from gyroval.validation.report.sweeps import sweep_metrics
from gyroval.validation.scoring.metric import metric
from gyroval.validation.tasks.task import code_version

METRICS_VERSION = 1


def build_metrics(params, settings, lin, stat, mesh, frc, timings, sweeps: dict | None = None,
                  rate: dict | None = None, solid: dict | None = None) -> dict:
    """metrics.json: every number with unit and definition (docs/validation.md). With several mode
    counts (frc["modes"], the first the report's ROM) also every error per N (mode_metrics); with
    ``rate`` (the --rate section, validation.report.rate) its ``rate.*`` metrics."""
    m: dict[str, dict] = {}
    modes = list(frc.get("modes") or [1])
    m.update(linear_metrics(lin))
    m.update(static_metrics(stat))
    m.update(mesh_metrics(mesh))
    m.update(frc_metrics(frc, settings.vacs))
    m.update(fold_metrics(frc.get("folds")))
    m.update(sweep_metrics(sweeps))
    m.update(rate_metrics(rate))
    m.update(solid_metrics(solid))
    per = None
    if len(modes) > 1:
        per = per_mode(params, modes, lin, stat, frc)
        m.update(mode_metrics(per))
    for k, v in timings.items():
        m[f"cost.{k.lower().replace(' ', '_')}_s"] = metric(v, "s", f"wall time: {k}", "cost")
    reference = {"linear": lin, "static": stat, "mesh": {k: v for k, v in mesh.items() if k != "rows"},
                 "fem_folds": frc.get("folds") or [],
                 "frc_checks": frc["checks"], "fem_linear_drive_hz": frc["fem_linear_drive_hz"]}
    if sweeps:
        reference["sweeps"] = sweeps
    if rate:
        reference["rate"] = rate
    if solid:
        reference["solid"] = solid
    if per:
        reference["modes"] = per
    return {"metrics_version": METRICS_VERSION, "code_version": code_version(), "device": params.to_dict(),
            "settings": asdict(settings), "metrics": m, "reference": reference, "modes": modes}
