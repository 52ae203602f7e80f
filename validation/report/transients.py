"""The plain FEM transients of the report's FRC section, the independent check of its orbits: at
one stable point per branch of the bistable band and the middle of the unstable branch, a FEM
transient from the ROM orbit (at the unstable point moved along its unstable Floquet direction),
which must end on the FEM orbit or leave it at the rate of the FEM multiplier; their tasks,
checks, metrics (``frc.transient*``, ``frc.unstable_*``) and table (docs/validation.md, "Plain
transients")."""

from __future__ import annotations

import math

import numpy as np

from gyroval.rom.unstable_start import unstable_start
from gyroval.validation.report.base import ReportBase, fmt
from gyroval.validation.report.linear import FEM_TASKS
from gyroval.validation.scoring.errors import (EXTREMA, LEFT_REL, departure_periods, extrema_errors, max_abs,
                                               settled_branch, unstable_departure)
from gyroval.validation.scoring.metric import metric
from gyroval.validation.tasks.task import Task

#: check-point roles that also get a plain FEM transient (the independent check of the orbits):
#: one stable point per branch of the bistable band and the middle of the unstable branch
TRANSIENT_ROLES = ("bistable-lower", "bistable-upper", "unstable")

#: a transient "ends on the orbit" within this relative distance (docs/validation.md)
ON_ORBIT_REL = 1e-4


class TransientSection(ReportBase):
    """The plain transients' tasks and checks (a mixin of the FRC section)."""

    def _transient_task(self, vac: float, cp, label: str) -> Task:
        s = self.settings
        lo, hi = self.check_periods(cp, max(3e-4, abs(self.transient_start(vac, cp)[1])))
        return Task(f"{FEM_TASKS}:fem_transient",
                    {"device": self._device_at(v_ac_v=vac), "freq_hz": cp.freq_hz, "v_ac_v": vac,
                     "n_elements": s.elements, "initial": self._beam_initial(self.transient_start(vac, cp)[0]),
                     "max_periods": hi,
                     "steps_per_period": s.steps_per_period, "steady_rtol": s.steady_rtol, "min_periods": lo,
                     # a stable point's transient ends on its orbit: its slowest contraction is that orbit's
                     # largest multiplier modulus, the ROM's with half its distance to 1 as the margin
                     **({"contraction": 1.0 - (1.0 - cp.multiplier) / 2} if cp.stable and cp.multiplier < 1 else {})},
                    label)

    def _transient_check(self, row: dict, curve, cp, r: dict, task: Task) -> None:
        """The plain transient at a check point against the orbit: a stable one must settle on it;
        from an unstable one it leaves at the rate of the FEM multiplier (docs/validation.md)."""
        t = {"outcome": r.get("outcome"), "periods": r.get("periods"), "wall_s": r.get("wall_s"),
             "max_periods": task.inputs["max_periods"], **{k: r.get(k) for k in EXTREMA},
             "start_q_pp_rel": self.transient_start(row["vac_v"], cp)[1]}
        orbit = {k: row[f"fem_{k}"] for k in EXTREMA}
        t["branch"] = settled_branch(curve, cp.freq_hz, r)
        if cp.stable and row["fem_outcome"] == "converged" and all(v is not None for v in orbit.values()):
            t["vs_orbit"] = extrema_errors(r, orbit)
        row["transient"] = t
        if not cp.stable:
            row["departure_periods_rom"] = departure_periods(cp.multiplier)
            # the stable components' slowest decay: the ROM orbit's largest multiplier modulus below 1
            r_s = max((m for m in (math.hypot(*z) for z in row["rom_multipliers"]) if m < 1.0), default=None)
            # the saturation term's reference: the orbit's amplitude, not the (kicked) start's; the
            # ROM orbit's, the deviation's own reference (docs/validation.md: the FEM orbit's reads 0.3 % high)
            rom_pp = cp.rom["q_max"] - cp.rom["q_min"]
            dep = unstable_departure(r.get("history_q_pp") or [], rom_pp, cp.multiplier, r.get("outcome"),
                                     t["branch"], curve, cp.freq_hz, r_s, orbit_q_pp=rom_pp)
            if dep["verdict"].startswith("leaving toward"):
                t["branch"] = f"toward {dep['toward']}"
            mu = row["fem_multiplier"]
            dep["fem_multiplier"] = mu
            dep["growth_vs_fem_rel_diff"] = ((dep["growth_per_period"] - 1) / (mu - 1) - 1
                                             if dep["growth_per_period"] and mu and mu > 1 else None)
            row["departure"] = dep

    def transient_start(self, vac: float, cp) -> tuple[np.ndarray, float]:
        """(ROM state, relative q amplitude change) the plain transient at ``cp`` starts from:
        the ROM orbit; at an unstable point with ``unstable_kick_rel`` > 0 that orbit moved along
        its unstable Floquet direction so that the q amplitude is unstable_kick_rel larger
        (rom.unstable_start; the orbit itself, change 0, when it has no real multiplier > 1)."""
        kick = self.settings.unstable_kick_rel
        key, starts = (float(vac), float(cp.freq_hz)), self.__dict__.setdefault("_transient_starts", {})
        if key in starts:
            return starts[key]
        if cp.stable or kick <= 0.0:
            return np.asarray(cp.x0, dtype=float), 0.0
        try:
            st = unstable_start(self.rom, cp.freq_hz, vac, cp.x0, kick)
            starts[key] = (st.state, st.q_pp_rel)
        except ValueError:
            starts[key] = (np.asarray(cp.x0, dtype=float), 0.0)
        return starts[key]

    def check_periods(self, cp, start_rel: float = 3e-4) -> tuple[int, int]:
        """(min, max) periods of the FEM run at check point ``cp``. Stable: (20, max_periods).
        Unstable: at least unstable_min_periods; as long as the ROM's multiplier needs to leave
        (departure_periods to 2 LEFT_REL, the top of the growth fit's window) or, with
        unstable_settle, to leave and settle (departure_periods to 0.3, +500), if that fits in
        unstable_max_periods. ``start_rel``: the start's deviation along the unstable direction
        (the FEM-ROM mismatch, 3e-4, or the kick of transient_start when larger)."""
        s = self.settings
        if cp.stable:
            return 20, s.max_periods
        lo = min(s.unstable_min_periods, s.max_periods)
        start = start_rel
        need = (departure_periods(cp.multiplier, start_rel=start) + 500 if s.unstable_settle
                else departure_periods(cp.multiplier, start_rel=start, end_rel=2 * LEFT_REL))
        return lo, (max(lo, int(math.ceil(need))) if need <= s.unstable_max_periods else s.max_periods)


def transient_metrics(vac: float, rows: list[dict]) -> dict[str, dict]:
    """The plain transients at a few check points against the FEM orbits."""
    m: dict[str, dict] = {}
    tr = [r for r in rows if r.get("transient") and r["rom_stable"]]
    if tr:
        m[f"frc.transient_vs_orbit_max_rel.vac{vac:g}"] = metric(
            max_abs(((r["transient"].get("vs_orbit") or {}).get("max_rel")) for r in tr), "1",
            "largest |transient - FEM orbit| / orbit scale of the extrema at the stable points with a plain "
            "transient (its last period; not recomputed by gyroval regress)", "error")
        m[f"frc.transients_on_orbit.vac{vac:g}"] = metric(
            sum(((r["transient"].get("vs_orbit") or {}).get("max_rel") or 1.0) <= ON_ORBIT_REL for r in tr), "count",
            f"stable points whose plain transient ended within {ON_ORBIT_REL:g} of the orbit scale of the FEM orbit "
            "(FEM-ROM differences are ~1e-4 .. 1e-3)", "count")
    unst = [r for r in rows if not r["rom_stable"] and r.get("departure")]
    if unst:
        m[f"frc.unstable_starts_left.vac{vac:g}"] = metric(
            sum(r["departure"]["verdict"].startswith(("left to", "leaving toward")) for r in unst), "count",
            f"FEM runs started on unstable ROM orbits that left them (q amplitude {LEFT_REL:g} away, toward "
            "the stable branch on that side; settled there with --unstable-settle)", "count")
    for r in unst:
        if r["role"] == "unstable" and r["departure"]["growth_per_period"]:
            m[f"frc.unstable_growth_rel_diff.vac{vac:g}"] = metric(
                (r["departure"]["growth_per_period"] - 1) / (r["rom_multiplier"] - 1) - 1, "1",
                "FEM growth rate per period of the departure from the mid-branch unstable ROM orbit "
                "relative to the ROM's (mu - 1), minus 1 (not recomputed by gyroval regress)")
            m[f"frc.unstable_growth_vs_fem_multiplier_rel_diff.vac{vac:g}"] = metric(
                r["departure"].get("growth_vs_fem_rel_diff"), "1",
                "the same growth rate relative to the FEM orbit's (mu_FEM - 1), minus 1 (not recomputed by "
                "gyroval regress)")
    return m


def render_transients(checks: list[dict]) -> list[str]:
    """The plain transients (the independent check of the orbits)."""
    tr = [r for r in checks if r.get("transient")]
    if not tr:
        return []
    kicks = sorted({r["transient"]["start_q_pp_rel"] for r in tr if r["transient"].get("start_q_pp_rel")})
    note = "".join(f" (an unstable one starts on the ROM orbit moved along its unstable Floquet direction, "
                   f"q amplitude {k:+.1e})" for k in kicks)
    L = ["", "Plain FEM transients from the ROM orbit (independent check): a stable one must settle on the FEM "
             f"orbit; from an unstable one the departure grows per period at the FEM multiplier{note}.", "",
         "| v_ac (V) | f (Hz) | role | outcome | periods (max) | branch | max rel diff to orbit | "
         "growth / FEM mu / ROM mu | verdict |", "|---:|---:|---|---|---:|---|---:|---|---|"]
    for r in tr:
        t, dep = r["transient"], r.get("departure") or {}
        vs = (t.get("vs_orbit") or {}).get("max_rel")
        growth = (f"{fmt(dep.get('growth_per_period'), '.5f')} / {fmt(dep.get('fem_multiplier'), '.5f')} / "
                  f"{fmt(r['rom_multiplier'], '.5f')}") if dep else "-"
        L.append(f"| {r['vac_v']:g} | {r['freq_hz']:.3f} | {r['role']} | {t['outcome']} | {t['periods']} "
                 f"({t['max_periods']}) | {t['branch']} | {fmt(vs, '.2e')} | {growth} | {dep.get('verdict', '-')} |")
    return L
