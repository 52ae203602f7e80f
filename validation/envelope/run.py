"""`gyroval envelope`: the trust map, ROM against FEM over the operating envelope .

A grid over (V_DC, v_ac, Omega) and mode counts N; per point and N the relative errors of
validation.envelope.fem_points (definitions: docs/validation.md, "Envelope"), the worst of them
and whether it is within the tolerance. Every ROM and FEM computation is a cached task of
validation.tasks: first all ROM points (and the FEM statics, which need no ROM), then the FEM
orbits at the probes of the ROM with the most modes, so no ROM part waits for a FEM part. Outputs:
envelope.json (stable keys: points[], tolerance, settings), envelope.csv, figures
(validation.envelope.plots) and envelope_metrics.json in the baseline format of
validation.baseline (validation.envelope.metrics).
"""

from __future__ import annotations

import csv
import io
import json
import time
from dataclasses import asdict
from pathlib import Path

from gyroval.rom.params import DeviceParams
from gyroval.validation.envelope import fem_points as fp
from gyroval.validation.envelope import points as ep
from gyroval.validation.envelope import refine as rf
from gyroval.validation.envelope import solid as es
from gyroval.validation.envelope.metrics import envelope_metrics, trim_fold, trim_orbit
from gyroval.validation.envelope.plots import plot_all
from gyroval.validation.envelope.settings import OUTCOMES, EnvelopeSettings
from gyroval.validation.jsonutil import jsonable
from gyroval.validation.tasks.cache import TaskCache
from gyroval.validation.tasks.executors import run_tasks
from gyroval.validation.tasks.task import Task, atomic_write_text, code_version


def _device(params: DeviceParams, vdc: float, vac: float, omega: float) -> dict:
    return params.replace(v_dc_v=float(vdc), v_ac_v=float(vac), omega_rad_s=float(omega)).to_dict()


class _Batch:
    """Tasks by name, each run once (equal inputs: one task), results by name."""

    def __init__(self) -> None:
        self.tasks: dict[str, Task] = {}
        self.names: dict[object, str] = {}

    def add(self, name, task: Task) -> None:
        self.names[name] = task.key
        self.tasks.setdefault(task.key, task)

    def run(self, cache: TaskCache, desc: str, **kw) -> dict:
        keys = list(self.tasks)
        res = dict(zip(keys, run_tasks([self.tasks[k] for k in keys], cache, desc=desc, **kw)))
        return {name: res[key] for name, key in self.names.items()}


def _rom_inputs(params, s, vdc, vac, om, n, n_ref) -> dict:
    inp = {"device": _device(params, vdc, vac, om), "n_modes": n, "probes": n == n_ref}
    if s.frc_max_span != EnvelopeSettings.frc_max_span:   # the default's task keys stay those of the grid
        inp["frc_max_span"] = s.frc_max_span
    return inp


def _score_points(params: DeviceParams, s: EnvelopeSettings, cache: TaskCache, kw: dict, keys: list[tuple],
                  cusps: bool, stage: str = "") -> dict:
    """Score the points ``keys`` = [(V_DC, v_ac, Omega)]: the ROM tasks and FEM statics, then the FEM
    orbits at the reference ROM's probes (two task batches); with ``cusps`` also the cusp per V_DC."""
    vdcs = list(dict.fromkeys(k[0] for k in keys))
    first = _Batch()
    n_ref = max(s.modes)  # the FEM is checked at this ROM's probes
    # the longest tasks first, so that no long task is left running alone at the end of the batch:
    # N = 3 before N = 1 (its FRC costs ~2x), then by V_DC x v_ac (the strongly nonlinear points
    # widen their FRC window: up to ~50 s for N = 3); the FEM statics (< 1 s) last
    for vdc, vac, om, n in sorted(((*k, n) for k in keys for n in s.modes),
                                  key=lambda t: (-t[3], -t[0] * t[1], t[0], t[1], t[2])):
        first.add(("rom", vdc, vac, om, n), Task("gyroval.validation.envelope.points:rom_point",
                                                 _rom_inputs(params, s, vdc, vac, om, n, n_ref),
                                                 f"ROM N={n} V_DC={vdc:g} v_ac={vac:g}"))
    solid = s.model == "solid"   # the reference: the solid's tasks (validation.envelope.solid), else the beam's
    for vdc in vdcs:
        if solid:
            first.add(("solid_static", vdc), es.static_task(_device(params, vdc, 0.0, 0.0), s))
            continue
        modes, static = fp.fem_static_tasks(_device(params, vdc, 0.0, 0.0), s.elements)
        first.add(("fem_modes", vdc), modes)
        first.add(("fem_static", vdc), static)
    if not solid:
        first.add("fem_pullin", fp.fem_pullin_task(_device(params, 0.0, 0.0, 0.0), s.elements))
    t1 = time.perf_counter()
    r1 = first.run(cache, f"ROM points, FEM statics{stage}", **kw)
    t_first = time.perf_counter() - t1
    if solid:
        v_pi = []
        for vdc in vdcs:
            r1[("fem_modes", vdc)], r1[("fem_static", vdc)], v = es.static_results(r1[("solid_static", vdc)])
            v_pi.append(v)
        r1["fem_pullin"] = {"pullin_voltage_v": next((v for v in v_pi if v is not None), None)}
    second, n_orbits = _Batch(), {}
    # the flat folds' FEM continuations (~525 periods each, the batch's longest tasks) first
    for vdc, vac, om in keys if not solid else ():
        ref = r1[("rom", vdc, vac, om, n_ref)]
        ratio = fp.freq_ratio(ref.get("statics") or {}, r1[("fem_modes", vdc)])
        for role, probe, fold in (fp.flat_fold_starts(ref) if ref["outcome"] == "ok" and ratio else ()):
            second.add(("fem_fold", vdc, vac, om, role), fp.fem_fold_task(
                _device(params, vdc, vac, om), probe, fold, ratio, s.elements, s.steps_per_period))
    # the cusps (ROM fold maps, ~10-40 s each) first: from the drives whose +-3 % FRC folds
    # (the ROM points above), none: no fold map (envelope.points.cusp_starts)
    cusp_res = {}
    for vdc in vdcs if cusps else ():
        for om in s.omegas:
            for n in s.modes:
                starts = ep.cusp_starts({vac: r1[("rom", vdc, vac, om, n)] for vac in s.vacs})
                if not starts:
                    cusp_res[("cusp", vdc, om, n)] = dict(ep.NO_CUSP_START)
                    continue
                second.add(("cusp", vdc, om, n), Task("gyroval.validation.envelope.points:rom_cusp", {
                    "device": _device(params, vdc, max(s.vacs), om), "n_modes": n, "start_v_ac": starts},
                    f"cusp V_DC={vdc:g} N={n}"))
    # then the FEM orbits, the points with most probes (bistable: up to 12) first
    for vdc, vac, om in sorted(keys, key=lambda k: -len(r1[("rom", *k, n_ref)].get("probes") or [])):
        ref = r1[("rom", vdc, vac, om, n_ref)]
        ratio = fp.freq_ratio(ref.get("statics") or {}, r1[("fem_modes", vdc)])
        ready = ref["outcome"] == "ok" and ratio
        if solid:
            t = es.orbit_task(_device(params, vdc, vac, om), ref, ratio, s) if ready else None
            n_orbits[(vdc, vac, om)] = len(t.inputs["orbits"]) if t else 0
            if t:
                second.add(("solid_orbits", vdc, vac, om), t)
            continue
        tasks = fp.fem_orbit_tasks(_device(params, vdc, vac, om), ref, ratio, s.elements, s.steps_per_period,
                                   s.orbit_tol, s.orbit_max_periods) if ready else []
        n_orbits[(vdc, vac, om)] = len(tasks)
        for i, t in enumerate(tasks):
            second.add(("orbit", vdc, vac, om, i), t)
    r2 = second.run(cache, f"cusps, FEM orbits{stage}" if cusps else f"FEM orbits{stage}", **kw)
    cusp_res.update({k: v for k, v in r2.items() if k[0] == "cusp"})
    pullin = r1["fem_pullin"].get("pullin_voltage_v")
    orbits_by_point, third = {}, _Batch()
    for vdc, vac, om in keys:
        if solid:
            orbits = es.orbit_results(r2.get(("solid_orbits", vdc, vac, om)), n_orbits[(vdc, vac, om)])
        else:
            orbits = [{**r2[("orbit", vdc, vac, om, i)], "freq_hz": second.tasks[second.names[("orbit", vdc, vac, om, i)]]
                       .inputs["freq_hz"]} for i in range(n_orbits[(vdc, vac, om)])]
            # a fold its probes' FEM orbits do not locate: the FEM's fold continuation (third batch)
            ref = r1[("rom", vdc, vac, om, n_ref)]
            ratio = fp.freq_ratio(ref.get("statics") or {}, r1[("fem_modes", vdc)])
            for role, probe, fold in (fp.fold_fallbacks(ref, orbits) if ratio else ()):
                third.add(("fem_fold", vdc, vac, om, role), fp.fem_fold_task(
                    _device(params, vdc, vac, om), probe, fold, ratio, s.elements, s.steps_per_period))
        orbits_by_point[(vdc, vac, om)] = orbits
    r3 = third.run(cache, f"FEM fold continuations{stage}", **kw) if third.tasks else {}
    points, fem_folds = [], {}
    for vdc, vac, om in keys:
        fem_folds[(vdc, vac, om)] = {k[4]: v for r in (r2, r3) for k, v in r.items()
                                     if k[0] == "fem_fold" and k[1:4] == (vdc, vac, om)} or None
        for n in s.modes:
            points.append(score_point(r1[("rom", vdc, vac, om, n)], r1[("rom", vdc, vac, om, n_ref)],
                                      r1[("fem_modes", vdc)], r1[("fem_static", vdc)], pullin,
                                      orbits_by_point[(vdc, vac, om)], (vdc, vac, om, n), s.tolerance,
                                      fem_folds[(vdc, vac, om)]))
    reference = [{"v_dc_v": vdc, "v_ac_v": vac, "omega_rad_s": om,
                  "rom_ref": {k: r1[("rom", vdc, vac, om, n_ref)].get(k) for k in ("outcome", "bistable", "probes", "folds")},
                  "orbits": [trim_orbit(o) for o in orbits_by_point[(vdc, vac, om)]],
                  **({"fem_folds": {r: trim_fold(v) for r, v in fem_folds[(vdc, vac, om)].items()}}
                     if fem_folds[(vdc, vac, om)] else {})} for vdc, vac, om in keys]
    return {"r1": r1, "cusps": cusp_res, "points": points, "reference": reference, "pullin": pullin, "vdcs": vdcs,
            "tasks": (len(first.tasks), len(second.tasks) + len(third.tasks)), "t_first": t_first}


def _refine(params, s: EnvelopeSettings, cache: TaskCache, kw: dict, points: list[dict]) -> dict:
    """The refinement rounds (validation.envelope.refine) after the grid's ``points``: the
    refined points (scored as the grid's), the rounds and the contour's cells per N."""
    within: dict = {}
    for p in points:
        within.setdefault((p["v_dc_v"], p["v_ac_v"], p["omega_rad_s"]), {})[p["modes"]] = p["within_tolerance"]
    cells = rf.coarse_cells(s.vdcs, s.vacs, s.omegas)
    left, refined, rounds, unresolved, tasks, fem_by_vdc, ref = s.refine_budget, [], [], [], [0, 0], {}, []
    while True:
        keep, split, new, unres = rf.plan_round(cells, within, s.modes, s.resolution_v, s.resolution_vac, left)
        unresolved = unres
        if not split:
            break
        res = _score_points(params, s, cache, kw, new, cusps=False, stage=f" (refinement round {len(rounds) + 1})") \
            if new else {"points": [], "reference": [], "r1": {}, "vdcs": [], "tasks": (0, 0)}
        for p in res["points"]:
            within.setdefault((p["v_dc_v"], p["v_ac_v"], p["omega_rad_s"]), {})[p["modes"]] = p["within_tolerance"]
        refined += res["points"]
        ref += res["reference"]
        fem_by_vdc.update({f"{v:g}": {"modes": res["r1"][("fem_modes", v)], "static": res["r1"][("fem_static", v)]}
                           for v in res["vdcs"]})
        tasks = [tasks[0] + res["tasks"][0], tasks[1] + res["tasks"][1]]
        left -= len(new)
        cells = keep + unres + [c for _, subs in split for c in subs]
        rounds.append({"cells_split": len(split), "new_points": len(new), "cells_unresolved": len(unres)})
    return {"points": refined, "reference": ref, "fem_by_vdc": fem_by_vdc, "tasks": tasks,
            "summary": {"resolution": {"v_dc_v": s.resolution_v, "v_ac_ratio": 1 + s.resolution_vac},
                        "budget_points": s.refine_budget, "new_points": s.refine_budget - left, "rounds": rounds,
                        "cells": [{"v_dc_v": [c[0], c[1]], "v_ac_v": [c[2], c[3]], "omega_rad_s": c[4]}
                                  for c in sorted(cells)],
                        "contour": rf.leaf_summary(cells, within, s.modes, s.resolution_v, s.resolution_vac),
                        "budget_exhausted": bool(unresolved)}}


def run_envelope(params: DeviceParams, settings: EnvelopeSettings, out: Path, workers: int = 1,
                 executor=None, progress: bool = True) -> dict:
    """Compute the envelope (cached in ``out``/cache) and write its outputs; returns envelope.json."""
    out = Path(out)
    cache = TaskCache(out / "cache")
    kw = {"workers": workers, "executor": executor, "progress": progress}
    s = settings
    t0 = time.perf_counter()
    grid = [(vdc, vac, om) for om in s.omegas for vdc in s.vdcs for vac in s.vacs]
    g = _score_points(params, s, cache, kw, grid, cusps=True)
    r1, points, pullin = g["r1"], g["points"], g["pullin"]
    t_grid = time.perf_counter() - t0
    rfd = _refine(params, s, cache, kw, points)
    doc = {"points": points, "tolerance": s.tolerance, "settings": asdict(s), "device": params.to_dict(),
           "code_version": code_version(),
           "static_pullin_v": {"fem": pullin, **{f"rom_N{n}": (r1[("rom", s.vdcs[0], s.vacs[0], s.omegas[0], n)]
                                                               .get("statics") or {}).get("pullin_v") for n in s.modes}},
           "cusps": [{"v_dc_v": vdc, "omega_rad_s": om, "modes": n, "cusp_v_ac_v": g["cusps"][("cusp", vdc, om, n)].get("cusp_v_ac_v")}
                     for vdc in s.vdcs for om in s.omegas for n in s.modes],
           "default_point": {"v_dc_v": params.v_dc_v, "v_ac_v": params.v_ac_v, "omega_rad_s": params.omega_rad_s},
           "smallest_modes": smallest_modes(points),
           "refined_points": rfd["points"], "refinement": rfd["summary"],
           "scoring": scoring_summary(points, rfd["points"], s.modes),
           "cost_s": {"rom_and_statics": g["t_first"], "grid": t_grid, "refinement": time.perf_counter() - t0 - t_grid,
                      "total": time.perf_counter() - t0},
           "tasks": {"rom_and_statics": g["tasks"][0], "fem_orbits": g["tasks"][1],
                     "refinement_rom_and_statics": rfd["tasks"][0], "refinement_fem_orbits": rfd["tasks"][1]}}
    reference = {"fem_pullin_v": pullin,
                 "fem_by_vdc": {f"{vdc:g}": {"modes": r1[("fem_modes", vdc)], "static": r1[("fem_static", vdc)]}
                                for vdc in s.vdcs},
                 "points": g["reference"]}
    doc["files"] = write_outputs(doc, reference, out)
    return doc


def score_point(rom: dict, rom_ref: dict, fem_modes: dict, fem_static: dict, fem_pullin_v, orbits: list[dict],
                where: tuple, tolerance: float, fem_folds: dict | None = None) -> dict:
    """One envelope point (the keys of envelope.json): its outcome, errors, worst and verdict;
    ``fem_folds``: {role: FEM fold continuation} for the folds its orbits do not locate."""
    vdc, vac, om, n = where
    rec = {"v_dc_v": vdc, "v_ac_v": vac, "omega_rad_s": om, "modes": n, "errors": {}, "worst_rel_error": None,
           "within_tolerance": False, "bistable": bool(rom.get("bistable")), "outcome": "ok", "missing": [],
           "message": rom.get("message") or rom.get("error")}
    fem_fail = [r for r in (fem_modes, fem_static) if r.get("outcome") == "failed"]
    if rom["outcome"] == "failed" or fem_fail:
        rec.update(outcome="failed", message=(fem_fail[0] if fem_fail else rom).get("error"))
        return rec
    if rom["outcome"] == "no-equilibrium" or fem_static.get("outcome") == "no-equilibrium":
        rec["outcome"] = "no-equilibrium"
        return rec
    if rom["outcome"] == "dynamic-pull-in":
        rec["outcome"] = "dynamic-pull-in"
        return rec
    sc = fp.point_errors(rom, rom_ref, fem_modes, fem_static, fem_pullin_v, orbits, vdc, fem_folds)
    if sc["fem_pull_in"]:
        rec.update(outcome="dynamic-pull-in", message="a FEM orbit reached the electrode")
        return rec
    errs = sc["errors"]
    rec["errors"] = errs
    rec["missing"] = [k for k, v in errs.items() if v is None and k not in sc["undefined"]]
    vals = [abs(v) for v in errs.values() if v is not None]
    rec["worst_rel_error"] = max(vals) if vals else None
    rec["within_tolerance"] = bool(vals) and max(vals) <= tolerance and not rec["missing"]
    at = rom["peak"].get("at")
    if "peak_drive_amplitude" in rec["missing"] and at == "out-of-range":
        rec["message"] = (f"no resonance peak inside the FRC's widest window ({rom['peak']['reason']}): "
                          "the FRC errors are missing, the point is not within tolerance")
    elif "peak_drive_amplitude" in rec["missing"] and not rom["bistable"] and rom["peak"]["q_pp"] is None:
        rec["message"] = ("no resonance peak inside the FRC's range (its largest amplitude is at an end): "
                          "the FRC errors are missing, the point is not within tolerance")
    elif rec["missing"] == ["stability"] and rom_ref.get("probes") and not fp.fem_probes(rom_ref):
        rec["message"] = ("no stability label compared: every fold of the reference ROM is flat (its FEM fold "
                          "from the FEM continuation, no probe orbits): stability missing, the point is not within "
                          "tolerance")
    elif rec["missing"] and any((fem_folds or {}).get(r, {}).get("outcome") not in (None, "fold")
                                for r, src in sc["fold_sources"].items() if src is None):
        bad = {r: fem_folds[r].get("message") for r, src in sc["fold_sources"].items()
               if src is None and r in (fem_folds or {})}
        rec["message"] = (f"the FEM fold continuation found no fold ({'; '.join(f'{r}: {m}' for r, m in bad.items())}): "
                          f"{', '.join(rec['missing'])} missing, the point is not within tolerance")
    elif rec["missing"] and sc["fem_orbits_converged"] < sc["fem_orbits"]:
        bad = sorted({str(o.get("outcome")) for o in orbits if o.get("outcome") != "converged"})
        rec["message"] = (f"{sc['fem_orbits'] - sc['fem_orbits_converged']} of {sc['fem_orbits']} FEM orbits "
                          f"did not converge ({', '.join(bad)}): {', '.join(rec['missing'])} missing, the point is "
                          "not within tolerance")
    elif at in ep.NO_PEAK:
        rec["message"] = f"the FRC has no resonance peak, its errors are undefined: {rom['peak']['reason']}"
    rec["frc"] = rom.get("frc")
    rec["fem_orbits_converged"], rec["fem_orbits"] = sc["fem_orbits_converged"], sc["fem_orbits"]
    # per fold: "orbits" (the fit through the probes' FEM orbits), "continuation" (the FEM's fold
    # continuation: a flat fold, or a fit left undefined), null (missing)
    rec["fem_fold_source"] = sc["fold_sources"]
    return rec


def unscored_reason(p: dict) -> str | None:
    """Why ``p`` (a point of envelope.json) is not scored: None when it is (every error a number
    or undefined for a named reason, or a named outcome that ends it: docs/validation.md, "Scored")."""
    if p["outcome"] != "ok":
        return None
    if p.get("missing"):
        return f"missing {', '.join(p['missing'])}: {p.get('message') or 'no reason recorded'}"
    if p["worst_rel_error"] is None:
        return "no error could be computed"
    return None


def scoring_summary(points: list[dict], refined: list[dict], modes) -> dict:
    """Per N (key "N<n>"), over the grid's and the refined points: the points, the scored ones,
    the outcomes, those within tolerance, and each unscored point with its reason."""
    out, every = {}, [*points, *refined]
    for n in modes:
        rows = [p for p in every if p["modes"] == n]
        why = [(i, unscored_reason(p)) for i, p in enumerate(every) if p["modes"] == n]
        bad = [{"v_dc_v": every[i]["v_dc_v"], "v_ac_v": every[i]["v_ac_v"], "omega_rad_s": every[i]["omega_rad_s"],
                "refined": i >= len(points), "reason": r} for i, r in why if r]
        out[f"N{n}"] = {"points": len(rows), "scored": len(rows) - len(bad), "unscored": len(bad),
                        "within_tolerance": sum(p["within_tolerance"] for p in rows),
                        "outcomes": {o: sum(p["outcome"] == o for p in rows) for o in OUTCOMES},
                        "unscored_points": bad}
    return out


def smallest_modes(points: list[dict]) -> list[dict]:
    """Per (V_DC, v_ac, Omega): the smallest N within tolerance (None: no N is)."""
    best: dict[tuple, int | None] = {}
    for p in points:
        k = (p["v_dc_v"], p["v_ac_v"], p["omega_rad_s"])
        best.setdefault(k, None)
        if p["within_tolerance"] and (best[k] is None or p["modes"] < best[k]):
            best[k] = p["modes"]
    return [{"v_dc_v": k[0], "v_ac_v": k[1], "omega_rad_s": k[2], "modes": n} for k, n in best.items()]


def csv_rows(points: list[dict]) -> list[dict]:
    names = list(dict.fromkeys(k for p in points for k in p["errors"]))
    return [{**{k: v for k, v in p.items() if k not in ("errors", "missing")}, "missing": " ".join(p["missing"]),
             **{f"err_{k}": p["errors"].get(k) for k in names}} for p in points]


def write_outputs(doc: dict, reference: dict, out: Path) -> dict[str, str]:
    """envelope.json, envelope.csv, envelope_metrics.json and the figures; returns their paths."""


    out.mkdir(parents=True, exist_ok=True)
    files = {"json": out / "envelope.json", "csv": out / "envelope.csv", "metrics": out / "envelope_metrics.json"}
    rows = csv_rows(doc["points"])
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(dict.fromkeys(k for r in rows for k in r)))
    w.writeheader()
    w.writerows(rows)
    atomic_write_text(files["csv"], buf.getvalue())
    files.update(plot_all(doc, out))
    names = {k: str(v) for k, v in files.items()}
    atomic_write_text(files["metrics"], json.dumps(jsonable(envelope_metrics(doc, reference)), indent=1))
    atomic_write_text(files["json"], json.dumps(jsonable({**doc, "files": names}), indent=1))
    return names
