"""Section 3 of the report, the frequency response point by point: the ROM's FRCs; at chosen
points the FEM periodic orbit (Newton-Krylov on the FEM period map from the ROM orbit mapped onto
the beam) with its Floquet multipliers, scored at equal frequency and equal detuning; plain FEM
transients at a few of them (the independent check); its metrics (``frc.*`` of the checks) and
its tables (docs/validation.md, section 3). The FEM folds are validation.report.folds."""

from __future__ import annotations

import math
import time

import numpy as np

from gyroval.rom.frc import FrcOptions, frequency_response, gyroscope_problem
from gyroval.validation.report.base import fmt
from gyroval.validation.report.folds import FoldSection
from gyroval.validation.report.transients import (TRANSIENT_ROLES, TransientSection, render_transients,
                                                  transient_metrics)
from gyroval.validation.scoring.errors import EXTREMA, SETTLED, extrema_errors, max_abs, settled_branch
from gyroval.validation.scoring.folds import beyond_fem_fold
from gyroval.validation.scoring.metric import metric
from gyroval.validation.scoring.points import select_points
from gyroval.validation.scoring.rom_orbits import score_check
from gyroval.validation.tasks.fem import orbit_task
from gyroval.validation.tasks.rom import orbit_of, rom_orbit_task
from gyroval.validation.tasks.task import Task


#: one-period integrations of a FEM fold continuation, about (~300-500 at 8 elements): a transient
#: with a larger budget runs before them in the pool
FOLD_CONTINUATION_PERIODS = 500


class FrcSection(FoldSection, TransientSection):
    """The point-by-point FRC section (its FEM folds: FoldSection)."""

    def frc(self, linear: dict) -> dict:
        """ROM FRCs; at selected points the FEM periodic orbit (Newton-Krylov on the FEM period map,
        started from the ROM orbit mapped onto the beam) with its Floquet multipliers; plain FEM
        transients at a few of them (the independent check); FEM folds from orbits next to the
        ROM folds (docs/validation.md, section 3)."""
        s = self.settings
        rom = self.rom
        problem = gyroscope_problem(rom)
        curves, checks, orbit_tasks, transients, fold_plan = self.rom_checks()
        rd = [r for r in linear["rows"] if r["method"] == "ring-down"]
        rom_lin = self.rom_model.frequencies(self.op).drive_hz
        fem_lin = rd[0]["fem_drive_hz"] if rd else None
        if fem_lin is None:  # no ring-down: FEM's frequency at Omega = 0 about the same V_DC
            z = [r for r in linear["rows"] if r["method"] == "eigen" and r["v_dc_v"] == self.params.v_dc_v]
            fem_lin = z[0]["fem_drive_hz"] * (rom_lin / z[0]["rom_drive_hz"]) if z else rom_lin
        ratio = rom_lin / fem_lin  # ROM frequency at the FEM's detuning = f * ratio
        fold_tasks = [self._orbit_task(pl["vac_v"], f / ratio, x, f"fold orbit f={f / ratio:.3f}")
                      for pl in fold_plan for f, x in pl["probes"]]
        np_tasks, np_meta = self._fold_continuation_tasks(ratio)
        # the ROM orbits at equal detuning of every check point (score_check), on the pool beside the FEM
        detuned_tasks = [rom_orbit_task(self.device, self.rom.n_modes, cp.freq_hz * ratio, vac, cp.x0,
                                        f"ROM orbit at equal detuning v_ac={vac:g} f={cp.freq_hz * ratio:.3f}")
                         for vac, _, cp in checks]
        # longest runs first (the transients by their period budget, the fold continuations,
        # ~300-500 periods each), the solid's, the orbits, the ROM's last: the pool's last task is a short one
        order = sorted(transients, key=lambda i: -transients[i].inputs["max_periods"])
        long_tr = [i for i in order if transients[i].inputs["max_periods"] > FOLD_CONTINUATION_PERIODS]
        order = long_tr + [i for i in order if i not in long_tr]
        solid_tasks = self.solid_tasks(max(s.vacs), [(cp.freq_hz, cp.x0, cp.stable) for vac, _, cp in checks
                                                     if vac == max(s.vacs)], fem_lin)
        head = [transients[i] for i in long_tr] + np_tasks + [transients[i] for i in order[len(long_tr):]]
        done = self._run(head + solid_tasks + orbit_tasks + fold_tasks + detuned_tasks, "FEM orbits and transients")
        by_task = dict(zip((id(t) for t in head), done[:len(head)]))
        np_res = [by_task[id(t)] for t in np_tasks]
        tr = {i: by_task[id(transients[i])] for i in order}
        done = done[len(head) + len(solid_tasks):]
        orbits = done[:len(orbit_tasks)]
        fold_orbits = done[len(orbit_tasks):len(orbit_tasks) + len(fold_tasks)]
        detuned = done[len(orbit_tasks) + len(fold_tasks):]
        folds = self._fem_folds(fold_plan, fold_orbits, ratio)
        self._attach_fold_continuations(folds, np_meta, np_res, ratio, fem_lin)
        rows = []
        for i, ((vac, curve, cp), o) in enumerate(zip(checks, orbits)):
            row = self._check_row(vac, curve, cp, o)
            beyond = beyond_fem_fold(row["freq_hz"], vac, folds)
            if row["fem_outcome"] == "not-converged" and beyond is not None:
                row["fem_outcome"] = "beyond-fem-fold"
                row["fem_beyond_fold_hz"] = beyond
            if i in tr:
                self._transient_check(row, curve, cp, tr[i], transients[i])
            rows.append(score_check(rom, problem, row, ratio, detuned=lambda r=detuned[i]: orbit_of(r)))
        self._beyond_fold_at_detuning([r for r in rows if r["fem_outcome"] == "beyond-fem-fold"], ratio, folds)
        return {"curves": [c.to_dict() for c in curves], "checks": rows, "freq_ratio_rom_over_fem": ratio,
                "rom_linear_drive_hz": rom_lin, "fem_linear_drive_hz": fem_lin,
                "folds": folds, "modes": list(self.modes)}

    def rom_checks(self) -> tuple:
        """The section's ROM side, computed once (validation.report.run calls it before the linear
        section, so that the ring-down runs beside it): (ROM curves, check points [(v_ac, curve,
        point)], their FEM orbit tasks, {check index: transient task}, the fold plan)."""
        if getattr(self, "_rom_checks", None) is None:
            s = self.settings
            curves, checks, orbit_tasks, transients = [], [], [], {}
            t0 = time.perf_counter()
            for vac in s.vacs:
                curve = frequency_response(self.rom, vac, FrcOptions())
                curves.append(curve)
                self.rom_curves[vac] = curve
                for cp in select_points(curve, s.points):
                    label = f"v_ac={vac:g} f={cp.freq_hz:.3f} {cp.role}"
                    orbit_tasks.append(self._orbit_task(vac, cp.freq_hz, cp.x0, f"orbit {label}"))
                    if cp.role in TRANSIENT_ROLES:
                        transients[len(checks)] = self._transient_task(vac, cp, f"transient {label}")
                    checks.append((vac, curve, cp))
            fold_plan = self._fold_plan()
            self._fold_starts()
            self.timings["ROM continuation"] = time.perf_counter() - t0
            self._rom_checks = (curves, checks, orbit_tasks, transients, fold_plan)
        return self._rom_checks

    def _orbit_task(self, vac: float, freq_hz: float, x0, label: str) -> Task:
        s = self.settings
        return orbit_task(self._device_at(v_ac_v=vac), freq_hz, vac, s.elements, self._beam_initial(x0),
                          s.steps_per_period, s.orbit_tol, s.orbit_max_periods, label)

    def _beyond_fold_at_detuning(self, rows: list[dict], ratio: float, folds: list[dict]) -> None:
        """A check point past a FEM fold has no FEM orbit on its branch at the same frequency (a
        result, docs/validation.md): its FEM orbit is solved at equal detuning instead (FEM
        frequency f / ratio, from the same ROM orbit) and compared with the ROM orbit at f there
        (``detuning``; ``fem_detuned``: that orbit's outcome, extrema, residual, multiplier). A
        detuned frequency past the FEM fold as well (scoring.folds.beyond_fem_fold) has no orbit
        either: it is not solved, ``fem_detuned`` says "beyond-fem-fold" and how far past."""
        solve = []
        for row in rows:
            f = row["freq_hz"] / ratio
            past = beyond_fem_fold(f, row["vac_v"], folds)
            if past is None:
                solve.append(row)
            else:
                row["fem_detuned"] = {"freq_hz": f, "outcome": "beyond-fem-fold", "beyond_fold_hz": past,
                                      "residual": None, "mu_max": None, "periods": 0,
                                      **dict.fromkeys(EXTREMA)}
        if not solve:
            return
        tasks = [self._orbit_task(r["vac_v"], r["freq_hz"] / ratio, r["rom_x0"],
                                  f"orbit at equal detuning v_ac={r['vac_v']:g} f={r['freq_hz'] / ratio:.3f}")
                 for r in solve]
        for row, o in zip(solve, self._run(tasks, "FEM orbits and transients")):
            row["fem_detuned"] = {"freq_hz": row["freq_hz"] / ratio, "outcome": o.get("outcome"),
                                  "residual": o.get("residual"), "mu_max": o.get("mu_max"),
                                  "periods": o.get("periods"), **{k: o.get(k) for k in EXTREMA}}
            rom_ext = {k: row[f"rom_{k}"] for k in EXTREMA}
            if o.get("outcome") == "converged" and all(np.isfinite(v) for v in rom_ext.values()):
                row["detuning"] = extrema_errors(o, rom_ext)

    def _check_row(self, vac: float, curve, cp, o: dict) -> dict:
        """A check row from the ROM point ``cp`` and the FEM orbit result ``o`` (tasks.fem.fem_orbit)."""
        mu_fem = o.get("mu_max")
        fem_stable = (mu_fem < 1.0) if o.get("outcome") == "converged" and mu_fem is not None else None
        row = {"vac_v": vac, "freq_hz": cp.freq_hz, "role": cp.role, "rom_stable": cp.stable,
               "rom_x0": list(cp.x0), **{f"rom_{k}": v for k, v in cp.rom.items()},
               "rom_multiplier": cp.multiplier,
               "rom_multipliers": [list(m) for m in curve.points[cp.index].multipliers],
               "fem_outcome": o.get("outcome"), "fem_periods": o.get("periods"), "fem_wall_s": o.get("wall_s"),
               **{f"fem_{k}": o.get(k) for k in EXTREMA},
               "fem_residual": o.get("residual"), "fem_multiplier": mu_fem,
               "fem_multipliers": o.get("multipliers") or [], "fem_stable": fem_stable,
               "stability_agrees": fem_stable is not None and fem_stable == cp.stable,
               "fem_branch": ("unstable" if fem_stable is False
                              else settled_branch(curve, cp.freq_hz, o))}
        if o.get("outcome") == "failed":
            row["fem_error"] = o.get("error") or o.get("message")
        return row

def frc_metrics(frc: dict, vacs) -> dict[str, dict]:
    """The ROM folds (``frc.rom_fold<i>_hz``) and the point-by-point metrics of every v_ac in ``vacs``."""
    m: dict[str, dict] = {}
    for c in frc["curves"]:
        for i, sp in enumerate(sorted((sp for sp in c["special_points"] if sp["type"] == "fold"),
                                      key=lambda s: s["freq_hz"])):
            m[f"frc.rom_fold{i + 1}_hz.vac{c['vac_v']:g}"] = metric(sp["freq_hz"], "Hz", "ROM fold frequency")
    for vac in vacs:
        rows = [r for r in frc["checks"] if r["vac_v"] == vac]
        m.update(_check_metrics(vac, rows))
    return m


def _check_metrics(vac: float, rows: list[dict]) -> dict[str, dict]:
    """The point-by-point metrics of one drive level (docs/validation.md, section 3)."""
    m: dict[str, dict] = {}
    for mode in ("abs_freq", "detuning"):
        # every stable point whose FEM orbit converged counts; one without its error makes the max missing
        errs = [(r.get(mode) or {}).get("max_rel") for r in rows if r["rom_stable"] and r["fem_outcome"] in SETTLED]
        m[f"frc.max_rel_err.{mode}.vac{vac:g}"] = metric(
            max_abs(errs), "1",
            f"largest |FEM - ROM| / orbit scale over the stable checked points where the FEM periodic orbit "
            f"converged, v_ac = {vac:g} V "
            f"({'equal excitation frequency' if mode == 'abs_freq' else 'equal detuning'})", "error")
        unst = [(r.get(mode) or {}).get("max_rel") for r in rows if not r["rom_stable"] and r["fem_outcome"] in SETTLED]
        if unst:
            m[f"frc.max_rel_err_unstable.{mode}.vac{vac:g}"] = metric(
                max_abs(unst), "1", f"as frc.max_rel_err.{mode}, over the unstable checked points", "error")
    stable_rows = [r for r in rows if r["rom_stable"]]
    m[f"frc.stable_points_steady.vac{vac:g}"] = metric(
        sum(r["fem_outcome"] in SETTLED for r in stable_rows), "count",
        "stable ROM points where the FEM periodic orbit converged", "count")
    m[f"frc.points_checked.vac{vac:g}"] = metric(len(rows), "count", "ROM points checked by FEM periodic orbits",
                                                  "count")
    m[f"frc.fem_orbits_not_converged.vac{vac:g}"] = metric(
        sum(r["fem_outcome"] == "not-converged" for r in rows), "count",
        "checked points whose FEM orbit solve did not converge (target 0; a point past the FEM's fold, where "
        "the orbit does not exist, is 'beyond-fem-fold' instead)", "value")
    m[f"frc.fem_orbits_beyond_fold.vac{vac:g}"] = metric(
        sum(r["fem_outcome"] == "beyond-fem-fold" for r in rows), "count",
        "checked points past a FEM fold (the ROM's orbit there has no FEM counterpart)", "value")
    m[f"frc.fem_orbits_beyond_fold_detuned_converged.vac{vac:g}"] = metric(
        sum((r.get("fem_detuned") or {}).get("outcome") == "converged" for r in rows), "count",
        "of the points past a FEM fold: those whose FEM orbit at equal detuning (FEM frequency f / ratio) "
        "converged (compared in the table's equal-detuning columns)", "value")
    m[f"frc.fem_orbits_converged.vac{vac:g}"] = metric(
        sum(r["fem_outcome"] in SETTLED for r in rows), "count",
        "checked points (stable and unstable) where the FEM periodic orbit converged", "count")
    m[f"frc.rom_orbits_found.vac{vac:g}"] = metric(
        sum(all(math.isfinite(r[f"rom_{k}"]) for k in EXTREMA) for r in rows), "count",
        "checked points at which the ROM has its orbit (a regressed ROM may lose some)", "count")
    orb = [r for r in rows if r.get("fem_multiplier") is not None and r["fem_outcome"] in SETTLED]
    if orb:
        m[f"frc.stability_agreement.vac{vac:g}"] = metric(
            sum(bool(r.get("stability_agrees")) for r in orb), "count",
            "checked points where the FEM orbit's stability (largest |mu| < 1) equals the ROM's", "count")
        m[f"frc.max_multiplier_diff.vac{vac:g}"] = metric(
            max_abs(r["fem_multiplier"] - r["rom_multiplier"] for r in orb), "1",
            "largest |max|mu_FEM| - max|mu_ROM|| (largest Floquet multiplier modulus) over the converged "
            "orbits (not recomputed by gyroval regress)", "error")
        m[f"frc.max_orbit_residual.vac{vac:g}"] = metric(
            max(r["fem_residual"] for r in orb), "1", "largest relative residual ||P(z) - z|| / ||z|| of the "
            "converged FEM orbits")
        m[f"frc.fem_orbit_periods.vac{vac:g}"] = metric(
            sum(r.get("fem_periods") or 0 for r in rows), "count",
            "one-period FEM integrations of all orbit solves (Newton + multipliers)", "cost")
    m.update(transient_metrics(vac, rows))
    both = {r["fem_branch"] for r in rows if r["role"].startswith("bistable")}
    m[f"frc.bistable_branches_reached.vac{vac:g}"] = metric(
        len(both & {"lower", "upper"}), "count", "stable branches of the bistable band on which FEM settled",
        "count")
    return m


def render_frc(metrics: dict, lin: dict, mesh: dict, frc: dict) -> list[str]:
    """The section's Markdown: the FRCs, the check-point table, the plain transients."""
    L = ["## 3. Frequency response, point by point", "",
          f"ROM linear drive frequency {frc['rom_linear_drive_hz']:.4f} Hz, FEM {frc['fem_linear_drive_hz']:.4f} Hz; "
          f"equal-detuning comparisons evaluate the ROM at f x {frc['freq_ratio_rom_over_fem']:.9f}.", ""]
    L += _residuals_note(metrics, lin, mesh)
    for c in frc["curves"]:
        folds = sorted(sp["freq_hz"] for sp in c["special_points"] if sp["type"] == "fold")
        L.append(f"* v_ac = {c['vac_v']:g} V: {len(c['points'])} ROM points, {len(folds)} folds"
                 + (f" at {', '.join(f'{f:.3f}' for f in folds)} Hz" if folds else "")
                 + ("" if c["points"] else f" (no orbit reachable: {c.get('stop_reason', '')}; not scored)"))
    L += ["", "Every point: the FEM periodic orbit (Newton-Krylov on the FEM one-period map from the ROM "
              "orbit mapped onto the beam; residual ||P(z) - z|| / ||z||; periods = one-period integrations, "
              "Newton + Arnoldi multipliers) and its largest Floquet multiplier modulus beside the ROM's.", "",
          "| v_ac (V) | f (Hz) | role | FEM outcome | residual | periods | ROM max abs(mu) | FEM max abs(mu) | "
          "stable ROM / FEM | FEM branch | max rel err (same f) | max rel err (same detuning) |",
          "|---:|---:|---|---|---:|---:|---:|---:|---|---|---:|---:|"]
    yn = {True: "yes", False: "no", None: "-"}
    for r in frc["checks"]:
        a = r["abs_freq"]["max_rel"] if r.get("abs_freq") else None
        d = r["detuning"].get("max_rel") if isinstance(r.get("detuning"), dict) else None
        L.append(f"| {r['vac_v']:g} | {r['freq_hz']:.3f} | {r['role']} | {r['fem_outcome']} | "
                 f"{fmt(r.get('fem_residual'), '.1e')} | {r['fem_periods']} | {fmt(r['rom_multiplier'], '.6f')} | "
                 f"{fmt(r.get('fem_multiplier'), '.6f')} | {yn[r['rom_stable']]} / {yn[r.get('fem_stable')]} | "
                 f"{r['fem_branch']} | {fmt(a, '.2e')} | {fmt(d, '.2e')} |")
    return L + render_transients(frc["checks"])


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
