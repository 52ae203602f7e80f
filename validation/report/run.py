"""`gyroval report`: the ROM checked against the exudyn model, point by point. The run order of
the sections (each a module of validation.report holding its computation, metrics and Markdown),
then the metrics and the outputs (validation.report.page). Metric definitions: docs/validation.md."""

from __future__ import annotations

import time

from gyroval.validation.report.envelope import EnvelopeSection
from gyroval.validation.report.frc import FrcSection
from gyroval.validation.report.linear import LinearSection
from gyroval.validation.report.mesh import MeshSection
from gyroval.validation.report.metrics import build_metrics
from gyroval.validation.report.page import write_outputs
from gyroval.validation.report.rate import RateSection
from gyroval.validation.report.solid import SolidSection
from gyroval.validation.report.statics import StaticSection
from gyroval.validation.report.sweeps import SweepSection


class Report(LinearSection, StaticSection, MeshSection, FrcSection, SweepSection, RateSection, EnvelopeSection,
             SolidSection):
    """One report run: ROM side, FEM tasks, metrics. ``run()`` writes everything to ``out``."""

    def run(self) -> dict:
        t_all = time.perf_counter()
        self.out.mkdir(parents=True, exist_ok=True)
        done = False
        try:
            # the FEM ring-down (one task) runs beside the ROM continuation, which does not need it
            rd = self.ringdown_task()
            self.prefetch([rd] if rd is not None else [])
            self.rom_checks()
            lin = self.linear()
            done = True
        finally:
            self.close_prefetch(interrupted=not done)
        stat = self.static()
        mesh = self.mesh()
        frc = self.frc(lin)
        sweeps = self.sweeps(frc) if self.settings.sweep else None
        rate = self.rate_response(mesh) if self.settings.rate else None
        envelope = self.envelope(self.envelope_doc)
        solid = self.solid(lin, stat, frc)
        self.timings["total"] = time.perf_counter() - t_all
        metrics = build_metrics(self.params, self.settings, lin, stat, mesh, frc, self.timings, sweeps, rate,
                                solid=solid)
        write_outputs(self.out, metrics, lin, stat, mesh, frc, sweeps, device_source=self.device_source,
                      envelope=envelope, rate=rate, solid=solid)
        return metrics
