"""The report's model-form section: the beam FEM against the 3D solid (fem.solid, reduced) at the
report's operating point, with the ROM's error against each beside it, so that truncation (ROM vs
beam) and model form (beam vs solid) read side by side, and the solid-calibrated ROM
(rom.calibration) scored on the same table. Computation (cached solid tasks,
validation.tasks.solid), the ROM side re-scored from the stored values (gyroval regress),
metrics ``solid.*`` and the Markdown (docs/validation.md, "Model form: beam against solid")."""

from __future__ import annotations

import importlib.util

import numpy as np

from gyroval.rom.calibration import Calibration, calibrated_rom
from gyroval.rom.frc import gyroscope_problem
from gyroval.rom.interface import RomModel
from gyroval.rom.params import DeviceParams, default_params
from gyroval.validation.report.base import ReportBase
from gyroval.validation.report.solid_folds import (PAIRS, beam_fold, fold_requests, name_beyond_solid_fold,
                                                   rom_fold_requests, score_folds)
from gyroval.validation.tasks.rom import orbit_multipliers, orbit_of, rom_fold_task, rom_orbit_from, rom_orbit_task
from gyroval.validation.tasks.solid import SOLID_TASKS
from gyroval.validation.scoring.errors import EXTREMA, SETTLED, extrema_errors, max_abs, rel_diff
from gyroval.validation.tasks.task import Task

#: the converged solid of the default device (isotropic, nu = 0.22, electrode patch "rom-area"):
#: p-extrapolated limits of docs/solid-model.md, "Convergence on the device"; the mesh error of
#: the report's solid is its value against these (first frequencies at Omega = 0, V_DC = 0; pull-in)
CONVERGED_DEFAULT = {"sense_hz": 35185.0869, "drive_hz": 35192.2756, "pullin_v": 39.46816}

#: the orbits one solid task solves before the section splits them over two tasks (a basis each)
SPLIT_ORBITS = 4

#: the pairs compared at equal detuning as well (PAIRS keys)
DETUNED_PAIRS = ("truncation", "model_form", "rom_vs_solid")

#: orbits the second solid task gives up for the folds (a fold costs about two orbits' periods)
FOLD_ORBITS = 4

class SolidSection(ReportBase):
    """The model-form section (beam FEM vs solid, the ROM against both)."""

    def solid(self, lin: dict, stat: dict, frc: dict) -> dict | None:
        """The solid's frequencies, statics, pull-in and periodic orbits at the check points of
        the largest v_ac (two cached tasks, each building the basis once), scored against the
        beam's and the ROMs' (:func:`score_solid`). None when the section is off; the outcome
        "skipped" without NGSolve."""
        s = self.settings
        if not s.solid:
            return None
        if importlib.util.find_spec("ngsolve") is None:
            return {"skipped": "NGSolve is not installed (pip install 'gyroval[solid]')"}
        vac = max(s.vacs)
        checks = [r for r in frc["checks"] if r["vac_v"] == vac]
        beam_lin = frc.get("fem_linear_drive_hz")
        solid = self._solid_settings()
        plan = self._solid_plan(vac, [(r["freq_hz"], r["rom_x0"], r["rom_stable"]) for r in checks], beam_lin)
        detune, folds = plan["detune"], plan["folds"]
        res = self._run(plan["tasks"], "solid")
        bad = [r for r in res if r.get("outcome") != "ok"]
        if bad:
            return {"skipped": f"solid task failed: {bad[0].get('error') or bad[0].get('outcome')}"}
        sol_orbits = (res[1]["orbits"] if len(res) > 1 else []) + res[0]["orbits"]
        sol_folds = res[-1]["folds"]
        n = len(checks)
        detuned = [None] * n
        for i, o in zip(detune, sol_orbits[n:]):
            detuned[i] = o
        sol = {"settings": {**solid, "steps_per_period": s.solid_steps_per_period}, "vac_v": vac,
               "dofs": res[0]["dofs"], "basis_size": res[0]["basis_size"],
               "basis_s": [r["basis_s"] for r in res],
               "linear_drive_hz": {"beam": beam_lin, "solid": next((r["linear_drive_hz"] for r in res
                                                                    if r.get("linear_drive_hz") is not None), None)},
               "solid": {"linear": res[0]["linear"], "static": res[0]["static"], "pullin_v": res[0]["pullin_v"]},
               "beam": {"linear": [{k: r[k] for k in ("omega_rad_s", "v_dc_v", "fem_sense_hz", "fem_drive_hz", "method")}
                                   for r in lin["rows"]],
                        "static": [{"v_dc_v": r["v_dc_v"], "fem_sense_deflection_m": r["fem_sense_deflection_m"],
                                    "fem_drive_deflection_m": r.get("fem_drive_deflection_m")} for r in stat["rows"]],
                        "pullin_v": stat["fem_pullin_v"]},
               "checks": [{"freq_hz": r["freq_hz"], "role": r["role"], "rom_stable": r["rom_stable"],
                           "rom_x0": r["rom_x0"], "beam_outcome": r["fem_outcome"], "beam_mu": r.get("fem_multiplier"),
                           **{f"beam_{k}": r[f"fem_{k}"] for k in EXTREMA}, "solid": o, "solid_detuned": od}
                          for r, o, od in zip(checks, sol_orbits, detuned)],
               "folds": [{k: f[k] for k in ("index", "rom_fold_hz", "rom_x0", "band_side")}
                         | {"beam": beam_fold(frc.get("folds") or [], vac, f["rom_fold_hz"]), "solid": sf}
                         for f, sf in zip(folds, sol_folds)],
               "mesh": mesh_error(self.params, res[0]["linear"], res[0]["pullin_v"], solid)}
        cal = _calibration(self.params, sol)
        # the calibrated ROM's orbits and every ROM fold the section locates, as tasks (cached, on the pool)
        orbit_tasks = [] if cal is None else [
            rom_orbit_task(self.device, 1, c["freq_hz"], vac, c["rom_x0"], f"calibrated ROM orbit f={c['freq_hz']:.3f}",
                           multipliers=True, calibration=cal.to_dict()) for c in sol["checks"]]
        cal_model = RomModel.of_rom(calibrated_rom(self.params, cal)) if cal is not None else None
        requests = rom_fold_requests(sol, _rom_linear_drive_hz(self.params, self.rom_model, cal_model), cal is not None)
        fold_tasks = [rom_fold_task(self.device, 1 if model == "calibrated" else self.rom.n_modes, f, vac,
                                    sol["folds"][i]["rom_x0"], f"{model} ROM fold {i + 1} from f={f:.3f}",
                                    calibration=cal.to_dict() if model == "calibrated" else None)
                      for model, i, f in requests]
        res = self._run(orbit_tasks + fold_tasks, "solid")
        calibrated = res[:len(orbit_tasks)] if cal is not None else None
        located = {(model, i): r for (model, i, _), r in zip(requests, res[len(orbit_tasks):])}
        return score_solid(self.params, self.rom_model, sol, checks, calibrated, located)


    def _solid_settings(self) -> dict:
        s = self.settings
        return {"mesh_size_m": s.solid_mesh_size_m, "order": s.solid_order, "solid_modes": s.solid_modes,
                "grading_levels": s.solid_grading_levels}

    def solid_tasks(self, vac: float, points: list, beam_lin_hz: float | None) -> list[Task]:
        """The section's solid tasks (each builds the basis once): its frequencies, statics,
        pull-in, the orbits at ``points`` = [(freq_hz, ROM state x (4N,), ROM-stable)] of drive
        level ``vac`` (the stable ones again at equal detuning from ``beam_lin_hz``, the beam's
        linear drive frequency) and the folds; none when the section is off or NGSolve is
        missing. The FRC section runs them in its pool batch, beside the FEM tasks; :meth:`solid`
        then reads them from the cache."""
        s = self.settings
        if not s.solid or importlib.util.find_spec("ngsolve") is None:
            return []
        return self._solid_plan(vac, points, beam_lin_hz)["tasks"]

    def _solid_plan(self, vac: float, points: list, beam_lin: float | None) -> dict:
        """solid_tasks' tasks with what :meth:`solid` needs to read their results: ``detune``
        (indices of the points solved again at equal detuning) and ``folds`` (fold_requests)."""
        s = self.settings
        orbits = ([{"freq_hz": f, "v_ac_v": vac, "initial": self._beam_initial(x)} for f, x, _ in points]
                  if s.solid_orbits else [])
        # the stable points again at equal detuning from the beam's linear drive frequency (the
        # metrics' points; their multipliers are the equal-frequency orbits')
        detune = [i for i, p in enumerate(points) if p[2]] if orbits and beam_lin else []
        orbits += [{**orbits[i], "detune_ref_hz": beam_lin, "multipliers": False} for i in detune]
        curve = self.rom_curves.get(vac)
        rom_lin = self.rom_model.frequencies(self.op).drive_hz
        folds = fold_requests(curve, vac, rom_lin, self._beam_initial) if curve is not None and s.solid_orbits else []
        common = {"device": self.device, "solid": self._solid_settings(), "steps_per_period": s.solid_steps_per_period,
                  "basis_cache": s.solid_basis_cache,
                  "modes_vdcs": list(s.modes_vdcs), "static_vdcs": list(s.static_vdcs),
                  "orbit_tol": s.orbit_tol, "orbit_max_periods": s.orbit_max_periods}
        # more than SPLIT_ORBITS orbits: two tasks (two cores build a basis each and share the orbits;
        # the second, without the linear analyses, takes the folds and FOLD_ORBITS fewer orbits)
        half = max(0, (len(orbits) + 1) // 2 - (FOLD_ORBITS if folds else 0)) if len(orbits) > SPLIT_ORBITS else 0
        two = bool(orbits[:half])
        tasks = [Task(f"{SOLID_TASKS}:solid_analyses",
                      {**common, "orbits": orbits[half:], "linear": True,
                       "folds": [] if two else [f["request"] for f in folds]},
                      "solid linear, statics and orbits (1)")]
        if two:
            tasks.append(Task(f"{SOLID_TASKS}:solid_analyses",
                              {**common, "orbits": orbits[:half], "linear": False,
                               "folds": [f["request"] for f in folds]}, "solid orbits and folds (2)"))
        return {"tasks": tasks, "detune": detune, "folds": folds}


def mesh_error(params: DeviceParams, linear: list[dict], pullin_v: float | None, solid: dict) -> dict:
    """The solid's mesh error at the report's setting: its first frequencies (Omega = 0, V_DC =
    0) and pull-in against the converged limits (CONVERGED_DEFAULT), for the default device
    only; another device has no converged reference (None, said so)."""
    if params.device != default_params().device:
        return {"reference": None, "freq_rel": None, "pullin_rel": None}
    row = next((r for r in linear if r["omega_rad_s"] == 0.0 and r["v_dc_v"] == 0.0), None)
    c = CONVERGED_DEFAULT
    freq = None if row is None else max_abs([rel_diff(row["sense_hz"], c["sense_hz"]), rel_diff(row["drive_hz"], c["drive_hz"])])
    return {"reference": "p-extrapolated limits, docs/solid-model.md", "freq_rel": freq,
            "pullin_rel": rel_diff(pullin_v, c["pullin_v"])}


def _calibration(params: DeviceParams, sol: dict) -> Calibration | None:
    """The calibration (rom.calibration) from the solid's frequencies at rest and at the device's
    V_DC (Omega = 0); None if the solid lacks either."""
    rows = {r["v_dc_v"]: r for r in sol["solid"]["linear"] if r["omega_rad_s"] == 0.0}
    rest, biased = rows.get(0.0), rows.get(params.v_dc_v)
    values = [r.get(k) for r in (rest, biased) if r for k in ("sense_hz", "drive_hz")]
    if len(values) < 4 or None in values or params.v_dc_v == 0.0:
        return None
    return Calibration(rest["sense_hz"], rest["drive_hz"], biased["sense_hz"], biased["drive_hz"], params.v_dc_v,
                       source="report solid " + ", ".join(f"{k}={v}" for k, v in sol["settings"].items()))


def _errors(values: dict) -> dict:
    """Each PAIRS difference model/reference - 1 of one quantity's ``values`` (None where missing)."""
    return {key: rel_diff(values.get(a), values.get(b)) for key, a, b, _ in PAIRS}


def _rom_linear_drive_hz(params: DeviceParams, rom_model, cal_model) -> dict:
    """{"rom", "calibrated"}: the ROM's and the calibrated ROM's (``cal_model``, a RomModel or
    None) linear drive frequency at the device's operating point (Hz; calibrated None without one)."""
    return {"rom": rom_model.frequencies(params.operating).drive_hz,
            "calibrated": cal_model.frequencies(params.operating).drive_hz if cal_model else None}


def score_solid(params: DeviceParams, rom_model, sol: dict, rom_checks: list[dict],
                calibrated: list[dict] | None = None, located: dict | None = None) -> dict:
    """Fill the ROM and calibrated-ROM sides of a solid section ``sol`` (stored solid and beam
    values kept): linear, static and pull-in rows with their PAIRS errors and, at each check
    point, the extrema errors (max over the four, relative to the reference orbit's scale) and
    the largest multiplier of every model. ``rom_checks``: the FRC rows of the same points (the
    report's ROM extrema and multiplier). ``calibrated``: the calibrated ROM's orbits at the
    check points already solved (validation.tasks.rom.rom_orbit results, in order; default:
    solved here). ``located``: the ROM folds already located (solid_folds.score_folds)."""
    op = params.operating.replace(omega_rad_s=0.0)
    cal = _calibration(params, sol)
    cal_rom = calibrated_rom(params, cal) if cal else None
    cal_model = RomModel.of_rom(cal_rom) if cal_rom else None
    sol["calibration"] = cal.to_dict() if cal else None
    beam_lin = {(r["omega_rad_s"], r["v_dc_v"]): r for r in sol["beam"]["linear"]}
    rows = []
    for r in sol["solid"]["linear"]:
        w, v = r["omega_rad_s"], r["v_dc_v"]
        o = params.operating.replace(omega_rad_s=w, v_dc_v=v)
        b = beam_lin.get((w, v), {})
        for ax in ("sense", "drive"):
            vals = {"rom": getattr(rom_model.frequencies(o), f"{ax}_hz"), "beam": b.get(f"fem_{ax}_hz"),
                    "solid": r[f"{ax}_hz"],
                    "calibrated": getattr(cal_model.frequencies(o), f"{ax}_hz") if cal_model else None}
            rows.append({"quantity": f"{ax} frequency", "unit": "Hz", "omega_rad_s": w, "v_dc_v": v, **vals,
                         "errors": _errors(vals), "tag": f"{ax}_hz.omega{w:g}_vdc{v:g}"})
    beam_st = {r["v_dc_v"]: r for r in sol["beam"]["static"]}
    for r in sol["solid"]["static"]:
        v = r["v_dc_v"]
        if v == 0.0:
            continue
        st, cst = rom_model.statics(op.replace(v_dc_v=v)), cal_model.statics(op.replace(v_dc_v=v)) if cal_model else None
        for ax in ("sense", "drive"):
            vals = {"rom": getattr(st, f"{ax}_deflection_m"), "beam": beam_st.get(v, {}).get(f"fem_{ax}_deflection_m"),
                    "solid": r[f"{ax}_deflection_m"], "calibrated": getattr(cst, f"{ax}_deflection_m") if cst else None}
            rows.append({"quantity": f"{ax} CoM deflection", "unit": "m", "omega_rad_s": 0.0, "v_dc_v": v, **vals,
                         "errors": _errors(vals), "tag": f"{ax}_deflection.vdc{v:g}"})
    vals = {"rom": rom_model.statics(op).pullin_voltage_v, "beam": sol["beam"]["pullin_v"],
            "solid": sol["solid"]["pullin_v"], "calibrated": cal_model.statics(op).pullin_voltage_v if cal_model else None}
    rows.append({"quantity": "static pull-in", "unit": "V", "omega_rad_s": 0.0, "v_dc_v": None, **vals,
                 "errors": _errors(vals), "tag": "pullin"})
    sol["rows"] = rows
    by_f = {round(r["freq_hz"], 9): r for r in rom_checks}
    problem = gyroscope_problem(cal_rom) if cal_rom else None
    lin_hz = {**(sol.get("linear_drive_hz") or {}), **_rom_linear_drive_hz(params, rom_model, cal_model)}
    sol["linear_drive_hz"] = lin_hz
    for c in sol["checks"]:
        _score_detuned(c, by_f.get(round(c["freq_hz"], 9), {}), lin_hz)
    score_folds(sol, rom_model.rom(params.operating), cal_rom, lin_hz, located)
    name_beyond_solid_fold(sol)
    for i, c in enumerate(sol["checks"]):
        rc = by_f.get(round(c["freq_hz"], 9), {})
        ext = {"rom": {k: rc.get(f"rom_{k}") for k in EXTREMA}, "beam": {k: c[f"beam_{k}"] for k in EXTREMA},
               "solid": {k: c["solid"].get(k) for k in EXTREMA}}
        ok = {"rom": all(v is not None and np.isfinite(v) for v in ext["rom"].values()),
              "beam": c["beam_outcome"] in SETTLED, "solid": c["solid"]["outcome"] in SETTLED}
        mu = {"rom": rc.get("rom_multiplier"), "beam": c["beam_mu"], "solid": c["solid"].get("mu_max")}
        c["calibrated_outcome"] = None
        if cal_rom is not None:
            try:
                # from its own stored orbit where there is one (a re-score), else from the ROM's
                if calibrated is not None:
                    x, ext["calibrated"] = orbit_of(calibrated[i])
                    mu["calibrated"] = calibrated[i]["mu_max"]
                else:
                    guess = c.get("calibrated_x") or c["rom_x0"]
                    x, ext["calibrated"] = rom_orbit_from(cal_rom, problem, c["freq_hz"], sol["vac_v"], guess)
                    m = orbit_multipliers(problem, x, cal_rom.par(c["freq_hz"], sol["vac_v"]))
                    mu["calibrated"] = float(np.max(np.abs(m)))
                c["calibrated_x"] = [float(v) for v in x]
                ok["calibrated"] = True
                c["calibrated_outcome"] = "converged"
            except (RuntimeError, FloatingPointError, np.linalg.LinAlgError) as exc:
                c["calibrated_outcome"] = f"no orbit ({exc})"
        c["extrema"] = {name: e for name, e in ext.items()}
        c["mu"] = mu
        c["errors"] = {key: (extrema_errors(ext[a], ext[b])["max_rel"] if ok.get(a) and ok.get(b) else None)
                       for key, a, b, _ in PAIRS}
        c["mu_diff"] = {key: (mu[a] - mu[b] if ok.get(a) and ok.get(b) and mu.get(a) is not None
                              and mu.get(b) is not None else None) for key, a, b, _ in PAIRS}
    return sol


def _score_detuned(c: dict, rc: dict, lin_hz: dict) -> None:
    """A check point at equal detuning (``detuned``, ``errors_detuned``): the beam orbit at f, the
    ROM's at f x f_lin,ROM / f_lin,beam (the FRC section's, ``rom_detuned`` of its row ``rc``) and
    the solid's at f x f_lin,solid / f_lin,beam: every model at the beam orbit's detuning from
    its own linear drive frequency. The calibrated ROM, whose f_lin is the solid's to 1e-6, is
    compared at equal frequency only (DETUNED_PAIRS)."""
    od = c.get("solid_detuned")
    c["detuned"], c["errors_detuned"] = None, {key: None for key in DETUNED_PAIRS}
    if od is None or not lin_hz.get("beam"):
        return
    ext = {"beam": {k: c[f"beam_{k}"] for k in EXTREMA}, "solid": {k: od.get(k) for k in EXTREMA},
           "rom": rc.get("rom_detuned") if isinstance(rc.get("rom_detuned"), dict) else None}
    ok = {"beam": c["beam_outcome"] in SETTLED, "solid": od["outcome"] in SETTLED, "rom": ext["rom"] is not None}
    c["detuned"] = {"solid_freq_hz": od["freq_hz"], "extrema": ext}
    c["errors_detuned"] = {key: (extrema_errors(ext[a], ext[b])["max_rel"] if ok[a] and ok[b] else None)
                           for key, a, b, _ in PAIRS if key in DETUNED_PAIRS}


def rescore_solid(params: DeviceParams, rom_model, sol: dict | None, rom_checks: list[dict]) -> dict | None:
    """A stored solid section (its solid and beam values kept) with ``rom_model``'s side and the
    calibrated ROM's recomputed (gyroval regress)."""
    if not sol or sol.get("skipped"):
        return sol
    return score_solid(params, rom_model, sol, rom_checks)
