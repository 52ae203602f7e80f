"""The report's frequency-sweep section (``--sweep``): stepwise FEM and ROM sweeps up and down
through the ROM's bistable band (validation.checks.sweep; every step a cached task, jumps
bisected), compared with the ROM's folds; the metrics (``sweep.*``) and the table
(docs/validation.md, "Sweeps")."""

from __future__ import annotations

import math
import time
from dataclasses import asdict

from gyroval.rom.frc import gyroscope_problem
from gyroval.validation.checks import sweep as sw
from gyroval.validation.report.base import ReportBase, fmt
from gyroval.validation.report.linear import FEM_TASKS
from gyroval.validation.scoring.metric import metric
from gyroval.validation.tasks.rom import rom_orbit_from
from gyroval.validation.tasks.task import Task


class SweepSection(ReportBase):
    """The sweep section."""

    def sweeps(self, frc: dict) -> dict:
        """Stepwise FEM and ROM sweeps up and down through the ROM's bistable band (validation.sweep);
        every step a cached task; jumps bisected; compared with the ROM's fold frequencies."""
        s = self.settings
        if self.rom.n_modes > 1:   # tasks.rom.rom_transient integrates the single-mode ROM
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
            x, _ = rom_orbit_from(rom, problem, f, vac, branch.branch.x0[i])
            return [float(v) for v in x]

        def fem_task(f: float, state) -> Task:
            inputs = {"device": device, "freq_hz": f, "v_ac_v": vac, "n_elements": s.sweep_elements,
                      "max_periods": s.sweep_max_periods, "steps_per_period": s.sweep_steps_per_period,
                      "steady_rtol": s.sweep_rtol, "return_state": True}
            if isinstance(state, dict) and "rom" in state:
                inputs["initial"] = self._beam_initial(state["rom"])
            else:
                inputs.update(initial=None, initial_state=state)
            return Task(f"{FEM_TASKS}:fem_transient", inputs, f"FEM sweep f={f:.3f}")

        def rom_task(f: float, state) -> Task:
            return Task("gyroval.validation.tasks.rom:rom_transient",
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


def sweep_metrics(sweeps: dict) -> dict[str, dict]:
    """The sweep section's metrics (docs/validation.md, "Sweeps")."""
    m: dict[str, dict] = {}
    if not sweeps or sweeps.get("skipped"):
        return m
    tag = f"vac{sweeps['vac_v']:g}"
    f_lo, f_hi = sweeps["rom_folds_hz"]
    ratio = sweeps["freq_ratio_rom_over_fem"]
    m[f"sweep.rom_fold_width_hz.{tag}"] = metric(f_hi - f_lo, "Hz", "ROM hysteresis width: upper - lower fold frequency")
    for model, name in (("fem", "FEM"), ("rom", "ROM")):
        r = sweeps[model]
        for d, fold, word in (("up", f_hi, "upper"), ("down", f_lo, "lower")):
            j = r[f"{d}_jump_hz"]
            m[f"sweep.{model}_{d}_jump_hz.{tag}"] = metric(j, "Hz", f"{name} {d}-sweep jump frequency (bisected)")
            diff = None if j is None else (j * ratio if model == "fem" else j) - fold
            m[f"sweep.{model}_{d}_jump_minus_rom_fold_hz.{tag}"] = metric(
                diff, "Hz", f"{name} {d}-sweep jump minus the ROM's {word} fold"
                + (" (FEM at equal detuning: jump x f_lin,ROM / f_lin,FEM)" if model == "fem" else
                   " (the sweep protocol's own delay and resolution)"), "error" if model == "fem" else "value")
        m[f"sweep.{model}_width_hz.{tag}"] = metric(r["width_hz"], "Hz", f"{name} hysteresis width: up jump - down jump")
        m[f"sweep.{model}_periods.{tag}"] = metric(r["up"]["periods"] + r["down"]["periods"], "count",
                                                    f"{name} forcing periods integrated by both sweeps", "cost")
        m[f"sweep.{model}_steps.{tag}"] = metric(len(r["up"]["steps"]) + len(r["down"]["steps"]), "count",
                                                  f"{name} sweep steps (grid + bisection), both directions", "cost")
    return m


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
        L.append(f"| {model.upper()} | {fmt(r['up_jump_hz'], '.3f')} | {fmt(r['down_jump_hz'], '.3f')} | "
                 f"{fmt(r['width_hz'], '.3f')} | {fmt(r['width_uncertainty_hz'], '.3f')} | "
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
