"""`gyroval report`: the ROM checked against the exudyn model, point by point.

Builds the ROM results (cheap, in process), schedules every FEM run as a cached task
(validation.tasks), then assembles metrics.json, CSV tables, figures, report.md and a
self-contained report.html. Metric definitions: docs/validation.md.
"""

from __future__ import annotations

import base64
import csv
import io
import json
import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from gyroval.rom.continuation import periodic_orbit
from gyroval.rom.frc import FrcOptions, frequency_response, gyroscope_problem
from gyroval.rom.frequencies import linear_frequencies
from gyroval.rom.model import GyroscopeROM
from gyroval.rom.params import DeviceParams
from gyroval.rom.simulate import orbit_extrema
from gyroval.rom.statics import beam_pullin_voltage_v, static_equilibrium

from . import compare
from .jsonutil import jsonable
from .tasks import Task, TaskCache, atomic_write_text, code_version, run_tasks

METRICS_VERSION = 1


@dataclass(frozen=True)
class ReportSettings:
    """What the report computes. Defaults: the full run (<= 10 min on 2 cores)."""

    vacs: tuple[float, ...] = (0.1, 1.0)
    points: int = 10                  # FRC check points per curve spread by arclength (+ fold extras)
    elements: int = 8
    steps_per_period: int = 600
    steady_rtol: float = 1e-5
    # cost cap per FEM transient: warm starts settle in 130-320 periods; near a fold or at 0.1 V
    # resonance (sense/drive beating) they do not within 1500 either, and are scored from the last orbit
    max_periods: int = 600
    unstable_min_periods: int = 300   # FEM started on an unstable ROM orbit runs at least this long
    # ... and up to this long when the ROM's multiplier says it can leave and settle in time:
    # departure ln(1000)/ln(mu) + 500 periods (1 V, mu = 1.00464: left 1100, settled ~1700)
    unstable_max_periods: int = 2000
    static_vdcs: tuple[float, ...] = (0.0, 5.0, 10.0, 20.0, 30.0)
    modes_vdcs: tuple[float, ...] = (0.0, 5.0, 10.0, 20.0)
    convergence_elements: tuple[int, ...] = (2, 4, 8, 16)
    ringdown: bool = True             # FEM gyroscopic frequencies at the device's Omega
    quick: bool = False
    # FEM (and ROM) stepwise sweeps up and down through the bistable band (--sweep): jumps vs
    # the ROM folds. The sweep's own mesh and step: 4 elements (mesh error 1.6e-6, 0.06 Hz),
    # 300 steps per period (period error corrected in the excitation); the jump is bisected to
    # sweep_refine_hz; each step runs to the Aitken estimate sweep_rtol or sweep_max_periods
    sweep: bool = False
    sweep_vac: float | None = None    # default: the largest v_ac whose ROM curve folds
    sweep_step_hz: float = 5.0
    sweep_refine_hz: float = 0.5
    sweep_margin_hz: float = 25.0     # grid from fold_low - margin to fold_high + margin
    sweep_elements: int = 4
    sweep_steps_per_period: int = 300
    sweep_max_periods: int = 1000
    sweep_rtol: float = 1e-4

    def __post_init__(self) -> None:
        if self.points < 2:
            raise ValueError(f"points = {self.points}: must be >= 2")
        if not 1 <= self.elements <= 256:
            raise ValueError(f"elements = {self.elements}: must be in [1, 256]")
        if not self.vacs:
            raise ValueError("vacs: give at least one drive amplitude")
        if self.steps_per_period < 20:
            raise ValueError(f"steps_per_period = {self.steps_per_period}: must be >= 20")
        if self.max_periods < 20:
            raise ValueError(f"max_periods = {self.max_periods}: must be >= 20 (the FEM's minimum run)")
        for name in ("sweep_step_hz", "sweep_refine_hz", "sweep_margin_hz", "sweep_rtol"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} = {v!r}: must be > 0")
        if self.sweep_refine_hz > self.sweep_step_hz:
            raise ValueError(f"sweep_refine_hz = {self.sweep_refine_hz!r}: must be <= sweep_step_hz "
                             f"= {self.sweep_step_hz!r}")
        if self.sweep_vac is not None and self.sweep_vac not in self.vacs:
            raise ValueError(f"sweep_vac = {self.sweep_vac!r}: must be one of vacs {list(self.vacs)}")
        if not 1 <= self.sweep_elements <= 256:
            raise ValueError(f"sweep_elements = {self.sweep_elements}: must be in [1, 256]")
        if self.sweep_max_periods < 20:
            raise ValueError(f"sweep_max_periods = {self.sweep_max_periods}: must be >= 20")

    @classmethod
    def quick_settings(cls, **kw) -> "ReportSettings":
        """About a minute on 2 cores: 3 points per curve (+ the fold extras), 4 elements (mesh error
        1.6e-6), 300 steps per period, coarse steady-state tolerance, no ring-down."""
        base = dict(points=3, elements=4, steps_per_period=300, steady_rtol=1e-4, max_periods=300,
                    unstable_min_periods=150, unstable_max_periods=300, static_vdcs=(0.0, 10.0, 30.0),
                    modes_vdcs=(0.0, 10.0), convergence_elements=(2, 4, 8), ringdown=False, quick=True,
                    sweep_step_hz=10.0, sweep_refine_hz=2.5, sweep_margin_hz=15.0, sweep_max_periods=300,
                    sweep_rtol=1e-3)
        base.update({k: v for k, v in kw.items() if v is not None})
        return cls(**base)


def _metric(value, unit: str, definition: str, kind: str = "value") -> dict:
    v = None if value is None or (isinstance(value, float) and not math.isfinite(value)) else float(value)
    return {"value": v, "unit": unit, "definition": definition, "kind": kind}


class Report:
    """One report run: ROM side, FEM tasks, metrics. ``run()`` writes everything to ``out``."""

    def __init__(self, params: DeviceParams, settings: ReportSettings, out: Path,
                 workers: int = 1, executor=None, progress: bool = True):
        self.params, self.settings, self.out = params, settings, Path(out)
        self.workers, self.executor, self.progress = workers, executor, progress
        self.cache = TaskCache(self.out / "cache")
        self.rom = GyroscopeROM(params)
        self.device = params.to_dict()
        self.timings: dict[str, float] = {}
        self.rom_curves: dict = {}  # v_ac -> rom.frc.FrcCurve, filled by frc()

    # --- helpers -------------------------------------------------------------------------
    def _run(self, tasks: list[Task], desc: str) -> list[dict]:
        t0 = time.perf_counter()
        res = run_tasks(tasks, self.cache, workers=self.workers, executor=self.executor,
                        progress=self.progress, desc=desc)
        self.timings[desc] = self.timings.get(desc, 0.0) + time.perf_counter() - t0
        return res

    def _device_at(self, **changes) -> dict:
        return self.params.replace(**changes).to_dict()

    # --- sections ------------------------------------------------------------------------
    def linear(self) -> dict:
        s = self.settings
        rows = []
        tasks = [Task("gyroval.validation.fem_tasks:fem_modes", {"device": self._device_at(omega_rad_s=0.0, v_dc_v=v),
                                                         "n_elements": s.elements}, f"modes V_DC={v}")
                 for v in s.modes_vdcs]
        fem = self._run(tasks, "FEM modes")
        from gyroval.rom.modes import first_frequencies_hz
        exact = first_frequencies_hz(self.params)
        for v, r in zip(s.modes_vdcs, fem):
            rom = linear_frequencies(self.params.replace(omega_rad_s=0.0, v_dc_v=v))
            row = {"omega_rad_s": 0.0, "v_dc_v": v, "rom_sense_hz": rom["sense_hz"], "rom_drive_hz": rom["drive_hz"],
                   "fem_sense_hz": r.get("sense_hz"), "fem_drive_hz": r.get("drive_hz"),
                   "exact_sense_hz": float(exact["sense"][0]) if v == 0 else None,
                   "exact_drive_hz": float(exact["drive"][0]) if v == 0 else None, "method": "eigen"}
            rows.append(row)
        if s.ringdown and self.params.omega_rad_s != 0.0:
            r = self._run([Task("gyroval.validation.fem_tasks:fem_modes", {"device": self.device,
                                                                   "n_elements": s.elements}, "ring-down")],
                          "FEM ring-down")[0]
            rom = linear_frequencies(self.params)
            if r.get("outcome") == "ok":
                lo, hi = r["low_hz"], r["high_hz"]
                sense, drive = (lo, hi) if rom["sense_hz"] <= rom["drive_hz"] else (hi, lo)
                rows.append({"omega_rad_s": self.params.omega_rad_s, "v_dc_v": self.params.v_dc_v,
                             "rom_sense_hz": rom["sense_hz"], "rom_drive_hz": rom["drive_hz"],
                             "fem_sense_hz": sense, "fem_drive_hz": drive, "exact_sense_hz": None,
                             "exact_drive_hz": None, "method": "ring-down",
                             "fem_quality_factors": r["quality_factors"]})
        for row in rows:
            for ax in ("sense", "drive"):
                f, g = row[f"rom_{ax}_hz"], row[f"fem_{ax}_hz"]
                row[f"{ax}_rel_diff"] = (f / g - 1) if g else None
        return {"rows": rows}

    def static(self) -> dict:
        s = self.settings
        tasks = [Task("gyroval.validation.fem_tasks:fem_static", {"device": self._device_at(v_dc_v=v), "n_elements": s.elements},
                      f"static V_DC={v}") for v in s.static_vdcs]
        tasks.append(Task("gyroval.validation.fem_tasks:fem_pullin", {"device": self.device, "n_elements": s.elements},
                          "pull-in"))
        res = self._run(tasks, "FEM statics")
        rows = []
        for v, r in zip(s.static_vdcs, res[:-1]):
            st = static_equilibrium(self.rom, v)
            rom_d = st.sense.deflection_m if st.has_equilibrium else None
            fem_d = r.get("sense_deflection_m")
            rows.append({"v_dc_v": v, "rom_sense_deflection_m": rom_d, "fem_sense_deflection_m": fem_d,
                         "rel_diff": (rom_d / fem_d - 1) if rom_d and fem_d else None})
        pull = res[-1]
        rom_pi = static_equilibrium(self.rom).pullin_voltage_v
        return {"rows": rows, "rom_pullin_v": rom_pi, "fem_pullin_v": pull.get("pullin_voltage_v"),
                "beam_pullin_v": beam_pullin_voltage_v(self.params),
                "pullin_rel_diff": rom_pi / pull["pullin_voltage_v"] - 1 if pull.get("pullin_voltage_v") else None}

    def mesh(self) -> dict:
        s = self.settings
        els = sorted(set(s.convergence_elements) | {s.elements})
        r = self._run([Task("gyroval.validation.fem_tasks:fem_convergence",
                            {"device": self._device_at(omega_rad_s=0.0), "elements": els,
                             "formulations": ["cable"]}, "convergence")], "FEM convergence")[0]
        if r.get("outcome") != "ok":
            return {"rows": [], "residual_rel_error": None, "error": r.get("error")}
        rows = r["rows"]
        at = next(x for x in rows if x["n_elements"] == s.elements)
        residual = max(abs(at["sense_rel_error"]), abs(at["drive_rel_error"]))
        return {"rows": rows, "rates": r["rates"], "residual_rel_error": residual, "elements": s.elements}

    def frc(self, linear: dict) -> dict:
        """ROM FRCs, selected points checked by FEM transients started on the ROM orbit."""
        s = self.settings
        rom = self.rom
        opts = FrcOptions()
        problem = gyroscope_problem(rom)
        rd = [r for r in linear["rows"] if r["method"] == "ring-down"]
        rom_lin = linear_frequencies(self.params)["drive_hz"]
        fem_lin = rd[0]["fem_drive_hz"] if rd else None
        if fem_lin is None:  # no ring-down: FEM's frequency at Omega = 0 about the same V_DC
            z = [r for r in linear["rows"] if r["method"] == "eigen" and r["v_dc_v"] == self.params.v_dc_v]
            fem_lin = z[0]["fem_drive_hz"] * (rom_lin / z[0]["rom_drive_hz"]) if z else rom_lin
        ratio = rom_lin / fem_lin  # ROM frequency at the FEM's detuning = f * ratio
        curves, checks, tasks = [], [], []
        t0 = time.perf_counter()
        for vac in s.vacs:
            curve = frequency_response(rom, vac, opts)
            curves.append(curve)
            self.rom_curves[vac] = curve
            for cp in compare.select_points(curve, s.points):
                lo, hi = self.check_periods(cp)
                tasks.append(Task("gyroval.validation.fem_tasks:fem_transient",
                                  {"device": self._device_at(v_ac_v=vac), "freq_hz": cp.freq_hz, "v_ac_v": vac,
                                   "n_elements": s.elements, "initial": self._beam_initial(cp.x0),
                                   "max_periods": hi, "steps_per_period": s.steps_per_period,
                                   "steady_rtol": s.steady_rtol, "min_periods": lo},
                                  f"v_ac={vac:g} f={cp.freq_hz:.3f} {cp.role}"))
                checks.append((vac, curve, cp))
        self.timings["ROM continuation"] = time.perf_counter() - t0
        # longest runs first, so that the pool's last task is a short one
        order = sorted(range(len(tasks)), key=lambda i: -tasks[i].inputs["max_periods"])
        done = self._run([tasks[i] for i in order], "FEM transients")
        fem = [None] * len(tasks)
        for i, r in zip(order, done):
            fem[i] = r
        rows = []
        for (vac, curve, cp), task, r in zip(checks, tasks, fem):
            row = {"vac_v": vac, "freq_hz": cp.freq_hz, "role": cp.role, "rom_stable": cp.stable,
                   "rom_x0": list(cp.x0),
                   **{f"rom_{k}": v for k, v in cp.rom.items()},
                   "fem_outcome": r.get("outcome"), "fem_periods": r.get("periods"), "fem_wall_s": r.get("wall_s"),
                   **{f"fem_{k}": r.get(k) for k in compare.EXTREMA},
                   "fem_branch": compare.settled_branch(curve, cp.freq_hz, r),
                   "rom_multiplier": cp.multiplier, "fem_max_periods": task.inputs["max_periods"]}
            if not cp.stable:
                row["departure_periods_rom"] = compare.departure_periods(cp.multiplier)
                row["departure"] = compare.unstable_departure(
                    r.get("history_q_pp") or [], cp.rom["q_max"] - cp.rom["q_min"], cp.multiplier,
                    r.get("outcome"), row["fem_branch"], curve, cp.freq_hz)
            if r.get("outcome") == "failed":
                row["fem_error"] = r.get("error") or r.get("message")
            rows.append(score_check(rom, problem, row, ratio))
        return {"curves": [c.to_dict() for c in curves], "checks": rows, "freq_ratio_rom_over_fem": ratio,
                "rom_linear_drive_hz": rom_lin, "fem_linear_drive_hz": fem_lin}

    def sweeps(self, frc: dict) -> dict:
        """Stepwise FEM and ROM sweeps up and down through the ROM's bistable band (validation.sweep);
        every step a cached task; jumps bisected; compared with the ROM's fold frequencies."""
        from . import sweep as sw

        s = self.settings
        folded = [v for v, c in self.rom_curves.items() if len(c.folds()) >= 2]
        vac = s.sweep_vac if s.sweep_vac is not None else (max(folded) if folded else None)
        if vac is None or vac not in folded:
            return {"vac_v": vac, "skipped": "no ROM curve with two folds to sweep through"}
        branch = self.rom_curves[vac]
        folds = sorted(sp["freq_hz"] for sp in branch.folds())[:2]
        lo = s.sweep_step_hz * math.floor((folds[0] - s.sweep_margin_hz) / s.sweep_step_hz)
        hi = s.sweep_step_hz * math.ceil((folds[1] + s.sweep_margin_hz) / s.sweep_step_hz)
        up = sw.SweepPlan(lo, hi, s.sweep_step_hz, s.sweep_refine_hz)
        rom, problem = self.rom, gyroscope_problem(self.rom)
        device = self._device_at(v_ac_v=vac)

        def rom_start(f: float) -> list[float]:
            # outside the band the orbit is unique: Newton from the nearest curve point
            i = min(range(len(branch.points)), key=lambda k: abs(branch.points[k].freq_hz - f))
            x = periodic_orbit(problem, rom.par(f, vac), x_guess=np.array(branch.branch.x0[i]))
            return [float(v) for v in x]

        def fem_task(f: float, state) -> Task:
            inputs = {"device": device, "freq_hz": f, "v_ac_v": vac, "n_elements": s.sweep_elements,
                      "max_periods": s.sweep_max_periods, "steps_per_period": s.sweep_steps_per_period,
                      "steady_rtol": s.sweep_rtol, "return_state": True}
            if isinstance(state, dict) and "rom" in state:
                inputs["initial"] = self._beam_initial(state["rom"])
            else:
                inputs.update(initial=None, initial_state=state)
            return Task("gyroval.validation.fem_tasks:fem_transient", inputs, f"FEM sweep f={f:.3f}")

        def rom_task(f: float, state) -> Task:
            return Task("gyroval.validation.rom_tasks:rom_transient",
                        {"device": device, "freq_hz": f, "v_ac_v": vac, "initial_state": state,
                         "max_periods": s.sweep_max_periods, "steady_rtol": s.sweep_rtol}, f"ROM sweep f={f:.3f}")

        x_lo, x_hi = rom_start(lo), rom_start(hi)
        chains = {"fem_up": sw.sweep_chain(up, fem_task, {"rom": x_lo}),
                  "fem_down": sw.sweep_chain(up.reversed(), fem_task, {"rom": x_hi}),
                  "rom_up": sw.sweep_chain(up, rom_task, x_lo),
                  "rom_down": sw.sweep_chain(up.reversed(), rom_task, x_hi)}
        t0 = time.perf_counter()
        res = sw.run_chains(chains, self.cache, workers=self.workers, executor=self.executor,
                            progress=self.progress, desc="sweeps")
        self.timings["sweeps"] = time.perf_counter() - t0
        out = {"vac_v": vac, "rom_folds_hz": folds, "plan": asdict(up), "elements": s.sweep_elements,
               "steps_per_period": s.sweep_steps_per_period, "freq_ratio_rom_over_fem": frc["freq_ratio_rom_over_fem"]}
        for model in ("fem", "rom"):
            u, d = res[f"{model}_up"], res[f"{model}_down"]
            out[model] = {"up": u.to_dict(), "down": d.to_dict(), **sw.hysteresis(u, d)}
        return out

    def _beam_initial(self, x) -> list[float]:
        """A ROM state (p, q, dp/dt_hat, dq/dt_hat) as fem_transient's ``initial`` (rates in 1/s)."""
        k = self.rom.kappa_s
        return [float(x[0]), float(x[1]), float(x[2]) / k, float(x[3]) / k]

    def check_periods(self, cp) -> tuple[int, int]:
        """(min, max) periods of the FEM run at check point ``cp``. Stable: (20, max_periods).
        Unstable: at least unstable_min_periods; as long as the ROM's multiplier needs to leave
        (compare.departure_periods) and settle (+500), if that fits in unstable_max_periods."""
        s = self.settings
        if cp.stable:
            return 20, s.max_periods
        lo = min(s.unstable_min_periods, s.max_periods)
        need = compare.departure_periods(cp.multiplier) + 500
        return lo, (int(math.ceil(need)) if need <= s.unstable_max_periods else s.max_periods)

    # --- assembly ------------------------------------------------------------------------
    def run(self) -> dict:
        t_all = time.perf_counter()
        self.out.mkdir(parents=True, exist_ok=True)
        lin = self.linear()
        stat = self.static()
        mesh = self.mesh()
        frc = self.frc(lin)
        sweeps = self.sweeps(frc) if self.settings.sweep else None
        self.timings["total"] = time.perf_counter() - t_all
        metrics = build_metrics(self.params, self.settings, lin, stat, mesh, frc, self.timings, sweeps)
        write_outputs(self.out, metrics, lin, stat, mesh, frc, sweeps)
        return metrics


def score_check(rom: GyroscopeROM, problem, row: dict, ratio: float) -> dict:
    """Fill a check row's errors: at equal excitation frequency (ROM extrema of the row) and at
    equal detuning (the ROM orbit at f * ratio, solved by Newton from the row's ROM orbit)."""
    fem = {k: row[f"fem_{k}"] for k in compare.EXTREMA} | {"outcome": row["fem_outcome"]}
    rom_ext = {k: row[f"rom_{k}"] for k in compare.EXTREMA}
    steady = row["fem_outcome"] == "steady"
    # a run that hit max_periods is still scored (its table row says so), but only steady runs
    # enter the summary metrics: near a fold the slowest multiplier -> 1 and convergence crawls
    scored = (steady or (row["fem_outcome"] == "not-converged" and fem.get("q_max") is not None)) and all(
        np.isfinite(v) for v in rom_ext.values())
    row["abs_freq"] = compare.extrema_errors(fem, rom_ext) if scored else None
    row["detuning"] = None
    if scored and row["rom_stable"]:
        par = rom.par(row["freq_hz"] * ratio, row["vac_v"])
        try:
            x = periodic_orbit(problem, par, x_guess=np.array(row["rom_x0"]))
            row["rom_detuned"] = orbit_extrema(rom, x, par)
            row["detuning"] = compare.extrema_errors(fem, row["rom_detuned"])
        except (RuntimeError, FloatingPointError) as exc:
            row["detuning"] = {"error": str(exc)}
    return row


def sweep_metrics(sweeps: dict) -> dict[str, dict]:
    """The sweep section's metrics (docs/validation.md, "Sweeps")."""
    m: dict[str, dict] = {}
    if not sweeps or sweeps.get("skipped"):
        return m
    tag = f"vac{sweeps['vac_v']:g}"
    f_lo, f_hi = sweeps["rom_folds_hz"]
    ratio = sweeps["freq_ratio_rom_over_fem"]
    m[f"sweep.rom_fold_width_hz.{tag}"] = _metric(f_hi - f_lo, "Hz", "ROM hysteresis width: upper - lower fold frequency")
    for model, name in (("fem", "FEM"), ("rom", "ROM")):
        r = sweeps[model]
        for d, fold, word in (("up", f_hi, "upper"), ("down", f_lo, "lower")):
            j = r[f"{d}_jump_hz"]
            m[f"sweep.{model}_{d}_jump_hz.{tag}"] = _metric(j, "Hz", f"{name} {d}-sweep jump frequency (bisected)")
            diff = None if j is None else (j * ratio if model == "fem" else j) - fold
            m[f"sweep.{model}_{d}_jump_minus_rom_fold_hz.{tag}"] = _metric(
                diff, "Hz", f"{name} {d}-sweep jump minus the ROM's {word} fold"
                + (" (FEM at equal detuning: jump x f_lin,ROM / f_lin,FEM)" if model == "fem" else
                   " (the sweep protocol's own delay and resolution)"), "error" if model == "fem" else "value")
        m[f"sweep.{model}_width_hz.{tag}"] = _metric(r["width_hz"], "Hz", f"{name} hysteresis width: up jump - down jump")
        m[f"sweep.{model}_periods.{tag}"] = _metric(r["up"]["periods"] + r["down"]["periods"], "count",
                                                    f"{name} forcing periods integrated by both sweeps", "cost")
        m[f"sweep.{model}_steps.{tag}"] = _metric(len(r["up"]["steps"]) + len(r["down"]["steps"]), "count",
                                                  f"{name} sweep steps (grid + bisection), both directions", "cost")
    return m


def build_metrics(params, settings, lin, stat, mesh, frc, timings, sweeps: dict | None = None) -> dict:
    """metrics.json: every number with unit and definition (docs/validation.md)."""
    m: dict[str, dict] = {}
    for r in lin["rows"]:
        tag = f"omega{r['omega_rad_s']:g}_vdc{r['v_dc_v']:g}"
        for ax in ("sense", "drive"):
            m[f"linear.{ax}_rel_diff.{tag}"] = _metric(
                r[f"{ax}_rel_diff"], "1", f"ROM/FEM - 1 of the first {ax} frequency at Omega = {r['omega_rad_s']:g} rad/s, "
                f"V_DC = {r['v_dc_v']:g} V ({r['method']})", "error")
        if r.get("exact_sense_hz"):
            for ax in ("sense", "drive"):
                m[f"linear.fem_vs_exact_{ax}.{tag}"] = _metric(
                    r[f"fem_{ax}_hz"] / r[f"exact_{ax}_hz"] - 1, "1",
                    f"FEM/exact - 1 of the first {ax} frequency (mesh error)", "error")
    for r in stat["rows"]:
        m[f"static.sense_deflection_rel_diff.vdc{r['v_dc_v']:g}"] = _metric(
            r["rel_diff"], "1", f"ROM/FEM - 1 of the static CoM deflection (sense) at V_DC = {r['v_dc_v']:g} V", "error")
    m["static.pullin_rel_diff"] = _metric(stat["pullin_rel_diff"], "1", "ROM/FEM - 1 of the static pull-in voltage",
                                          "error")
    m["static.rom_pullin_v"] = _metric(stat["rom_pullin_v"], "V", "ROM static pull-in voltage (closed form)")
    m["static.fem_pullin_v"] = _metric(stat["fem_pullin_v"], "V", "FEM static pull-in voltage (bisection)")
    m["mesh.residual_rel_error"] = _metric(mesh["residual_rel_error"], "1",
                                           "FEM first-frequency error vs exact at the validation mesh", "error")

    for c in frc["curves"]:
        for i, sp in enumerate(sorted((sp for sp in c["special_points"] if sp["type"] == "fold"),
                                      key=lambda s: s["freq_hz"])):
            m[f"frc.rom_fold{i + 1}_hz.vac{c['vac_v']:g}"] = _metric(sp["freq_hz"], "Hz", "ROM fold frequency")
    for vac in settings.vacs:
        rows = [r for r in frc["checks"] if r["vac_v"] == vac]
        for mode in ("abs_freq", "detuning"):
            # every stable point where FEM settled counts; one without its error makes the max missing
            errs = [(r.get(mode) or {}).get("max_rel") for r in rows if r["rom_stable"] and r["fem_outcome"] == "steady"]
            m[f"frc.max_rel_err.{mode}.vac{vac:g}"] = _metric(
                compare.max_abs(errs), "1",
                f"largest |FEM - ROM| / orbit scale over the stable checked points where FEM reached "
                f"steady state, v_ac = {vac:g} V "
                f"({'equal excitation frequency' if mode == 'abs_freq' else 'equal detuning'})", "error")
        stable_rows = [r for r in rows if r["rom_stable"]]
        m[f"frc.stable_points_steady.vac{vac:g}"] = _metric(
            sum(r["fem_outcome"] == "steady" for r in stable_rows), "count", "stable ROM points where FEM settled", "count")
        m[f"frc.points_checked.vac{vac:g}"] = _metric(len(rows), "count", "ROM points checked by FEM transients", "count")
        m[f"frc.rom_orbits_found.vac{vac:g}"] = _metric(
            sum(all(math.isfinite(r[f"rom_{k}"]) for k in compare.EXTREMA) for r in rows), "count",
            "checked points at which the ROM has its orbit (a regressed ROM may lose some)", "count")
        unst = [r for r in rows if not r["rom_stable"] and r.get("departure")]
        m[f"frc.unstable_starts_left.vac{vac:g}"] = _metric(
            sum(r["departure"]["verdict"].startswith("left to") for r in unst), "count",
            "FEM runs started on unstable ROM orbits that left them and settled on a stable branch", "count")
        for r in unst:
            if r["role"] == "unstable" and r["departure"]["growth_per_period"]:
                m[f"frc.unstable_growth_rel_diff.vac{vac:g}"] = _metric(
                    (r["departure"]["growth_per_period"] - 1) / (r["rom_multiplier"] - 1) - 1, "1",
                    "FEM growth rate per period of the departure from the mid-branch unstable ROM orbit "
                    "relative to the ROM's (mu - 1), minus 1 (not recomputed by gyroval regress)")
        both = {r["fem_branch"] for r in rows if r["role"].startswith("bistable")}
        m[f"frc.bistable_branches_reached.vac{vac:g}"] = _metric(
            len(both & {"lower", "upper"}), "count", "stable branches of the bistable band on which FEM settled",
            "count")
    m.update(sweep_metrics(sweeps))
    for k, v in timings.items():
        m[f"cost.{k.lower().replace(' ', '_')}_s"] = _metric(v, "s", f"wall time: {k}", "cost")
    reference = {"linear": lin, "static": stat, "mesh": {k: v for k, v in mesh.items() if k != "rows"},
                 "frc_checks": frc["checks"], "fem_linear_drive_hz": frc["fem_linear_drive_hz"]}
    if sweeps:
        reference["sweeps"] = sweeps
    return {"metrics_version": METRICS_VERSION, "code_version": code_version(), "device": params.to_dict(),
            "settings": asdict(settings), "metrics": m, "reference": reference}


# --- outputs ---------------------------------------------------------------------------------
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
                  sweeps: dict | None = None) -> None:
    from . import plots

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
    md = render_markdown(metrics, lin, stat, mesh, frc, list(figs), sweeps)
    atomic_write_text(out / "report.md", md)
    atomic_write_text(out / "report.html", render_html(md, {k: out / k for k in figs}))


def _fmt(v, spec=".3e"):
    return "—" if v is None else format(v, spec)


def render_markdown(metrics: dict, lin: dict, stat: dict, mesh: dict, frc: dict, figures: list[str],
                    sweeps: dict | None = None) -> str:
    m = metrics["metrics"]
    s = metrics["settings"]
    L = ["# gyroval report", "",
         f"Device: seed Table 1 geometry, V_DC = {metrics['device']['v_dc_v']:g} V, "
         f"Omega = {metrics['device']['omega_rad_s']:g} rad/s, Q = {metrics['device']['quality_factor']:g}. "
         f"FEM: exudyn, {s['elements']} ANCF cable elements, {s['steps_per_period']} steps per period "
         f"(integrator period error corrected in the excitation). Code {metrics['code_version']}."
         + (" **Quick run** (coarse settings)." if s["quick"] else ""), "",
         "Errors are ROM relative to FEM; metric definitions in docs/validation.md.", "",
         "## 1. Linear frequencies", "",
         "| Omega (rad/s) | V_DC (V) | method | ROM sense (Hz) | FEM sense (Hz) | ROM/FEM-1 | ROM drive (Hz) | FEM drive (Hz) | ROM/FEM-1 |",
         "|---:|---:|---|---:|---:|---:|---:|---:|---:|"]
    for r in lin["rows"]:
        L.append(f"| {r['omega_rad_s']:g} | {r['v_dc_v']:g} | {r['method']} | {r['rom_sense_hz']:.4f} | "
                 f"{_fmt(r['fem_sense_hz'], '.4f')} | {_fmt(r['sense_rel_diff'], '+.2e')} | {r['rom_drive_hz']:.4f} | "
                 f"{_fmt(r['fem_drive_hz'], '.4f')} | {_fmt(r['drive_rel_diff'], '+.2e')} |")
    L += ["", f"FEM mesh error in the first frequency at {s['elements']} elements (vs exact): "
              f"{_fmt(mesh.get('residual_rel_error'), '.2e')} — every ROM-vs-FEM difference below this is mesh noise.", "",
          "## 2. Statics", "",
          "| V_DC (V) | ROM CoM deflection (m) | FEM CoM deflection (m) | ROM/FEM-1 |", "|---:|---:|---:|---:|"]
    for r in stat["rows"]:
        L.append(f"| {r['v_dc_v']:g} | {_fmt(r['rom_sense_deflection_m'])} | {_fmt(r['fem_sense_deflection_m'])} | "
                 f"{_fmt(r['rel_diff'], '+.2e')} |")
    L += ["", f"Static pull-in: ROM {stat['rom_pullin_v']:.5f} V, FEM {_fmt(stat['fem_pullin_v'], '.5f')} V, "
              f"exact beam {stat['beam_pullin_v']:.5f} V (ROM/FEM-1 = {_fmt(stat['pullin_rel_diff'], '+.2e')}).", "",
          "## 3. Frequency response, point by point", "",
          f"ROM linear drive frequency {frc['rom_linear_drive_hz']:.4f} Hz, FEM {frc['fem_linear_drive_hz']:.4f} Hz; "
          f"equal-detuning comparisons evaluate the ROM at f x {frc['freq_ratio_rom_over_fem']:.9f}.", ""]
    L += _residuals_note(metrics, lin, mesh)
    for c in frc["curves"]:
        folds = sorted(sp["freq_hz"] for sp in c["special_points"] if sp["type"] == "fold")
        L.append(f"* v_ac = {c['vac_v']:g} V: {len(c['points'])} ROM points, {len(folds)} folds"
                 + (f" at {', '.join(f'{f:.3f}' for f in folds)} Hz" if folds else ""))
    L += ["", "| v_ac (V) | f (Hz) | role | ROM stable | FEM outcome | periods | FEM branch | max rel err (same f) | max rel err (same detuning) |",
          "|---:|---:|---|---|---|---:|---|---:|---:|"]
    for r in frc["checks"]:
        a = r["abs_freq"]["max_rel"] if r.get("abs_freq") else None
        d = r["detuning"].get("max_rel") if isinstance(r.get("detuning"), dict) else None
        L.append(f"| {r['vac_v']:g} | {r['freq_hz']:.3f} | {r['role']} | {'yes' if r['rom_stable'] else 'no'} | "
                 f"{r['fem_outcome']} | {r['fem_periods']} | {r['fem_branch']} | {_fmt(a, '.2e')} | {_fmt(d, '.2e')} |")
    unst = [r for r in frc["checks"] if r.get("departure")]
    if unst:
        L += ["", "FEM started on unstable ROM orbits (verdict, docs/validation.md): growth of the "
                  "departure per period vs the ROM's unstable multiplier.", "",
              "| v_ac (V) | f (Hz) | ROM multiplier | FEM growth | periods run / ROM departure estimate | "
              "final deviation | verdict |", "|---:|---:|---:|---:|---:|---:|---|"]
        for r in unst:
            dep = r["departure"]
            L.append(f"| {r['vac_v']:g} | {r['freq_hz']:.3f} | {r['rom_multiplier']:.5f} | "
                     f"{_fmt(dep['growth_per_period'], '.5f')} | {r['fem_periods']} / "
                     f"{_fmt(r['departure_periods_rom'], '.0f')} | {_fmt(dep['final_deviation'], '.2e')} | "
                     f"{dep['verdict']} |")
    L += render_sweeps(sweeps, s, mesh)
    L += ["", "## 4. Summary metrics", "", "| metric | value | unit |", "|---|---:|---|"]
    for k, v in m.items():
        if v["kind"] in ("error", "value", "count"):
            L.append(f"| {k} | {_fmt(v['value'], '.4g')} | {v['unit']} |")
    L += ["", "## 5. Cost", "", "| stage | wall time (s) |", "|---|---:|"]
    for k, v in m.items():
        if v["kind"] == "cost":
            L.append(f"| {k[5:-2]} | {_fmt(v['value'], '.1f')} |")
    L += ["", "## Figures", ""] + [f"![{f}]({f})" for f in figures]
    return "\n".join(L) + "\n"


def _residuals_note(metrics: dict, lin: dict, mesh: dict) -> list[str]:
    """The FEM's own errors, to read next to the ROM-vs-FEM differences (docs/validation.md)."""
    q = metrics["device"]["quality_factor"]
    out = []
    res = mesh.get("residual_rel_error")
    if res is not None:
        out.append(f"FEM residuals: mesh error {res:.1e} in the first frequency; a frequency error e moves an "
                   f"orbit by at most ~2 Q e = {2 * q * res:.1e} of its amplitude (at resonance).")
    out.append("Per-period extrema are refined between time steps by the parabola vertex (error < (2 pi/N)^4/24 "
               "at N steps per period); the integrator's period error is corrected in the excitation.")
    return out + [""]


def render_sweeps(sweeps: dict | None, settings: dict, mesh: dict | None = None) -> list[str]:
    """Markdown of the sweep section (a line saying how to run it without --sweep)."""
    if not sweeps:
        return ["", "### Frequency sweeps", "", "Not run (`gyroval report --sweep` runs them)."]
    if sweeps.get("skipped"):
        return ["", "### Frequency sweeps", "", f"Skipped: {sweeps['skipped']}."]
    p = sweeps["plan"]
    f_lo, f_hi = sweeps["rom_folds_hz"]
    row = next((r for r in (mesh or {}).get("rows", []) if r["n_elements"] == sweeps["elements"]), None)
    mesh_note = "" if row is None else (
        f" (mesh error {max(abs(row['sense_rel_error']), abs(row['drive_rel_error'])):.1e}, "
        f"{max(abs(row['sense_rel_error']), abs(row['drive_rel_error'])) * f_hi:.2f} Hz)")
    L = ["", f"### Frequency sweeps, v_ac = {sweeps['vac_v']:g} V", "",
         f"Stepwise sweeps from {p['f_start_hz']:.1f} to {p['f_stop_hz']:.1f} Hz and back in {p['step_hz']:g} Hz "
         f"steps, each step continuing from the previous step's final state; a jump (q peak-to-peak change "
         f"> {p['jump_rel']:.0%}) is bisected to {p['refine_hz']:g} Hz. FEM: {sweeps['elements']} elements{mesh_note}, "
         f"{sweeps['steps_per_period']} steps per period; ROM: the same protocol on the ROM (its jumps minus its "
         f"folds are the protocol's own delay). ROM folds: {f_lo:.3f} and {f_hi:.3f} Hz "
         f"(width {f_hi - f_lo:.3f} Hz).", "",
         "| model | up jump (Hz) | down jump (Hz) | width (Hz) | ± (Hz) | steps | periods | wall (s) |",
         "|---|---:|---:|---:|---:|---:|---:|---:|"]
    for model in ("fem", "rom"):
        r = sweeps[model]
        L.append(f"| {model.upper()} | {_fmt(r['up_jump_hz'], '.3f')} | {_fmt(r['down_jump_hz'], '.3f')} | "
                 f"{_fmt(r['width_hz'], '.3f')} | {_fmt(r['width_uncertainty_hz'], '.3f')} | "
                 f"{len(r['up']['steps']) + len(r['down']['steps'])} | {r['up']['periods'] + r['down']['periods']} | "
                 f"{r['up']['wall_s'] + r['down']['wall_s']:.1f} |")
    ratio = sweeps["freq_ratio_rom_over_fem"]
    fu, fd = sweeps["fem"]["up_jump_hz"], sweeps["fem"]["down_jump_hz"]
    if fu is not None and fd is not None:
        L += ["", f"FEM jumps at equal detuning (x {ratio:.9f}): up {fu * ratio:.3f} Hz "
                  f"({fu * ratio - f_hi:+.3f} from the ROM's upper fold), down {fd * ratio:.3f} Hz "
                  f"({fd * ratio - f_lo:+.3f} from the lower fold). Wall times are summed task times "
                  f"(the sweeps run in parallel)."]
    return L


def render_html(md: str, figures: dict[str, Path]) -> str:
    """Self-contained HTML: the Markdown's tables and text, figures embedded as base64."""
    import html

    body, table = [], []

    def flush():
        if table:
            rows = [r.strip("|").split("|") for r in table if not set(r.replace("|", "").strip()) <= set("-: ")]
            out = ["<table>"]
            for i, cells in enumerate(rows):
                tag = "th" if i == 0 else "td"
                out.append("<tr>" + "".join(f"<{tag}>{html.escape(c.strip())}</{tag}>" for c in cells) + "</tr>")
            out.append("</table>")
            body.append("\n".join(out))
            table.clear()

    for line in md.splitlines():
        if line.startswith("|"):
            table.append(line)
            continue
        flush()
        if line.startswith("!["):
            name = line[line.index("(") + 1:-1]
            data = base64.b64encode(Path(figures[name]).read_bytes()).decode()
            body.append(f'<p><img alt="{html.escape(name)}" src="data:image/png;base64,{data}" style="max-width:100%"></p>')
        elif line.startswith("#"):
            level = len(line) - len(line.lstrip("#"))
            body.append(f"<h{level}>{html.escape(line.lstrip('#').strip())}</h{level}>")
        elif line.startswith("* "):
            body.append(f"<li>{html.escape(line[2:])}</li>")
        elif line.strip():
            body.append(f"<p>{html.escape(line)}</p>")
    flush()
    style = ("body{font-family:sans-serif;max-width:1100px;margin:2em auto;}table{border-collapse:collapse;"
             "font-size:0.85em}td,th{border:1px solid #bbb;padding:2px 6px;text-align:right}")
    return f"<!doctype html><html><head><meta charset='utf-8'><title>gyroval report</title><style>{style}</style></head>" \
           f"<body>{''.join(body)}</body></html>\n"
