"""The FEM folds of the report's FRC section: FEM orbits on both sides of each ROM fold (the
fold where the largest multiplier crosses 1, fitted as the ROM's own fold on ROM orbits at the
same probes: the method's error) and the fold on the one-period map (fem.fold_direct, or the fold
event of a short Newton-Picard continuation, fem.frc.fem_fold) with the FEM's own residuals there; their metrics (``frc.fem_fold<i>_*``) and tables
(docs/validation.md, "FEM folds")."""

from __future__ import annotations

import numpy as np

from gyroval.validation.report.base import ReportBase, fmt
from gyroval.validation.report.linear import FEM_TASKS
from gyroval.validation.scoring.folds import fold_from_orbits, fold_probes
from gyroval.validation.scoring.metric import metric
from gyroval.validation.tasks.rom import orbit_of, rom_orbit_task
from gyroval.validation.tasks.task import Task


class FoldSection(ReportBase):
    """The FEM folds next to the ROM folds."""

    def _fold_plan(self) -> list[dict]:
        """Per ROM fold of each curve: probe frequencies next to it, the ROM orbits there on both
        sides (shooting Newton from the curve) with their multipliers, and the ROM's own fold fit
        (fold_from_orbits; its error against the continuation fold is the method's)."""

        folds = [(vac, fp) for vac, curve in self.rom_curves.items() if len(curve.folds()) >= 2
                 for fp in fold_probes(curve)]
        # every probe orbit with its multipliers a cached task (validation.tasks.rom.rom_orbit), on the pool
        tasks = [rom_orbit_task(self.device, self.rom.n_modes, f, vac, g, f"ROM fold probe v_ac={vac:g} f={f:.3f}",
                                multipliers=True)
                 for vac, fp in folds for f, guesses in fp["probes"] for g in guesses]
        results = iter(self._run(tasks, "ROM orbits"))
        plan = []
        for vac, fp in folds:
            probes, amp, mu, freq = [], [], [], []
            for f, guesses in fp["probes"]:
                for _ in guesses:
                    r = next(results)
                    if r.get("outcome") != "converged":
                        continue
                    x, e = orbit_of(r)
                    probes.append((f, x))
                    amp.append(e["q_max"] - e["q_min"])
                    mu.append(r["mu_max"])
                    freq.append(f)
            sp = fp["fold"]
            side = float(np.sign(fp["probes"][0][0] - sp["freq_hz"])) if fp["probes"] else 0.0
            plan.append({"vac_v": vac, "band_side": side, "rom_fold_hz": sp["freq_hz"], "rom_fold_q_pp": sp["q_max"] - sp["q_min"],
                         "probes": probes, "rom_fit": fold_from_orbits(amp, mu, freq)})
        return plan

    def _fold_continuation_tasks(self, ratio: float) -> tuple[list[Task], list[dict]]:
        """FEM folds on the one-period map on each curve with a bistable band, by the setting
        ``fold_method``: "direct" (fem.fold_direct, from the stable ROM orbit
        fem.fold_direct.FOLD_DIRECT_OFFSET_HZ before each ROM fold, the ROM fold at equal detuning
        sizing its first step) or "continuation" (fem.frc.fem_fold, the driver's fold event, from
        the ROM orbit fem.frc.FOLD_OFFSET_HZ before it); the ROM orbit mapped onto the beam at
        equal detuning (FEM frequency f / ratio)."""
        s = self.settings
        if not s.fold_continuation:
            return [], []
        direct = s.fold_method == "direct"
        tasks, meta = [], []
        for vac, starts in self._fold_starts().items():
            for st in starts:
                f = st["rom_start_hz"] / ratio
                inputs = {"device": self._device_at(v_ac_v=vac), "v_ac_v": vac, "start_freq_hz": f,
                          "initial": self._beam_initial(st["x_rom"]), "band_side": int(st["band_side"]),
                          **({"fold_estimate_hz": st["rom_fold_hz"] / ratio} if direct else {}),
                          "n_elements": s.elements, "steps_per_period": s.steps_per_period}
                tasks.append(Task(f"{FEM_TASKS}:{'fem_fold_direct' if direct else 'fem_fold'}", inputs,
                                  f"FEM fold {'direct solve' if direct else 'continuation'} v_ac={vac:g} "
                                  f"from f={f:.3f}"))
                meta.append({"vac_v": vac, "rom_fold_hz": st["rom_fold_hz"]})
        return tasks, meta

    def _fold_starts(self) -> dict:
        """{v_ac: fem.frc.rom_fold_starts} of each curve with a bistable band (the fold method's
        offset), computed once: the ROM side of the folds on the map (validation.report.frc's
        rom_checks computes it before the ring-down ends)."""
        from gyroval.fem.fold_direct import FOLD_DIRECT_OFFSET_HZ
        from gyroval.fem.frc import FOLD_OFFSET_HZ, rom_fold_starts
        from gyroval.fem.orbit import RomOrbitFinder

        if getattr(self, "_fold_starts_by_vac", None) is None:
            s = self.settings
            offset = FOLD_DIRECT_OFFSET_HZ if s.fold_method == "direct" else FOLD_OFFSET_HZ
            finder = RomOrbitFinder(self.rom, self.rom_curves)
            self._fold_starts_by_vac = {
                vac: rom_fold_starts(self.rom, vac, offset, rom_orbits=finder)
                for vac, curve in self.rom_curves.items() if s.fold_continuation and len(curve.folds()) >= 2}
        return self._fold_starts_by_vac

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
            fit = fold_from_orbits([r["q_max"] - r["q_min"] for r, _ in ok], [r["mu_max"] for r, _ in ok],
                                           [f / ratio for _, f in ok])
            out.append({"vac_v": pl["vac_v"], "freq_ratio_rom_over_fem": ratio, "band_side": pl["band_side"], "rom_fold_hz": pl["rom_fold_hz"], "rom_fold_q_pp": pl["rom_fold_q_pp"],
                        "rom_fit": pl["rom_fit"], "fem": fit, "orbits_converged": len(ok),
                        "orbits": len(res), "max_residual": max((r["residual"] for r, _ in ok), default=None),
                        "periods": sum(r.get("periods") or 0 for r in res),
                        "probes_fem_hz": [f / ratio for f, _ in pl["probes"]],
                        "fem_multipliers": [r.get("mu_max") for r in res]})
        return out


def fold_metrics(folds: list[dict] | None) -> dict[str, dict]:
    """FEM folds from orbits next to the ROM folds (docs/validation.md, "FEM folds"); numbered by
    increasing ROM fold frequency, as frc.rom_fold<i>_hz. Not recomputed by gyroval regress."""
    m: dict[str, dict] = {}
    by_vac: dict[float, list[dict]] = {}
    for fd in folds or []:
        by_vac.setdefault(fd["vac_v"], []).append(fd)
    for vac, fds in by_vac.items():
        for i, fd in enumerate(sorted(fds, key=lambda d: d["rom_fold_hz"])):
            tag = f"fold{i + 1}"
            fem, rom = fd["fem"], fd["rom_fit"]
            ratio = fd["freq_ratio_rom_over_fem"]
            m[f"frc.fem_{tag}_hz.vac{vac:g}"] = metric(
                fem["freq_hz"], "Hz", "FEM fold frequency: where the FEM orbits' largest |mu| crosses 1, on the "
                "parabola f(q_pp) through the orbits on both sides (compare.fold_from_orbits)")
            m[f"frc.fem_{tag}_minus_rom_fold_hz.vac{vac:g}"] = metric(
                None if fem["freq_hz"] is None else fem["freq_hz"] * ratio - fd["rom_fold_hz"], "Hz",
                "FEM fold at equal detuning (x f_lin,ROM / f_lin,FEM) minus the ROM fold")
            m[f"frc.fem_{tag}_q_pp_rel_diff.vac{vac:g}"] = metric(
                None if fem["q_pp"] is None else fem["q_pp"] / fd["rom_fold_q_pp"] - 1, "1",
                "FEM/ROM - 1 of the q peak-to-peak amplitude at the fold")
            m[f"frc.{tag}_fit_method_error_hz.vac{vac:g}"] = metric(
                None if rom["freq_hz"] is None else rom["freq_hz"] - fd["rom_fold_hz"], "Hz",
                "the same fold fit on ROM orbits at the same probes minus the ROM's continuation fold (the "
                "method's own error)")
            m[f"frc.fem_{tag}_orbits_converged.vac{vac:g}"] = metric(
                fd["orbits_converged"], "count", f"FEM orbits converged of the {fd['orbits']} probing the fold",
                "value")
            m.update(_continuation_fold_metrics(tag, vac, fd.get("continuation")))
    return m


#: (metric suffix, key of the fold dict, unit, definition) of the continuation folds
_CONTINUATION_FOLD = (
    ("hz", "freq_hz", "Hz", "FEM fold frequency on the one-period map: the extremum of the frequency on the branch "
     "parameterised by the slow Floquet direction (fem.fold_direct; setting fold_method 'direct') or the fold "
     "event of a short Newton-Picard continuation (fem.frc.fem_fold; 'continuation')"),
    ("minus_rom_fold_hz", "minus_rom_fold_hz", "Hz", "that fold at equal detuning (x f_lin,ROM / f_lin,FEM) minus "
     "the ROM fold"),
    ("q_pp_rel_diff", "q_pp_rel_diff", "1", "FEM/ROM - 1 of q peak-to-peak at the fold (on the map)"),
    ("mu_max", "mu_max", "1", "largest Floquet multiplier modulus at the fold on the map (1 at a fold)"),
    ("mesh_residual_hz", "mesh_residual_hz", "Hz", "the FEM's mesh error at the fold: first-frequency error of the "
     "mesh x fold frequency"),
    ("integrator_residual_hz", "integrator_residual_hz", "Hz", "residual of the integrator's period correction at "
     "the fold: 2 |R - 1| |f_fold - f_lin,FEM|"),
)


def _continuation_fold_metrics(tag: str, vac: float, c: dict | None) -> dict[str, dict]:
    """The FEM fold located on the one-period map (fem.fold_direct or fem.frc.fem_fold)."""
    if c is None:
        return {}
    m = {f"frc.fem_{tag}_continuation_{suffix}.vac{vac:g}": metric(c.get(key), unit, text)
         for suffix, key, unit, text in _CONTINUATION_FOLD}
    if c.get("method") == "direct":
        m[f"frc.fem_{tag}_continuation_fit_error_hz.vac{vac:g}"] = metric(
            c.get("fit_error_hz"), "Hz", "the direct fold solve's interpolation error: cubic Hermite minus "
            "quadratic vertex of the frequency on the branch through its last two orbits")
        m[f"frc.fem_{tag}_continuation_location_residual_hz.vac{vac:g}"] = metric(
            c.get("location_residual_hz"), "Hz", "the direct fold solve's frequency error from the fold's place "
            "on the branch (good to the multipliers' accuracy 1e-5 / |dmu/ds|): |a| ds^2")
        m[f"frc.fem_{tag}_continuation_q_pp_residual_rel.vac{vac:g}"] = metric(
            c.get("q_pp_residual_rel"), "1", "the direct fold solve's q_pp error from the fold's place on the "
            "branch: |dq_pp/ds| ds / q_pp")
    m[f"frc.fem_{tag}_continuation_periods.vac{vac:g}"] = metric(
        c.get("periods"), "count", "one-period FEM integrations of the fold solve on the map", "cost")
    return m


def render_folds(folds: list[dict]) -> list[str]:
    """FEM folds from orbits next to the ROM folds."""
    if not folds:
        return []
    L = ["", "FEM folds: FEM orbits on both sides of each ROM fold (at equal detuning, 2 frequencies x 2 "
             "branches); the fold is where the largest multiplier crosses 1, on the parabola f(q_pp) through "
             "them. The same fit on ROM orbits gives the method's error.", "",
         "| v_ac (V) | ROM fold (Hz) | FEM fold (Hz) | FEM at equal detuning - ROM (Hz) | parabola vertex (Hz) | "
         "q_pp ROM / FEM | fit on ROM - ROM fold (Hz) | orbits converged | max residual |",
         "|---:|---:|---:|---:|---:|---|---:|---:|---:|"]
    for fd in sorted(folds, key=lambda d: (d["vac_v"], d["rom_fold_hz"])):
        fem, rom = fd["fem"], fd["rom_fit"]
        ff = fem["freq_hz"]
        diff = None if ff is None else ff * fd["freq_ratio_rom_over_fem"] - fd["rom_fold_hz"]
        err = None if rom["freq_hz"] is None else rom["freq_hz"] - fd["rom_fold_hz"]
        L.append(f"| {fd['vac_v']:g} | {fd['rom_fold_hz']:.4f} | {fmt(ff, '.4f')} | {fmt(diff, '+.4f')} | "
                 f"{fmt(fem['vertex_freq_hz'], '.4f')} | {fd['rom_fold_q_pp']:.5f} / {fmt(fem['q_pp'], '.5f')} | "
                 f"{fmt(err, '+.4f')} | {fd['orbits_converged']} / {fd['orbits']} | {fmt(fd['max_residual'], '.1e')} |")
    cont = [fd for fd in sorted(folds, key=lambda d: (d["vac_v"], d["rom_fold_hz"])) if fd.get("continuation")]
    if cont:
        L += ["", "FEM folds on the one-period map: the extremum of the frequency on the branch parameterised by "
                  "the slow Floquet direction (fem.fold_direct, 'direct') or the fold event of a short Newton-Picard "
                  "continuation (fem.frc.fem_fold, 'continuation'), from the stable ROM orbit before each ROM fold, "
                  "with the FEM's own residuals there (mesh: first-frequency error x fold frequency; integrator: 2 |R - 1| "
                  "|f_fold - f_lin,FEM|).", "",
              "| v_ac (V) | ROM fold (Hz) | FEM fold (Hz) | FEM at equal detuning - ROM (Hz) | q_pp FEM/ROM - 1 | "
              "mesh residual (Hz) | integrator residual (Hz) | mu at fold | points | periods | outcome |",
              "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|"]
        for fd in cont:
            c = fd["continuation"]
            L.append(f"| {fd['vac_v']:g} | {fd['rom_fold_hz']:.4f} | {fmt(c.get('freq_hz'), '.4f')} | "
                     f"{fmt(c.get('minus_rom_fold_hz'), '+.4f')} | {fmt(c.get('q_pp_rel_diff'), '+.2e')} | "
                     f"{fmt(c.get('mesh_residual_hz'), '.4f')} | {fmt(c.get('integrator_residual_hz'), '.4f')} | "
                     f"{fmt(c.get('mu_max'), '.7f')} | {c.get('method', 'continuation')} | {c.get('points')} | {c.get('periods')} | {c.get('outcome')} |")
    return L
