"""The report's mesh section: the FEM's first frequencies against the closed form on a few
meshes (cable elements, Omega = 0), the mesh error at the report's mesh (the floor of every
ROM-vs-FEM difference) and its metric ``mesh.residual_rel_error``."""

from __future__ import annotations

from gyroval.validation.report.base import ReportBase
from gyroval.validation.report.linear import FEM_TASKS
from gyroval.validation.scoring.metric import metric
from gyroval.validation.tasks.task import Task


class MeshSection(ReportBase):
    """The mesh section."""

    def mesh(self) -> dict:
        s = self.settings
        els = sorted(set(s.convergence_elements) | {s.elements})
        r = self._run([Task(f"{FEM_TASKS}:fem_convergence",
                            {"device": self._device_at(omega_rad_s=0.0), "elements": els,
                             "formulations": ["cable"]}, "convergence")], "FEM convergence")[0]
        if r.get("outcome") != "ok":
            return {"rows": [], "residual_rel_error": None, "error": r.get("error")}
        rows = r["rows"]
        at = next(x for x in rows if x["n_elements"] == s.elements)
        residual = max(abs(at["sense_rel_error"]), abs(at["drive_rel_error"]))
        self.mesh_residual_rel = residual   # beside the FEM folds (frc)
        return {"rows": rows, "rates": r["rates"], "residual_rel_error": residual, "elements": s.elements}


def mesh_metrics(mesh: dict) -> dict[str, dict]:
    """``mesh.residual_rel_error``."""
    return {"mesh.residual_rel_error": metric(mesh["residual_rel_error"], "1",
                                              "FEM first-frequency error vs exact at the validation mesh", "error")}
