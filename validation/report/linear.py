"""Section 1 of the report, linear frequencies: the FEM's eigenfrequencies at Omega = 0 for
several V_DC (and the ring-down at the device's Omega) against the ROM's and the closed form;
its ROM side re-scored from stored FEM rows (gyroval regress, per mode count), its metrics
(``linear.*``) and its table (docs/validation.md, section 1)."""

from __future__ import annotations

from gyroval.rom.device import OperatingPoint
from gyroval.rom.interface import Frequencies, Model
from gyroval.rom.modes import first_frequencies_hz
from gyroval.validation.report.base import ReportBase, fmt
from gyroval.validation.scoring.metric import metric
from gyroval.validation.tasks.task import Task

#: the module of the FEM task functions
FEM_TASKS = "gyroval.validation.tasks.fem"


def rom_frequencies(model: Model, op: OperatingPoint, omega_rad_s: float, v_dc_v: float) -> Frequencies:
    """The ROM's first sense and drive frequencies at (Omega, V_DC) of a linear row."""
    return model.frequencies(op.replace(omega_rad_s=omega_rad_s, v_dc_v=v_dc_v))


def linear_rel_diffs(row: dict) -> dict:
    """A linear row's ``sense_rel_diff``, ``drive_rel_diff``: ROM/FEM - 1 (None without the FEM's)."""
    for ax in ("sense", "drive"):
        f, g = row[f"rom_{ax}_hz"], row[f"fem_{ax}_hz"]
        row[f"{ax}_rel_diff"] = (f / g - 1) if g else None
    return row


def rescore_linear(model: Model, op: OperatingPoint, rows: list[dict]) -> list[dict]:
    """Stored linear rows (FEM values kept) with ``model``'s frequencies and their differences."""
    for row in rows:
        f = rom_frequencies(model, op, row["omega_rad_s"], row["v_dc_v"])
        for ax in ("sense", "drive"):
            row[f"rom_{ax}_hz"] = getattr(f, f"{ax}_hz")
        linear_rel_diffs(row)
    return rows


class LinearSection(ReportBase):
    """The linear-frequency section."""

    def ringdown_task(self) -> Task | None:
        """The FEM ring-down at the device's Omega (its gyroscopic frequencies), None when off."""
        s = self.settings
        if not (s.ringdown and self.params.omega_rad_s != 0.0):
            return None
        return Task(f"{FEM_TASKS}:fem_modes", {"device": self.device, "n_elements": s.elements}, "ring-down")

    def linear(self) -> dict:
        s = self.settings
        rows = []
        tasks = [Task(f"{FEM_TASKS}:fem_modes", {"device": self._device_at(omega_rad_s=0.0, v_dc_v=v),
                                                         "n_elements": s.elements}, f"modes V_DC={v}")
                 for v in s.modes_vdcs]
        fem = self._run(tasks, "FEM modes")
        exact = first_frequencies_hz(self.params)
        for v, r in zip(s.modes_vdcs, fem):
            rom = rom_frequencies(self.rom_model, self.op, 0.0, v)
            row = {"omega_rad_s": 0.0, "v_dc_v": v, "rom_sense_hz": rom.sense_hz, "rom_drive_hz": rom.drive_hz,
                   "fem_sense_hz": r.get("sense_hz"), "fem_drive_hz": r.get("drive_hz"),
                   "exact_sense_hz": float(exact["sense"][0]) if v == 0 else None,
                   "exact_drive_hz": float(exact["drive"][0]) if v == 0 else None, "method": "eigen"}
            rows.append(row)
        rd = self.ringdown_task()
        if rd is not None:
            r = self._run([rd], "FEM ring-down")[0]
            rom = self.rom_model.frequencies(self.op)
            if r.get("outcome") == "ok":   # sense and drive paired as the ROM's (the FEM model's frequencies)
                rows.append({"omega_rad_s": self.params.omega_rad_s, "v_dc_v": self.params.v_dc_v,
                             "rom_sense_hz": rom.sense_hz, "rom_drive_hz": rom.drive_hz,
                             "fem_sense_hz": r["sense_hz"], "fem_drive_hz": r["drive_hz"], "exact_sense_hz": None,
                             "exact_drive_hz": None, "method": "ring-down",
                             "fem_quality_factors": r["quality_factors"]})
        for row in rows:
            linear_rel_diffs(row)
        return {"rows": rows}


def linear_metrics(lin: dict) -> dict[str, dict]:
    """``linear.<axis>_rel_diff.omega<W>_vdc<V>`` and the FEM's mesh error against the closed form."""
    m: dict[str, dict] = {}
    for r in lin["rows"]:
        tag = f"omega{r['omega_rad_s']:g}_vdc{r['v_dc_v']:g}"
        for ax in ("sense", "drive"):
            m[f"linear.{ax}_rel_diff.{tag}"] = metric(
                r[f"{ax}_rel_diff"], "1", f"ROM/FEM - 1 of the first {ax} frequency at Omega = {r['omega_rad_s']:g} rad/s, "
                f"V_DC = {r['v_dc_v']:g} V ({r['method']})", "error")
        if r.get("exact_sense_hz"):
            for ax in ("sense", "drive"):
                m[f"linear.fem_vs_exact_{ax}.{tag}"] = metric(
                    r[f"fem_{ax}_hz"] / r[f"exact_{ax}_hz"] - 1, "1",
                    f"FEM/exact - 1 of the first {ax} frequency (mesh error)", "error")
    return m


def render_linear(lin: dict, mesh: dict, settings: dict) -> list[str]:
    """The section's Markdown: the table and the FEM's mesh error beside it."""
    s = settings
    L = ["## 1. Linear frequencies", "",
         "| Omega (rad/s) | V_DC (V) | method | ROM sense (Hz) | FEM sense (Hz) | ROM/FEM-1 | ROM drive (Hz) | FEM drive (Hz) | ROM/FEM-1 |",
         "|---:|---:|---|---:|---:|---:|---:|---:|---:|"]
    for r in lin["rows"]:
        L.append(f"| {r['omega_rad_s']:g} | {r['v_dc_v']:g} | {r['method']} | {r['rom_sense_hz']:.4f} | "
                 f"{fmt(r['fem_sense_hz'], '.4f')} | {fmt(r['sense_rel_diff'], '+.2e')} | {r['rom_drive_hz']:.4f} | "
                 f"{fmt(r['fem_drive_hz'], '.4f')} | {fmt(r['drive_rel_diff'], '+.2e')} |")
    return L + ["", f"FEM mesh error in the first frequency at {s['elements']} elements (vs exact): "
                    f"{fmt(mesh.get('residual_rel_error'), '.2e')} — every ROM-vs-FEM difference below this is mesh noise.",
                ""]
