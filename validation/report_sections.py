"""The report's sections (validation.report): linear frequencies, statics, mesh, point-by-point
FRC checks and the frequency sweeps.

Each section computes the ROM side in process, schedules every FEM run as a cached task
(validation.tasks) and returns a plain dict that validation.report_metrics turns into
metrics and validation.report_render into tables and figures. Both models are reached
through the model protocol (validation.models.model_for: the ROM's statics and linear
frequencies here, the FEM's in validation.fem_tasks); the ROM's FRC, the orbits re-solved
from its points and their multipliers are its continuation (gyroval.rom.frc). The physics decisions (which
points are checked, for how long, how a FEM run is scored against the ROM) live here;
definitions in docs/validation.md.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from gyroval.rom.continuation import periodic_orbit
from gyroval.rom.frc import FrcOptions, frequency_response, gyroscope_problem
from gyroval.rom.model import GyroscopeROM
from gyroval.rom.params import DeviceParams
from gyroval.rom.simulate import orbit_extrema
from gyroval.rom.statics import beam_pullin_voltage_v

from . import compare
from .models import model_for
from .tasks import Task, TaskCache, run_tasks

if TYPE_CHECKING:
    from .report import ReportSettings


def _default_source(params: DeviceParams) -> str:
    from gyroval.rom.params import default_params

    return "built-in Table 1" if params == default_params() else "device parameters given in code"



class ReportSections:
    """The report's sections: ROM results computed here, every FEM run a cached task
    (validation.tasks); each section returns a plain dict for metrics and rendering."""

    def __init__(self, params: DeviceParams, settings: "ReportSettings", out: Path,
                 workers: int = 1, executor=None, progress: bool = True, device_source: str | None = None,
                 modes: tuple[int, ...] = (1,), envelope_doc: dict | None = None):
        """``device_source`` names where the device came from in the report ("built-in Table 1",
        or a TOML file's path and content hash); default: Table 1 if ``params`` is it, else
        "given in code". ``modes``: ROM modes per plane; the report's ROM has modes[0], the
        others are re-scored against the same FEM results (validation.mode_frc)."""
        self.params, self.settings, self.out = params, settings, Path(out)
        self.device_source = device_source or _default_source(params)
        self.workers, self.executor, self.progress = workers, executor, progress
        self.envelope_doc = envelope_doc  # a `gyroval envelope` run's envelope.json (report --envelope)
        self.cache = TaskCache(self.out / "cache")
        self.modes = tuple(int(n) for n in modes)
        self.rom = GyroscopeROM(params, n_modes=self.modes[0])    # the continuation's equations
        self.rom_model = model_for("rom", params.device, n_modes=self.modes[0])
        self.op = params.operating
        self.device = params.to_dict()
        self.timings: dict[str, float] = {}
        self.rom_curves: dict = {}  # v_ac -> rom.frc.FrcCurve, filled by frc()
        self.mesh_residual_rel: float | None = None  # the mesh's first-frequency error, filled by mesh()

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
    def envelope(self, doc: dict | None) -> tuple[list[str], list[str]] | None:
        """The envelope section (validation.envelope_report) from a `gyroval envelope` run's
        envelope.json (``doc``, None: no section): Markdown lines and the figures copied to out."""
        from .envelope_report import section

        return section(doc, self.out) if doc else None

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
            rom = self.rom_model.frequencies(self.op.replace(omega_rad_s=0.0, v_dc_v=v))
            row = {"omega_rad_s": 0.0, "v_dc_v": v, "rom_sense_hz": rom.sense_hz, "rom_drive_hz": rom.drive_hz,
                   "fem_sense_hz": r.get("sense_hz"), "fem_drive_hz": r.get("drive_hz"),
                   "exact_sense_hz": float(exact["sense"][0]) if v == 0 else None,
                   "exact_drive_hz": float(exact["drive"][0]) if v == 0 else None, "method": "eigen"}
            rows.append(row)
        if s.ringdown and self.params.omega_rad_s != 0.0:
            r = self._run([Task("gyroval.validation.fem_tasks:fem_modes", {"device": self.device,
                                                                   "n_elements": s.elements}, "ring-down")],
                          "FEM ring-down")[0]
            rom = self.rom_model.frequencies(self.op)
            if r.get("outcome") == "ok":   # sense and drive paired as the ROM's (the FEM model's frequencies)
                rows.append({"omega_rad_s": self.params.omega_rad_s, "v_dc_v": self.params.v_dc_v,
                             "rom_sense_hz": rom.sense_hz, "rom_drive_hz": rom.drive_hz,
                             "fem_sense_hz": r["sense_hz"], "fem_drive_hz": r["drive_hz"], "exact_sense_hz": None,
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
            st = self.rom_model.statics(self.op.replace(v_dc_v=v))
            rom_d = st.sense_deflection_m if st.has_equilibrium else None
            fem_d = r.get("sense_deflection_m")
            rows.append({"v_dc_v": v, "rom_sense_deflection_m": rom_d, "fem_sense_deflection_m": fem_d,
                         "rel_diff": (rom_d / fem_d - 1) if rom_d and fem_d else None})
        pull = res[-1]
        rom_pi = self.rom_model.statics(self.op).pullin_voltage_v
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
        self.mesh_residual_rel = residual   # beside the FEM folds (frc)
        return {"rows": rows, "rates": r["rates"], "residual_rel_error": residual, "elements": s.elements}

    def frc(self, linear: dict) -> dict:
        """ROM FRCs; at selected points the FEM periodic orbit (Newton-Krylov on the FEM period map,
        started from the ROM orbit mapped onto the beam) with its Floquet multipliers; plain FEM
        transients at a few of them (the independent check); FEM folds from orbits next to the
        ROM folds (docs/validation.md, section 3)."""
        s = self.settings
        rom = self.rom
        problem = gyroscope_problem(rom)
        rd = [r for r in linear["rows"] if r["method"] == "ring-down"]
        rom_lin = self.rom_model.frequencies(self.op).drive_hz
        fem_lin = rd[0]["fem_drive_hz"] if rd else None
        if fem_lin is None:  # no ring-down: FEM's frequency at Omega = 0 about the same V_DC
            z = [r for r in linear["rows"] if r["method"] == "eigen" and r["v_dc_v"] == self.params.v_dc_v]
            fem_lin = z[0]["fem_drive_hz"] * (rom_lin / z[0]["rom_drive_hz"]) if z else rom_lin
        ratio = rom_lin / fem_lin  # ROM frequency at the FEM's detuning = f * ratio
        curves, checks, orbit_tasks, transients = [], [], [], {}
        t0 = time.perf_counter()
        for vac in s.vacs:
            curve = frequency_response(rom, vac, FrcOptions())
            curves.append(curve)
            self.rom_curves[vac] = curve
            for cp in compare.select_points(curve, s.points):
                label = f"v_ac={vac:g} f={cp.freq_hz:.3f} {cp.role}"
                orbit_tasks.append(self._orbit_task(vac, cp.freq_hz, cp.x0, f"orbit {label}"))
                if cp.role in TRANSIENT_ROLES:
                    transients[len(checks)] = self._transient_task(vac, cp, f"transient {label}")
                checks.append((vac, curve, cp))
        fold_plan = self._fold_plan(problem, ratio)
        self.timings["ROM continuation"] = time.perf_counter() - t0
        fold_tasks = [self._orbit_task(pl["vac_v"], f / ratio, x, f"fold orbit f={f / ratio:.3f}")
                      for pl in fold_plan for f, x in pl["probes"]]
        np_tasks, np_meta = self._fold_continuation_tasks(ratio)
        # longest runs (fold continuations, then the transients) first: the pool's last task is a short one
        order = sorted(transients, key=lambda i: -transients[i].inputs["max_periods"])
        done = self._run(np_tasks + [transients[i] for i in order] + orbit_tasks + fold_tasks,
                         "FEM orbits and transients")
        np_res, done = done[:len(np_tasks)], done[len(np_tasks):]
        tr = dict(zip(order, done[:len(order)]))
        orbits = done[len(order):len(order) + len(orbit_tasks)]
        fold_orbits = done[len(order) + len(orbit_tasks):]
        folds = self._fem_folds(fold_plan, fold_orbits, ratio)
        self._attach_fold_continuations(folds, np_meta, np_res, ratio, fem_lin)
        rows = []
        for i, ((vac, curve, cp), o) in enumerate(zip(checks, orbits)):
            row = self._check_row(vac, curve, cp, o)
            beyond = compare.beyond_fem_fold(row["freq_hz"], vac, folds)
            if row["fem_outcome"] == "not-converged" and beyond is not None:
                row["fem_outcome"] = "beyond-fem-fold"
                row["fem_beyond_fold_hz"] = beyond
            if i in tr:
                self._transient_check(row, curve, cp, tr[i], transients[i])
            rows.append(score_check(rom, problem, row, ratio))
        self._beyond_fold_at_detuning([r for r in rows if r["fem_outcome"] == "beyond-fem-fold"], ratio)
        return {"curves": [c.to_dict() for c in curves], "checks": rows, "freq_ratio_rom_over_fem": ratio,
                "rom_linear_drive_hz": rom_lin, "fem_linear_drive_hz": fem_lin,
                "folds": folds, "modes": list(self.modes)}

    def _orbit_task(self, vac: float, freq_hz: float, x0, label: str) -> Task:
        s = self.settings
        return Task("gyroval.validation.fem_tasks:fem_orbit",
                    {"device": self._device_at(v_ac_v=vac), "freq_hz": float(freq_hz), "v_ac_v": vac,
                     "n_elements": s.elements, "initial": self._beam_initial(x0),
                     "steps_per_period": s.steps_per_period, "tol": s.orbit_tol,
                     "max_periods": s.orbit_max_periods}, label)

    def _beyond_fold_at_detuning(self, rows: list[dict], ratio: float) -> None:
        """A check point past a FEM fold has no FEM orbit on its branch at the same frequency (a
        result, docs/validation.md): its FEM orbit is solved at equal detuning instead (FEM
        frequency f / ratio, from the same ROM orbit) and compared with the ROM orbit at f there
        (``detuning``; ``fem_detuned``: that orbit's outcome, extrema, residual, multiplier)."""
        if not rows:
            return
        tasks = [self._orbit_task(r["vac_v"], r["freq_hz"] / ratio, r["rom_x0"],
                                  f"orbit at equal detuning v_ac={r['vac_v']:g} f={r['freq_hz'] / ratio:.3f}")
                 for r in rows]
        for row, o in zip(rows, self._run(tasks, "FEM orbits and transients")):
            row["fem_detuned"] = {"freq_hz": row["freq_hz"] / ratio, "outcome": o.get("outcome"),
                                  "residual": o.get("residual"), "mu_max": o.get("mu_max"),
                                  "periods": o.get("periods"), **{k: o.get(k) for k in compare.EXTREMA}}
            rom_ext = {k: row[f"rom_{k}"] for k in compare.EXTREMA}
            if o.get("outcome") == "converged" and all(np.isfinite(v) for v in rom_ext.values()):
                row["detuning"] = compare.extrema_errors(o, rom_ext)

    def _transient_task(self, vac: float, cp, label: str) -> Task:
        s = self.settings
        lo, hi = self.check_periods(cp)
        return Task("gyroval.validation.fem_tasks:fem_transient",
                    {"device": self._device_at(v_ac_v=vac), "freq_hz": cp.freq_hz, "v_ac_v": vac,
                     "n_elements": s.elements, "initial": self._beam_initial(cp.x0), "max_periods": hi,
                     "steps_per_period": s.steps_per_period, "steady_rtol": s.steady_rtol, "min_periods": lo},
                    label)

    def _check_row(self, vac: float, curve, cp, o: dict) -> dict:
        """A check row from the ROM point ``cp`` and the FEM orbit result ``o`` (fem_tasks.fem_orbit)."""
        mu_fem = o.get("mu_max")
        fem_stable = (mu_fem < 1.0) if o.get("outcome") == "converged" and mu_fem is not None else None
        row = {"vac_v": vac, "freq_hz": cp.freq_hz, "role": cp.role, "rom_stable": cp.stable,
               "rom_x0": list(cp.x0), **{f"rom_{k}": v for k, v in cp.rom.items()},
               "rom_multiplier": cp.multiplier,
               "rom_multipliers": [list(m) for m in curve.points[cp.index].multipliers],
               "fem_outcome": o.get("outcome"), "fem_periods": o.get("periods"), "fem_wall_s": o.get("wall_s"),
               **{f"fem_{k}": o.get(k) for k in compare.EXTREMA},
               "fem_residual": o.get("residual"), "fem_multiplier": mu_fem,
               "fem_multipliers": o.get("multipliers") or [], "fem_stable": fem_stable,
               "stability_agrees": fem_stable is not None and fem_stable == cp.stable,
               "fem_branch": ("unstable" if fem_stable is False
                              else compare.settled_branch(curve, cp.freq_hz, o))}
        if o.get("outcome") == "failed":
            row["fem_error"] = o.get("error") or o.get("message")
        return row

    def _transient_check(self, row: dict, curve, cp, r: dict, task: Task) -> None:
        """The plain transient at a check point against the orbit: a stable one must settle on it;
        from an unstable one it leaves at the rate of the FEM multiplier (docs/validation.md)."""
        t = {"outcome": r.get("outcome"), "periods": r.get("periods"), "wall_s": r.get("wall_s"),
             "max_periods": task.inputs["max_periods"], **{k: r.get(k) for k in compare.EXTREMA}}
        orbit = {k: row[f"fem_{k}"] for k in compare.EXTREMA}
        t["branch"] = compare.settled_branch(curve, cp.freq_hz, r)
        if cp.stable and row["fem_outcome"] == "converged" and all(v is not None for v in orbit.values()):
            t["vs_orbit"] = compare.extrema_errors(r, orbit)
        row["transient"] = t
        if not cp.stable:
            row["departure_periods_rom"] = compare.departure_periods(cp.multiplier)
            dep = compare.unstable_departure(r.get("history_q_pp") or [], cp.rom["q_max"] - cp.rom["q_min"],
                                             cp.multiplier, r.get("outcome"), t["branch"], curve, cp.freq_hz)
            mu = row["fem_multiplier"]
            dep["fem_multiplier"] = mu
            dep["growth_vs_fem_rel_diff"] = ((dep["growth_per_period"] - 1) / (mu - 1) - 1
                                             if dep["growth_per_period"] and mu and mu > 1 else None)
            row["departure"] = dep

    def _fold_plan(self, problem, ratio: float) -> list[dict]:
        """Per ROM fold of each curve: probe frequencies next to it, the ROM orbits there on both
        sides (shooting Newton from the curve) with their multipliers, and the ROM's own fold fit
        (compare.fold_from_orbits; its error against the continuation fold is the method's)."""
        from gyroval.rom.continuation.newton_krylov import flow_period_map, floquet_multipliers_arnoldi

        plan = []
        for vac, curve in self.rom_curves.items():
            if len(curve.folds()) < 2:
                continue
            for fp in compare.fold_probes(curve):
                probes, amp, mu, freq = [], [], [], []
                for f, guesses in fp["probes"]:
                    par = self.rom.par(f, vac)
                    for g in guesses:
                        try:
                            x = periodic_orbit(problem, par, x_guess=np.asarray(g))
                        except (RuntimeError, FloatingPointError):
                            continue
                        e = orbit_extrema(self.rom, x, par)
                        m, _ = floquet_multipliers_arnoldi(flow_period_map(problem, par), x, 4, 4)
                        probes.append((f, x))
                        amp.append(e["q_max"] - e["q_min"])
                        mu.append(float(np.max(np.abs(m))))
                        freq.append(f)
                sp = fp["fold"]
                side = float(np.sign(fp["probes"][0][0] - sp["freq_hz"])) if fp["probes"] else 0.0
                plan.append({"vac_v": vac, "band_side": side, "rom_fold_hz": sp["freq_hz"], "rom_fold_q_pp": sp["q_max"] - sp["q_min"],
                             "probes": probes, "rom_fit": compare.fold_from_orbits(amp, mu, freq)})
        return plan

    def _fold_continuation_tasks(self, ratio: float) -> tuple[list[Task], list[dict]]:
        """FEM folds by a short Newton-Picard continuation (fem.frc.fem_fold, the driver's fold
        event) on each curve with a bistable band: from the stable ROM orbit fem.frc.FOLD_OFFSET_HZ
        before each ROM fold, mapped onto the beam at equal detuning (FEM frequency f / ratio)."""
        from gyroval.fem.frc import rom_fold_starts
        from gyroval.fem.orbit import RomOrbitFinder

        s = self.settings
        if not s.fold_continuation:
            return [], []
        finder = RomOrbitFinder(self.rom, self.rom_curves)
        tasks, meta = [], []
        for vac, curve in self.rom_curves.items():
            if len(curve.folds()) < 2:
                continue
            for st in rom_fold_starts(self.rom, vac, rom_orbits=finder):
                f = st["rom_start_hz"] / ratio
                tasks.append(Task("gyroval.validation.fem_tasks:fem_fold",
                                  {"device": self._device_at(v_ac_v=vac), "v_ac_v": vac, "start_freq_hz": f,
                                   "initial": self._beam_initial(st["x_rom"]), "band_side": int(st["band_side"]),
                                   "n_elements": s.elements, "steps_per_period": s.steps_per_period},
                                  f"FEM fold continuation v_ac={vac:g} from f={f:.3f}"))
                meta.append({"vac_v": vac, "rom_fold_hz": st["rom_fold_hz"]})
        return tasks, meta

    def _attach_fold_continuations(self, folds: list[dict], meta: list[dict], results: list[dict], ratio: float,
                                   fem_lin_hz: float) -> None:
        """Each fold dict gets ``continuation``: the fem_fold task's result with the fold at equal
        detuning minus the ROM fold (Hz), and the FEM's own residuals there (Hz): mesh (first-frequency
        error at this mesh x fold frequency) and integrator (2 |R - 1| |f_fold - f_lin,FEM|, the
        period correction's residual, R = fem.settings.integrator_frequency_ratio)."""
        from gyroval.fem.settings import integrator_frequency_ratio

        r_err = abs(integrator_frequency_ratio(self.settings.steps_per_period) - 1.0)
        for m, r in zip(meta, results):
            fd = next((d for d in folds if d["vac_v"] == m["vac_v"] and abs(d["rom_fold_hz"] - m["rom_fold_hz"]) < 1e-6),
                      None)
            if fd is None:
                continue
            f = r.get("freq_hz") if r.get("outcome") == "fold" else None
            fd["continuation"] = {
                **r, "minus_rom_fold_hz": None if f is None else f * ratio - fd["rom_fold_hz"],
                "q_pp_rel_diff": None if f is None else r["q_pp"] / fd["rom_fold_q_pp"] - 1.0,
                "mesh_residual_hz": (None if f is None or self.mesh_residual_rel is None
                                     else abs(self.mesh_residual_rel) * f),
                "integrator_residual_hz": None if f is None else 2.0 * r_err * abs(f - fem_lin_hz)}

    @staticmethod
    def _fem_folds(plan: list[dict], orbits: list[dict], ratio: float) -> list[dict]:
        """FEM folds from the FEM orbits at the probes (FEM frequencies f / ratio)."""
        out, it = [], iter(orbits)
        for pl in plan:
            res = [next(it) for _ in pl["probes"]]
            ok = [(r, f) for r, (f, _) in zip(res, pl["probes"]) if r.get("outcome") == "converged"]
            fit = compare.fold_from_orbits([r["q_max"] - r["q_min"] for r, _ in ok], [r["mu_max"] for r, _ in ok],
                                           [f / ratio for _, f in ok])
            out.append({"vac_v": pl["vac_v"], "freq_ratio_rom_over_fem": ratio, "band_side": pl["band_side"], "rom_fold_hz": pl["rom_fold_hz"], "rom_fold_q_pp": pl["rom_fold_q_pp"],
                        "rom_fit": pl["rom_fit"], "fem": fit, "orbits_converged": len(ok),
                        "orbits": len(res), "max_residual": max((r["residual"] for r, _ in ok), default=None),
                        "periods": sum(r.get("periods") or 0 for r in res),
                        "probes_fem_hz": [f / ratio for f, _ in pl["probes"]],
                        "fem_multipliers": [r.get("mu_max") for r in res]})
        return out

    def sweeps(self, frc: dict) -> dict:
        """Stepwise FEM and ROM sweeps up and down through the ROM's bistable band (validation.sweep);
        every step a cached task; jumps bisected; compared with the ROM's fold frequencies."""
        from . import sweep as sw

        s = self.settings
        if self.rom.n_modes > 1:   # rom_tasks.rom_transient integrates the single-mode ROM
            return {"vac_v": None, "skipped": "the ROM sweeps are single-mode: run them without --modes"}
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

    def _beam_initial(self, x) -> list:
        """A ROM state x (4N,) as fem_transient's ``initial`` (fem_tasks.task_initial)."""
        from gyroval.fem.states import RomState

        from .fem_tasks import task_initial

        return task_initial(RomState.from_rom(x, self.rom.kappa_s))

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


#: check-point roles that also get a plain FEM transient (the independent check of the orbits):
#: one stable point per branch of the bistable band and the middle of the unstable branch
TRANSIENT_ROLES = ("bistable-lower", "bistable-upper", "unstable")


def score_check(rom: GyroscopeROM, problem, row: dict, ratio: float) -> dict:
    """Fill a check row's errors: at equal excitation frequency (ROM extrema of the row) and at
    equal detuning (the ROM orbit at f * ratio, solved by Newton from the row's ROM orbit)."""
    fem = {k: row[f"fem_{k}"] for k in compare.EXTREMA} | {"outcome": row["fem_outcome"]}
    rom_ext = {k: row[f"rom_{k}"] for k in compare.EXTREMA}
    steady = row["fem_outcome"] in ("steady", "converged")
    # a run that hit max_periods (an orbit solve that did not converge) is still scored (its
    # table row says so), but only converged ones enter the summary metrics
    scored = (steady or (row["fem_outcome"] == "not-converged" and fem.get("q_max") is not None)) and all(
        np.isfinite(v) for v in rom_ext.values())
    row["abs_freq"] = compare.extrema_errors(fem, rom_ext) if scored else None
    row["detuning"] = None
    if scored:
        par = rom.par(row["freq_hz"] * ratio, row["vac_v"])
        try:
            x = periodic_orbit(problem, par, x_guess=np.array(row["rom_x0"]))
            row["rom_detuned"] = orbit_extrema(rom, x, par)
            row["detuning"] = compare.extrema_errors(fem, row["rom_detuned"])
        except (RuntimeError, FloatingPointError) as exc:
            row["detuning"] = {"error": str(exc)}
    return row

