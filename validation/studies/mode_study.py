"""ROM accuracy against mode count: the N-mode ROM for N = 1, 2, 3 side by
side with the exudyn FEM and, where one exists, the closed form (Euler-Bernoulli beam + rigid
tip body under the CoM force); the FRC check points per N (:func:`run_frc_study`: one quick
report's FEM results, every error re-scored per N by validation.report.mode_counts).

Quantities (Omega = 0, as the FEM's statics and eigen solve; sense axis):
* static CoM deflection at several V_DC (closed form: u (1-u)^2 = nu h V^2, h = the exact CoM
  flexibility rom.modes.static_flexibility; docs/rom-derivation.md section 10);
* static pull-in voltage (closed form: rom.statics.beam_pullin_voltage_v);
* first linear frequency under V_DC (exact at V_DC = 0: rom.modes.first_frequencies_hz; the
  FEM's eigen solve about its static state otherwise).
Errors are relative; the FEM's own residual (FEM against the closed form) is the floor below
which a ROM-FEM difference says nothing about the ROM.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.optimize import brentq

from gyroval.rom.model import GyroscopeROM
from gyroval.rom.modes import first_frequencies_hz, sense_plane, static_flexibility
from gyroval.rom.params import DeviceParams
from gyroval.rom.statics import beam_pullin_voltage_v
from gyroval.validation.scoring.errors import rel_diff
from gyroval.validation.models import model_for
from gyroval.validation.ranges import ELEMENTS, MODES
from gyroval.validation.report.run import Report
from gyroval.validation.report.settings import ReportSettings
from gyroval.validation.files import atomic_write_json, atomic_write_text, save_figure


@dataclass(frozen=True)
class ModeStudySettings:
    modes: tuple[int, ...] = (1, 2, 3)
    deflection_vdc_v: tuple[float, ...] = (10.0, 20.0, 30.0)
    frequency_vdc_v: tuple[float, ...] = (0.0, 10.0, 20.0)
    elements: int = 8

    def __post_init__(self) -> None:
        if not self.modes or not all(MODES.contains(n) for n in self.modes):
            raise ValueError(f"modes = {self.modes}: each must be in {MODES.text()}")
        if not ELEMENTS.contains(self.elements):
            raise ValueError(f"elements = {self.elements}: must be in {ELEMENTS.text()}")


def exact_com_deflection_m(params: DeviceParams, v_dc_v: float) -> float:
    """Closed-form sense CoM deflection of the Euler-Bernoulli beam + tip body at Omega = 0;
    nan at or above the exact pull-in."""
    h = static_flexibility(sense_plane(params)) * params.second_moment_y_m4 / params.second_moment_z_m4
    load = GyroscopeROM(params).coeffs.nu * h * v_dc_v**2
    if load >= 4 / 27:
        return float("nan")
    return params.gap_m * brentq(lambda u: u * (1 - u) ** 2 - load, 0.0, 1 / 3, xtol=1e-17) if load else 0.0


def _fem_values(params: DeviceParams, s: ModeStudySettings) -> dict:
    """The FEM's pull-in, deflections and frequencies (the FEM model's statics and frequencies)."""
    fem, op = model_for("fem", params.device, elements=s.elements), params.operating
    out = {"pullin_voltage_v": fem.statics(op).pullin_voltage_v}
    for v in s.deflection_vdc_v:
        st = fem.statics(op.replace(v_dc_v=v), pullin=False)
        out[("deflection", v)] = st.sense_deflection_m if st.has_equilibrium else float("nan")
    for v in s.frequency_vdc_v:
        out[("frequency", v)] = fem.frequencies(op.replace(v_dc_v=v)).sense_hz
    return out


def run_study(params: DeviceParams, settings: ModeStudySettings = ModeStudySettings(), fem: bool = True) -> list[dict]:
    """Rows {quantity, v_dc_v, modes, rom, fem, exact, err_vs_fem, err_vs_exact, fem_vs_exact}."""
    params = params.replace(omega_rad_s=0.0)
    ref = _fem_values(params, settings) if fem else {}
    exact_f = float(first_frequencies_hz(params, 1)["sense"][0])
    rows = []
    op = params.operating
    for n in settings.modes:
        rom = model_for("rom", params.device, n_modes=n)
        cases = [("pullin_voltage_v", None, rom.statics(op).details["sense_pullin_voltage_v"],
                  beam_pullin_voltage_v(params, "sense"), ref.get("pullin_voltage_v", np.nan))]
        for v in settings.deflection_vdc_v:
            cases.append(("sense_com_deflection_m", v, rom.statics(op.replace(v_dc_v=v)).sense_deflection_m,
                          exact_com_deflection_m(params, v), ref.get(("deflection", v), np.nan)))
        for v in settings.frequency_vdc_v:
            f = rom.frequencies(op.replace(v_dc_v=v)).sense_hz
            cases.append(("sense_hz", v, f, exact_f if v == 0.0 else np.nan, ref.get(("frequency", v), np.nan)))
        for quantity, v, value, exact, fem_value in cases:
            rows.append({"quantity": quantity, "v_dc_v": v, "modes": n, "rom": float(value),
                         "fem": float(fem_value), "exact": float(exact),
                         "err_vs_fem": rel_diff(value, fem_value), "err_vs_exact": rel_diff(value, exact),
                         "fem_vs_exact": rel_diff(fem_value, exact)})
    return rows


def _label(r: dict) -> str:
    return r["quantity"] + ("" if r["v_dc_v"] is None else f" at {r['v_dc_v']:g} V")


def table(rows: list[dict]) -> str:
    """Plain-text table of the study."""
    head = f"{'quantity':<34} {'N':>2} {'ROM':>16} {'vs FEM':>10} {'vs exact':>10} {'FEM vs exact':>12}"

    def fmt(x):
        return f"{x:>10.2e}" if x is not None else f"{'-':>10}"
    lines = [head] + [f"{_label(r):<34} {r['modes']:>2} {r['rom']:>16.9g} {fmt(r['err_vs_fem'])} "
                      f"{fmt(r['err_vs_exact'])} {fmt(r['fem_vs_exact']):>12}" for r in rows]
    return "\n".join(lines)


def plot(rows: list[dict], path: Path) -> Path:
    """|error| against N per quantity (vs the closed form where it exists, else vs the FEM), with
    the FEM's own residual against the closed form dashed."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.5))
    for k, label in enumerate(dict.fromkeys(_label(r) for r in rows)):
        rs = [r for r in rows if _label(r) == label]
        use_exact = rs[0]["err_vs_exact"] is not None
        key = "err_vs_exact" if use_exact else "err_vs_fem"
        pts = [(r["modes"], abs(r[key])) for r in rs if r[key] is not None]
        if not pts:
            continue
        n, e = np.array(pts).T
        line, = ax.semilogy(n, np.maximum(e, 1e-16), "o-", label=f"{label} ({'exact' if use_exact else 'FEM'})")
        floor = rs[0]["fem_vs_exact"]
        if use_exact and floor is not None:
            ax.axhline(max(abs(floor), 1e-16), color=line.get_color(), ls="--", lw=0.8)
    return _save_error_plot(fig, ax, rows, "|ROM / reference - 1|  (dashed: FEM vs exact)", path, 7)


def _save_error_plot(fig, ax, rows: list[dict], ylabel: str, path: Path, fontsize: int) -> Path:
    """Axes of an error-against-N figure (x: N, log y), saved to ``path`` (PNG)."""
    import matplotlib.pyplot as plt

    ax.set_xlabel("modes per bending plane N")
    ax.set_ylabel(ylabel)
    ax.set_xticks(sorted({r["modes"] for r in rows}))
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=fontsize)
    fig.tight_layout()
    save_figure(fig, path, dpi=120)
    plt.close(fig)
    return path


def write_outputs(rows: list[dict], out: Path) -> dict[str, Path]:

    out = Path(out)
    paths = {"json": out / "mode_study.json", "csv": out / "mode_study.csv", "png": out / "mode_study.png"}
    atomic_write_json(paths["json"], {"rows": rows})
    keys = list(rows[0])
    atomic_write_text(paths["csv"], "\n".join([",".join(keys)] + [",".join("" if r[k] is None else repr(r[k]) for k in keys)
                                                                for r in rows]) + "\n")
    plot(rows, paths["png"])
    return paths


# --- FRC check points per N (validation.report.mode_counts on one report run's FEM results) ----------
#: FEM mesh of the study's FRC part: 4 elements (mesh residual 1.6e-6 in the first frequencies)
FRC_ELEMENTS = 4


def run_frc_study(params: DeviceParams, modes: tuple[int, ...], out: Path, elements: int = FRC_ELEMENTS,
                  workers: int = 2, progress: bool = False) -> dict:
    """The quick report (validation.report: 0.1 V and 1 V check points, FEM folds; ``elements``)
    with every error repeated per N (validation.report.mode_counts); writes it to ``out``/report. Returns
    its metrics.json document (per-N rows in reference.modes, metrics modes.N<n>.*)."""

    if len(modes) < 2:
        raise ValueError(f"modes = {modes}: the FRC study compares at least two mode counts")
    settings = ReportSettings.quick_settings(elements=elements)
    return Report(params, settings, Path(out) / "report", workers=workers, progress=progress, modes=modes).run()


def frc_rows(metrics: dict) -> list[dict]:
    """The per-N rows of the FRC and fold quantities, each with the floor and the mesh residual."""
    mesh = metrics["metrics"]["mesh.residual_rel_error"]["value"]
    return [r | {"mesh_residual": mesh} for r in metrics["reference"]["modes"]["rows"]
            if r["quantity"].startswith("frc.")]


def _frc_label(r: dict) -> str:
    q = r["quantity"][4:].replace("max_rel_err.", "extrema ").replace("_rel_err.", " frequency ")
    return f"{q.replace('abs_freq', 'equal f').replace('detuning', 'equal detuning')} at {r['vac_v']:g} V"


def frc_table(rows: list[dict]) -> str:
    """Plain-text table: |ROM - FEM| per quantity and N, with the floor (FEM orbit residual or fold fit)."""
    def fmt(x):
        return f"{x:>10.2e}" if x is not None else f"{'-':>10}"
    head = f"{'FRC quantity':<40} {'N':>2} {'|error|':>10} {'floor':>10}"
    return "\n".join([head] + [f"{_frc_label(r):<40} {r['modes']:>2} {fmt(None if r['error'] is None else abs(r['error']))}"
                               f" {fmt(r['floor'])}" for r in rows])


def plot_frc(rows: list[dict], path: Path) -> Path:
    """|ROM/FEM - 1| against N per FRC quantity; dashed: its floor (the FEM orbits' residual,
    or the fold fit's own error), dotted black: the FEM mesh residual."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 5))
    for label in dict.fromkeys(_frc_label(r) for r in rows):
        rs = [r for r in rows if _frc_label(r) == label and r["error"] is not None]
        if not rs:
            continue
        line, = ax.semilogy([r["modes"] for r in rs], [max(abs(r["error"]), 1e-16) for r in rs], "o-", label=label)
        if rs[0]["floor"]:
            ax.axhline(rs[0]["floor"], color=line.get_color(), ls="--", lw=0.8)
    if rows and rows[0]["mesh_residual"]:
        ax.axhline(rows[0]["mesh_residual"], color="k", ls=":", lw=1.0, label="FEM mesh residual")
    return _save_error_plot(fig, ax, rows, "|ROM / FEM - 1|  (dashed: floor of that quantity)", path, 6)


def write_frc_outputs(metrics: dict, out: Path) -> dict[str, Path]:
    """mode_frc.json (the per-N rows) and mode_frc.png in ``out``."""

    rows = frc_rows(metrics)
    out = Path(out)
    paths = {"frc_json": out / "mode_frc.json", "frc_png": out / "mode_frc.png",
             "metrics": out / "report" / "metrics.json"}
    atomic_write_json(paths["frc_json"], {"rows": rows})
    plot_frc(rows, paths["frc_png"])
    return paths
