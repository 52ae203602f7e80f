"""The report's "Rate response" section (`gyroval report --rate`, docs/validation.md "Rate
response"): per report v_ac the ROM's rate response (rom.rate) at the drive resonance and
FEM periodic orbits at a few of its rates (validation.checks.rate, each orbit a cached task),
its metrics (``rate.*``) and its Markdown table."""

from __future__ import annotations

import time
from typing import Callable

from gyroval.rom.model import GyroscopeROM
from gyroval.rom.params import DeviceParams
from gyroval.rom.rate import RateOptions, rate_response

from gyroval.validation.report.base import ReportBase
from gyroval.validation.scoring.metric import metric
from gyroval.validation.tasks.task import Task
from gyroval.validation.scoring.errors import max_abs


def level_tag(vac: float) -> str:
    """Metric suffix of a drive level: 0.1 V -> 'vac0p1', 1 V -> 'vac1'."""
    return f"vac{vac:g}".replace(".", "p").replace("-", "m")


def rate_section(params: DeviceParams, settings, rom: GyroscopeROM, run: Callable[[list[Task]], list[dict]],
                 mesh_residual_rel: float | None, timings: dict[str, float]) -> dict:
    """Per v_ac of ``settings`` (ReportSettings) the ROM rate response over 0..rate_omega_max_rad_s
    and the FEM check at rate_points of its rates (report mesh, steps, orbit tolerance and
    budget); ``run`` runs FEM tasks through the report's cache. ROM time into ``timings``."""
    from gyroval.validation.checks.rate import fem_rate_checks  # exudyn loads only for the FEM checks

    levels = []
    for vac in settings.vacs:
        t0 = time.perf_counter()
        res = rate_response(rom, RateOptions(omega_max_rad_s=settings.rate_omega_max_rad_s, v_ac_v=vac))
        timings["ROM rate response"] = timings.get("ROM rate response", 0.0) + time.perf_counter() - t0
        chk = fem_rate_checks(params, res, settings.rate_points, settings.elements, settings.steps_per_period,
                              settings.orbit_tol, settings.orbit_max_periods, run=run)
        levels.append({**chk, "rom_points": len(res.points), "rom_stop_reason": res.stop_reason,
                       "rom_com_scale_factor_m_per_rad_s": res.scale_factor_m_per_rad_s,
                       "rom_nonlinearity_ppm": res.nonlinearity_ppm})
    return {"omega_max_rad_s": settings.rate_omega_max_rad_s, "mesh_residual_rel_error": mesh_residual_rel,
            "levels": levels}


def rate_metrics(rate: dict | None) -> dict[str, dict]:
    """The section's metrics, per drive level (tag :func:`level_tag`)."""
    m: dict[str, dict] = {}
    if not rate:
        return m
    for lv in rate["levels"]:
        tag, rows = level_tag(lv["v_ac_v"]), lv["rates"]
        m[f"rate.scale_factor_rel_diff.{tag}"] = metric(
            lv.get("scale_factor_rel_diff"), "1", "FEM/ROM - 1 of the scale factor: line through zero of the beam-end "
            "sense half peak-to-peak amplitude over the FEM-checked rates (FEM periodic orbits vs the ROM's rate "
            f"response at the drive resonance), v_ac = {lv['v_ac_v']:g} V (the rate.* metrics are not recomputed by "
            "gyroval regress without --metrics)", "error")
        for ax in ("sense", "drive"):
            m[f"rate.max_{ax}_rel_diff.{tag}"] = metric(
                max_abs(r[f"{ax}_rel_diff"] for r in rows), "1",
                f"largest |FEM/ROM - 1| of the beam-end {ax} half peak-to-peak amplitude over the checked rates "
                "(missing if an orbit did not converge)", "error")
        for model in ("rom", "fem"):
            m[f"rate.{model}_scale_factor_m_per_rad_s.{tag}"] = metric(
                lv.get(f"{model}_scale_factor_m_per_rad_s"), "m/(rad/s)",
                f"{model.upper()} scale factor, beam end, half peak-to-peak, through zero of the checked rates")
        m[f"rate.max_fem_residual.{tag}"] = metric(
            lv.get("max_fem_residual"), "1", "largest relative residual ||P(z) - z|| / ||z|| of the converged FEM "
            "rate orbits")
        m[f"rate.fem_orbits_converged.{tag}"] = metric(
            sum(r["outcome"] == "converged" for r in rows), "count", "FEM rate orbits converged", "count")
        m[f"rate.fem_orbit_periods.{tag}"] = metric(
            sum(r.get("periods_integrated") or 0 for r in rows), "count",
            "one-period FEM integrations of the rate orbits (Newton + multipliers)", "cost")
    return m


def fmt(v, spec: str) -> str:
    return "—" if v is None else format(v, spec)


def render_rate(rate: dict | None) -> list[str]:
    """Markdown of the section (a line saying how to run it without --rate)."""
    L = ["", "### Rate response", ""]
    if not rate:
        return L + ["Not run (`gyroval report --rate` runs it)."]
    mesh = rate.get("mesh_residual_rel_error")
    L += [f"ROM rate response (continuation in Omega, 0..{rate['omega_max_rad_s']:g} rad/s, at the drive "
          "resonance) against FEM periodic orbits at exactly the ROM's rates (Newton-Krylov from the ROM's orbit; "
          "docs/validation.md, \"Rate response\"). Amplitudes: beam-end half peak-to-peak; differences FEM/ROM - 1. "
          f"FEM mesh residual (first-frequency error) {fmt(mesh, '.1e')}: it detunes the sense mode against "
          "the fixed drive frequency, which moves the sense amplitude by ~3.8e-3 per Hz on the default device.", "",
          "| v_ac (V) | f (Hz) | Omega (rad/s) | FEM outcome | FEM residual | sense ROM (m) | sense FEM/ROM-1 | "
          "drive FEM/ROM-1 | stable ROM / FEM |", "|---:|---:|---:|---|---:|---:|---:|---:|---|"]
    yn = {True: "yes", False: "no", None: "-"}
    for lv in rate["levels"]:
        for r in lv["rates"]:
            L.append(f"| {lv['v_ac_v']:g} | {lv['freq_hz']:.3f} | {r['omega_rad_s']:.4g} | {r['outcome']} | "
                     f"{fmt(r['residual'], '.1e')} | {r['rom_sense_half_pp_m']:.4e} | "
                     f"{fmt(r['sense_rel_diff'], '+.2e')} | {fmt(r['drive_rel_diff'], '+.2e')} | "
                     f"{yn[r['rom_stable']]} / {yn[r['fem_stable']]} |")
    L += ["", "| v_ac (V) | ROM scale factor (m/(rad/s)) | FEM scale factor (m/(rad/s)) | FEM/ROM-1 | "
          "max FEM residual | mesh residual | elements |", "|---:|---:|---:|---:|---:|---:|---:|"]
    for lv in rate["levels"]:
        L.append(f"| {lv['v_ac_v']:g} | {fmt(lv.get('rom_scale_factor_m_per_rad_s'), '.6e')} | "
                 f"{fmt(lv.get('fem_scale_factor_m_per_rad_s'), '.6e')} | {fmt(lv.get('scale_factor_rel_diff'), '+.2e')} | "
                 f"{fmt(lv.get('max_fem_residual'), '.1e')} | {fmt(mesh, '.1e')} | {lv['elements']} |")
    return L


class RateSection(ReportBase):
    """The --rate section."""

    def rate_response(self, mesh: dict) -> dict:
        """The --rate section (validation.report.rate): every FEM orbit a cached task."""
        return rate_section(self.params, self.settings, self.rom, lambda tasks: self._run(tasks, "FEM rate orbits"),
                            mesh.get("residual_rel_error"), self.timings)
