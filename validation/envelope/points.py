"""The ROM side of `gyroval envelope`'s points (docs/validation.md, "Envelope"): per grid
point and mode count N, the ROM values (a cached task) and the probes the FEM is run at
(validation.envelope.fem_points: the FEM tasks and the errors ROM against FEM). The rest of
the envelope (grid, scheduling, outputs) only passes these dicts around. Statics and linear frequencies come from the model protocol
(validation.models.model_for; the FEM's in validation.tasks.fem), the FRC, folds, cusp and
the probe orbits from the ROM's continuation (gyroval.rom.frc).

Quantities (SI; amplitudes are peak-to-peak / g):
* linear frequencies (sense, drive) about the static state under V_DC at Omega = 0 (FEM: eigen);
* static CoM deflection (sense) and static pull-in margin 1 - V_DC / V_pi;
* FRC peak drive (q) and sense (p) amplitude: without folds the vertex of the parabola through
  three orbits at the ROM peak and +-h (h = f / (40 Q), the same fit for ROM and FEM); with
  folds the amplitudes at the larger-amplitude fold;
* fold frequencies, as the fold's detuning from the linear drive resonance (FEM folds from FEM
  orbits on both sides of each ROM fold: fold_probes, and the fit's vertex corrected by
  its error on the reference ROM, corrected_fold);
* stability labels of the FEM orbits (largest |mu| < 1) against the ROM orbits they were
  started from (the probes of the ROM with the most modes of the run, the reference ROM).
"""

from __future__ import annotations

import math

import numpy as np

from gyroval.rom.continuation import Shooting, periodic_orbit
from gyroval.rom.frc import NoFoldError, fold_map, gyroscope_problem
from gyroval.rom.model import GyroscopeROM
from gyroval.rom.params import DeviceParams
from gyroval.rom.simulate import orbit_extrema

from gyroval.validation.envelope.capture import SAME_FOLD_RTOL, SPANS, all_folds, captured_frc
from gyroval.validation.models import model_for
from gyroval.validation.tasks.task import task_result
from gyroval.validation.scoring.folds import FOLD_PROBE_OFFSETS_HZ, fold_probes

#: half-spacing of the peak probes as a fraction of f / Q (a Lorentzian peak's parabola fit
#: error at x = h / half-width = 0.05 is ~1e-6 relative)
PEAK_PROBE_FRACTION = 1.0 / 40.0
#: error names of a point (docs/validation.md, "Envelope")
STATIC_ERRORS = ("sense_freq", "drive_freq", "static_deflection", "pullin_margin")
FRC_ERRORS = ("peak_drive_amplitude", "peak_sense_amplitude")
#: peak classes (validation.envelope.capture) where the FRC has no resonance peak: peak errors undefined
NO_PEAK = ("stability-loss", "gap-limit")


def _shooting(rom: GyroscopeROM) -> Shooting | None:
    # as rom.frc.start_orbit: fixed-step RK8 for N > 1 (adaptive shooting with the higher modes is slow)
    return None if rom.n_modes == 1 else Shooting(nseg=10, method="rk8", nsteps=12 * rom.n_modes)


def _orbit(rom: GyroscopeROM, problem, freq_hz: float, v_ac: float, guess) -> dict | None:
    """The ROM orbit at ``freq_hz`` by Newton from ``guess``: state, extrema (peak-to-peak / g)."""
    par = rom.par(freq_hz, v_ac)
    try:
        x = periodic_orbit(problem, par, x_guess=np.asarray(guess), shooting=_shooting(rom))
    except (RuntimeError, FloatingPointError):
        return None
    e = orbit_extrema(rom, x, par)
    return {"freq_hz": float(freq_hz), "x": [float(v) for v in x], "q_pp": e["q_max"] - e["q_min"],
            "p_pp": e["p_max"] - e["p_min"]}


def peak_from_orbits(freq_hz, q_pp, p_pp) -> tuple[float | None, float | None]:
    """(q, p) peak-to-peak at the vertex of the parabola q_pp(f) through the orbits, p from the
    parabola p_pp(f) at the same frequency; (None, None) unless q's parabola opens downward with
    its vertex inside the probes' span (no resonance peak there)."""
    f, q, p = (np.asarray(v, float) for v in (freq_hz, q_pp, p_pp))
    if f.size < 3 or not (np.all(np.isfinite(q)) and np.all(np.isfinite(p))):
        return None, None
    x = f - f.mean()
    c2, c1, c0 = np.polyfit(x, q, 2)
    xv = -c1 / (2 * c2) if c2 < 0 else math.inf
    if not x.min() <= xv <= x.max():
        return None, None
    return float(np.polyval([c2, c1, c0], xv)), float(np.polyval(np.polyfit(x, p, 2), xv))


def at_fold(q_pp, p_pp, q_star: float | None) -> float | None:
    """p peak-to-peak at the fold amplitude ``q_star`` (least-squares parabola p(q) through the orbits)."""
    if q_star is None or len(q_pp) < 3:
        return None
    c = np.polyfit(np.asarray(q_pp) - q_star, np.asarray(p_pp), 2)
    return float(c[-1])


def _statics_values(params: DeviceParams, n_modes: int) -> dict:
    """The ROM's statics at the point, its linear frequencies at Omega = 0 and at the point's
    Omega (drive), through the model protocol."""
    model, op = model_for("rom", params.device, n_modes=n_modes), params.operating
    st = model.statics(op)
    out = {"pullin_v": st.pullin_voltage_v, "has_equilibrium": st.has_equilibrium}
    if not st.has_equilibrium:
        return out
    f0 = model.frequencies(op.replace(omega_rad_s=0.0))
    out.update(sense_deflection_m=st.sense_deflection_m, sense_hz=f0.sense_hz, drive_hz=f0.drive_hz,
               drive_hz_at_omega=model.frequencies(op).drive_hz)
    return out


def _peak_probes(rom, problem, curve, v_ac: float, i: int | None = None) -> list[dict]:
    """ROM orbits at f_c and f_c +- h, f_c the vertex of the parabola through the curve's point
    ``i`` (default: its largest q amplitude) and its neighbours; [] when that point ends the curve."""
    f, q = curve.array("freq_hz"), curve.array("q_max") - curve.array("q_min")
    i = int(np.argmax(q)) if i is None else int(i)
    if i == 0 or i == len(q) - 1:
        return []
    c2, c1, _ = np.polyfit(f[i - 1:i + 2] - f[i], q[i - 1:i + 2], 2)
    centre = f[i] - c1 / (2 * c2) if c2 < 0 else f[i]
    h = f[i] * PEAK_PROBE_FRACTION / rom.params.quality_factor
    out = []
    for j, fp in enumerate(centre + h * np.array([-1.0, 0.0, 1.0])):
        o = _orbit(rom, problem, fp, v_ac, curve.branch.x0[i])
        if o is not None:   # the label is compared at the centre (its neighbours, 4 Hz away, carry the same)
            out.append({**o, "role": "peak", "rom_stable": bool(curve.points[i].stable), "check_label": j == 1})
    return out


#: fold probes, Hz into the ROM's band: the report's two (FOLD_PROBE_OFFSETS_HZ) and one
#: further out, so that a FEM fold shifted past the inner probe is still bracketed by converged
#: orbits (at V_DC = 30 V the inner FEM orbits sat at |mu| = 0.99998 and did not converge)
FOLD_OFFSETS_HZ = (*FOLD_PROBE_OFFSETS_HZ, 1.2)
#: stability labels are compared at the probes this far into the band or further (a probe 0.2 Hz
#: inside the ROM's band is outside the FEM's once the folds differ by 0.2 Hz, ~3e-4 of the detuning)
LABEL_MIN_OFFSET_HZ = 0.6


#: a fold whose two ROM branches at its outermost probe differ by less than this (relative q_pp)
#: is *flat*: the ROM orbit started on the beam is farther from its FEM orbit than the FEM's two
#: branches are apart, so the FEM orbits at fixed frequency land on one branch or none (on the
#: default map every fold below 8.9e-3 lost orbits, every fold above 1.05e-2 converged all 6).
#: Its probes are marked ``fem`` False: the FEM locates that fold by its own continuation
#: (fem_fold_task), and its labels are not compared
FLAT_FOLD_SEP = 1e-2


def is_flat_fold(stable: dict | None, unstable: dict | None) -> bool:
    """A fold is flat (:data:`FLAT_FOLD_SEP`) from its ROM orbits (``q_pp``) at its outermost
    probe on the two branches; False without both."""
    if not (stable and unstable):
        return False
    return abs(stable["q_pp"] - unstable["q_pp"]) < FLAT_FOLD_SEP * max(stable["q_pp"], unstable["q_pp"])


def _fold_probes(rom, problem, curves, v_ac: float) -> list[dict]:
    """ROM orbits on both sides of each fold of ``curves`` (fold_probes; stable side first; a
    fold seen by two sweeps, or matched to two stability changes, probed once: its first),
    labelled by side; a side whose Newton solve lands on the other side's orbit is dropped; a
    flat fold's probes (:data:`FLAT_FOLD_SEP`) marked ``fem`` False."""
    f = sorted(sp["freq_hz"] for sp in all_folds(curves))
    width = f[-1] - f[0] if len(f) > 1 else math.inf
    scale = min(1.0, width / (3 * FOLD_OFFSETS_HZ[-1]))  # a narrow band (near the cusp): offsets scaled
    offsets = tuple(o * scale for o in FOLD_OFFSETS_HZ)
    found = []
    for c in curves:
        for fp in fold_probes(c, offsets):
            if all(abs(fp["fold"]["freq_hz"] - g["fold"]["freq_hz"]) > SAME_FOLD_RTOL * g["fold"]["freq_hz"]
                   for g in found):
                found.append(fp)
    out = []
    for fp in found:
        j = min(range(len(f)), key=lambda i: abs(f[i] - fp["fold"]["freq_hz"]))   # its index in the sorted folds
        rows = []
        for off, (fq, guesses) in zip(offsets, fp["probes"]):
            pair = [_orbit(rom, problem, fq, v_ac, g) for g in guesses]
            if all(pair) and abs(pair[0]["q_pp"] - pair[1]["q_pp"]) <= 1e-6 * pair[0]["q_pp"]:
                pair[1] = None
            rows.append((off, pair))
        flat = is_flat_fold(*(rows[-1][1] if rows else (None, None)))
        for off, pair in rows:
            for stable, o in zip((True, False), pair):
                if o is not None:
                    out.append({**o, "role": f"fold{j + 1}", "rom_stable": stable,
                                "check_label": off >= LABEL_MIN_OFFSET_HZ * scale and not flat,
                                **({"fem": False} if flat else {})})
    return out


#: stability-loss probes: the curve points this many steps before (<= 0) and past (> 0) the last
#: stable point of a branch that ends in a bifurcation (a period doubling: a real multiplier
#: through -1) before any fold or maximum (validation.envelope.capture.classify), "past" the
#: side of its unstable neighbour along the curve
LOSS_PROBE_STEPS = (-1, 0, 1, 2)
#: a loss probe's label is compared where the ROM's leading multiplier modulus is at least this
#: far from 1 (the FEM's differs from the ROM's by ~1e-3 at these points: docs/validation.md,
#: "Envelope findings")
LOSS_LABEL_MARGIN = 1e-2


def _loss_probes(rom, problem, curve, v_ac: float, k: int) -> list[dict]:
    """ROM orbits at the curve points :data:`LOSS_PROBE_STEPS` from its last stable point ``k``
    (role "loss"; past it: toward its unstable neighbour), labelled stable or not by the ROM's
    continuation; those a step does not reach (the curve's ends) are left out."""
    pts = curve.points
    side = 1 if k + 1 < len(pts) and not pts[k + 1].stable else -1
    out = []
    for j in (k + side * d for d in LOSS_PROBE_STEPS):
        if not 0 <= j < len(pts):
            continue
        pt = curve.points[j]
        o = _orbit(rom, problem, float(pt.freq_hz), v_ac, curve.branch.x0[j])
        if o is not None:
            mu = max((abs(complex(*m)) for m in pt.multipliers), default=1.0)
            out.append({**o, "role": "loss", "rom_stable": bool(pt.stable),
                        "check_label": abs(mu - 1.0) >= LOSS_LABEL_MARGIN})
    return out


@task_result(nullable=("statics.*", "peak.*", "folds.*", "message", "frc.reason"),
             required={"ok": ("statics", "probes")})
def rom_point(device: dict, n_modes: int, probes: bool, frc_max_span: float = SPANS[-1]) -> dict:
    """The ROM at one grid point (device's V_DC, v_ac, Omega) with ``n_modes`` per plane: statics,
    Omega = 0 linear frequencies, FRC peak and folds; with ``probes`` also the orbits at which the
    FEM is checked (their start states for tasks.fem.fem_orbit). The FRC is continued until its
    peak and folds are captured, to detunings of at most ``frc_max_span`` (envelope.capture). Outcomes: ok, no-equilibrium,
    dynamic-pull-in (no orbit within the gap, or the FRC reaches the gap limit)."""
    params = DeviceParams.from_dict(device)
    statics = _statics_values(params, n_modes)
    if not statics["has_equilibrium"]:
        return {"outcome": "no-equilibrium", "statics": statics, "message": "no static equilibrium at V_DC"}
    rom = GyroscopeROM(params, n_modes=n_modes)
    # V_DC = 0: no resonance peak to capture (the force (v_ac cos)^2 has no component at the excitation)
    frc = captured_frc(rom, params.v_ac_v, extend=params.v_dc_v > 0, max_span=frc_max_span)
    curve = frc["curves"][0]
    if frc["peak"] is None:
        return {"outcome": "dynamic-pull-in", "statics": statics, "message": frc["stop_reason"]}
    problem = gyroscope_problem(rom)
    folds, pk = frc["folds"], frc["peak"]
    peak = {"q_pp": None, "p_pp": None, "at": pk["at"], "reason": pk["reason"]}
    peak_probes = []
    if pk["at"] == "fold":
        top = max(folds, key=lambda sp: sp["q_max"] - sp["q_min"])
        peak.update(q_pp=top["q_max"] - top["q_min"], p_pp=top["p_max"] - top["p_min"])
    elif pk["at"] == "vertex":
        c = frc["curves"][pk["curve"]]
        peak_probes = _peak_probes(rom, problem, c, params.v_ac_v, pk["index"])
        peak["q_pp"], peak["p_pp"] = peak_from_orbits(*([o[k] for o in peak_probes] for k in ("freq_hz", "q_pp", "p_pp")))
        if peak["q_pp"] is None:
            peak["reason"] = "no parabola vertex inside the peak probes"
    plan = []
    if probes:
        if folds:
            plan = _fold_probes(rom, problem, frc["curves"], params.v_ac_v)
        elif pk["at"] == "stability-loss" and pk["index"] is not None:   # the labels on both sides of it
            plan = _loss_probes(rom, problem, frc["curves"][pk["curve"]], params.v_ac_v, pk["index"])
        else:
            plan = peak_probes
    return {"outcome": "ok", "statics": statics, "peak": peak, "bistable": bool(folds),
            "folds": [{"freq_hz": sp["freq_hz"], "q_pp": sp["q_max"] - sp["q_min"]} for sp in folds],
            "probes": plan, "message": frc["stop_reason"],
            "frc": {"window_hz": list(frc["window_hz"]), "spans": list(frc["spans"]), "sweeps": len(frc["curves"]),
                    "peak_at": pk["at"], "reason": pk["reason"], "first_window_folds": frc["first_window_folds"]}}


@task_result(nullable=("cusp_v_ac_v", "message"))
def rom_cusp(device: dict, n_modes: int, start_v_ac: list[float]) -> dict:
    """The cusp of the fold map in (f, v_ac) at the device's V_DC: below it the FRC has no fold.
    ``start_v_ac``: drives whose ±3 % FRC folds (the grid's, from its ROM points), lowest first
    (nearest the cusp). From the first, the folds are continued down in v_ac (the cusp is the
    bistable region's lowest drive, so nothing above the start is continued); a fold map that
    finds no cusp inside the FRC's window tries the next start; none: cusp null, the reasons in
    ``message``."""
    rom = GyroscopeROM(DeviceParams.from_dict(device), n_modes=n_modes)
    msg = []
    for v in start_v_ac:
        try:
            # rom.frc's 40 collocation intervals: at capture.NTST = 20 the N = 3 cusp at 21.4 V moves by 6e-3
            fm = fold_map(rom, "v_ac", start_v=v, bounds_v=(0.0, v))
        except NoFoldError as exc:
            msg.append(str(exc))
            continue
        if fm.cusp is not None:
            return {"outcome": "ok", "cusp_v_ac_v": fm.cusp["v_ac_v"], "message": None}
        msg.append(f"fold map from {v:g} V found no cusp")
    return {"outcome": "ok", "cusp_v_ac_v": None, "message": "; ".join(msg)[:500] or None}


def cusp_starts(rom_points: dict) -> list[float]:
    """The start drives of :func:`rom_cusp` at one V_DC from ``rom_points`` {v_ac: rom_point result}
    (one N): those whose ±3 % FRC folds, lowest first."""
    return sorted(v for v, r in rom_points.items()
                  if r.get("outcome") == "ok" and (r.get("frc") or {}).get("first_window_folds", 0) > 0)


#: the cusp of a V_DC where no grid FRC folds inside ±3 % (V_DC = 0 among them: the force
#: (v_ac cos)^2 has no component at the excitation, no resonance): no fold map to start
NO_CUSP_START = {"outcome": "ok", "cusp_v_ac_v": None,
                 "message": "no FRC of the grid at this V_DC folds inside ±3 %: no fold map to start"}


# --- FEM tasks ---------------------------------------------------------------------------
