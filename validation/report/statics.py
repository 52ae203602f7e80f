"""Section 2 of the report, statics: the CoM deflection under several V_DC and the static pull-in
voltage, FEM against ROM (and the exact beam's pull-in); the ROM side re-scored from stored FEM
rows, the metrics (``static.*``) and the table (docs/validation.md, section 2)."""

from __future__ import annotations

from gyroval.rom.device import OperatingPoint
from gyroval.rom.interface import Model
from gyroval.rom.statics import beam_pullin_voltage_v
from gyroval.validation.report.base import ReportBase, fmt
from gyroval.validation.report.linear import FEM_TASKS
from gyroval.validation.scoring.metric import metric
from gyroval.validation.tasks.task import Task


def rom_deflection_m(model: Model, op: OperatingPoint, v_dc_v: float) -> float | None:
    """The ROM's static sense CoM deflection (m) at V_DC; None without an equilibrium."""
    st = model.statics(op.replace(v_dc_v=v_dc_v))
    return st.sense_deflection_m if st.has_equilibrium else None


def deflection_rel_diff(rom_m: float | None, fem_m: float | None) -> float | None:
    """ROM/FEM - 1 of a deflection; None where either is missing or zero (V_DC = 0)."""
    return (rom_m / fem_m - 1) if rom_m and fem_m else None


def pullin_rel_diff(rom_v: float, fem_v: float | None) -> float | None:
    """ROM/FEM - 1 of the static pull-in voltage; None without the FEM's."""
    return rom_v / fem_v - 1 if fem_v else None


def rescore_statics(model: Model, op: OperatingPoint, stat: dict) -> dict:
    """A stored statics section (FEM values kept) with ``model``'s deflections and pull-in."""
    for row in stat["rows"]:
        d = rom_deflection_m(model, op, row["v_dc_v"])
        row["rom_sense_deflection_m"] = d
        row["rel_diff"] = deflection_rel_diff(d, row["fem_sense_deflection_m"])
    stat["rom_pullin_v"] = model.statics(op).pullin_voltage_v
    stat["pullin_rel_diff"] = pullin_rel_diff(stat["rom_pullin_v"], stat.get("fem_pullin_v"))
    return stat


class StaticSection(ReportBase):
    """The statics section."""

    def static(self) -> dict:
        s = self.settings
        tasks = [Task(f"{FEM_TASKS}:fem_static", {"device": self._device_at(v_dc_v=v), "n_elements": s.elements},
                      f"static V_DC={v}") for v in s.static_vdcs]
        tasks.append(Task(f"{FEM_TASKS}:fem_pullin", {"device": self.device, "n_elements": s.elements},
                          "pull-in"))
        res = self._run(tasks, "FEM statics")
        rows = []
        for v, r in zip(s.static_vdcs, res[:-1]):
            rom_d = rom_deflection_m(self.rom_model, self.op, v)
            fem_d = r.get("sense_deflection_m")
            rows.append({"v_dc_v": v, "rom_sense_deflection_m": rom_d, "fem_sense_deflection_m": fem_d,
                         "fem_drive_deflection_m": r.get("drive_deflection_m"),
                         "rel_diff": deflection_rel_diff(rom_d, fem_d)})
        pull = res[-1]
        rom_pi = self.rom_model.statics(self.op).pullin_voltage_v
        return {"rows": rows, "rom_pullin_v": rom_pi, "fem_pullin_v": pull.get("pullin_voltage_v"),
                "beam_pullin_v": beam_pullin_voltage_v(self.params),
                "pullin_rel_diff": pullin_rel_diff(rom_pi, pull.get("pullin_voltage_v"))}


def static_metrics(stat: dict) -> dict[str, dict]:
    """``static.sense_deflection_rel_diff.vdc<V>``, ``static.pullin_rel_diff`` and both pull-in voltages."""
    m: dict[str, dict] = {}
    for r in stat["rows"]:
        m[f"static.sense_deflection_rel_diff.vdc{r['v_dc_v']:g}"] = metric(
            r["rel_diff"], "1", f"ROM/FEM - 1 of the static CoM deflection (sense) at V_DC = {r['v_dc_v']:g} V", "error")
    m["static.pullin_rel_diff"] = metric(stat["pullin_rel_diff"], "1", "ROM/FEM - 1 of the static pull-in voltage",
                                          "error")
    m["static.rom_pullin_v"] = metric(stat["rom_pullin_v"], "V", "ROM static pull-in voltage (closed form)")
    m["static.fem_pullin_v"] = metric(stat["fem_pullin_v"], "V", "FEM static pull-in voltage (bisection)")
    return m


def render_statics(stat: dict) -> list[str]:
    """The section's Markdown."""
    L = ["## 2. Statics", "",
         "| V_DC (V) | ROM CoM deflection (m) | FEM CoM deflection (m) | ROM/FEM-1 |", "|---:|---:|---:|---:|"]
    for r in stat["rows"]:
        L.append(f"| {r['v_dc_v']:g} | {fmt(r['rom_sense_deflection_m'])} | {fmt(r['fem_sense_deflection_m'])} | "
                 f"{fmt(r['rel_diff'], '+.2e')} |")
    return L + ["", f"Static pull-in: ROM {stat['rom_pullin_v']:.5f} V, FEM {fmt(stat['fem_pullin_v'], '.5f')} V, "
                    f"exact beam {stat['beam_pullin_v']:.5f} V (ROM/FEM-1 = {fmt(stat['pullin_rel_diff'], '+.2e')}).", ""]
