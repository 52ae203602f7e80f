"""Every ROM and FEM call of `gyroval envelope` (docs/validation.md, "Envelope"): per grid
point and mode count N, the ROM values (a cached task), the FEM tasks they need, and the
relative errors ROM against FEM. The rest of the envelope (grid, scheduling, outputs) only
passes these dicts around. Statics and linear frequencies come from the model protocol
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
from gyroval.validation.tasks.fem import beam_initial, orbit_task
from gyroval.validation.tasks.task import Task, task_result
from gyroval.validation.scoring.errors import rel_diff
from gyroval.validation.scoring.folds import FOLD_PROBE_OFFSETS_HZ, fold_probes, fold_vertex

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
FEM = "gyroval.validation.tasks.fem"


def fem_static_tasks(device: dict, n_elements: int) -> list[Task]:
    """FEM eigen frequencies (Omega = 0) and static deflection at the device's V_DC."""
    dev0 = DeviceParams.from_dict(device).replace(omega_rad_s=0.0, v_ac_v=0.0).to_dict()
    return [Task(f"{FEM}:fem_modes", {"device": dev0, "n_elements": n_elements}, f"FEM modes V_DC={device['v_dc_v']:g}"),
            Task(f"{FEM}:fem_static", {"device": dev0, "n_elements": n_elements}, f"FEM static V_DC={device['v_dc_v']:g}")]


def fem_pullin_task(device: dict, n_elements: int) -> Task:
    dev0 = DeviceParams.from_dict(device).replace(omega_rad_s=0.0, v_ac_v=0.0, v_dc_v=10.0).to_dict()
    return Task(f"{FEM}:fem_pullin", {"device": dev0, "n_elements": n_elements}, "FEM pull-in")


def freq_ratio(rom_statics: dict, fem_modes: dict) -> float | None:
    """f_lin,ROM / f_lin,FEM of the drive axis at Omega = 0 about V_DC (equal detuning = f x ratio)."""
    f = fem_modes.get("drive_hz")
    return rom_statics["drive_hz"] / f if f and rom_statics.get("drive_hz") else None


#: the FEM period map's noise as q_pp (/ g) x relative residual: the relative residual's floor
#: grows as 1 / amplitude (the map's noise is absolute in the state); full-Newton orbits at
#: 8 elements, 600 steps stalled at 1.5-3.3e-8 at q_pp 2.9e-3 g and converged to 6-9e-9 at
#: 4.2e-3 g (0.89 V, 0.05 / 0.072 V), ~0.4-1e-10 g; twice that
ORBIT_NOISE_G = 2e-10


def orbit_tol_for(tol: float, q_pp: float) -> float:
    """The orbit tolerance of a probe of amplitude ``q_pp`` (/ g): ``tol``, raised to the map's
    noise floor :data:`ORBIT_NOISE_G` / q_pp for small orbits (q_pp < 0.02 g at tol 1e-8; the
    orbit's error there, residual / (1 - |mu|), stays ~1e-5 relative or below)."""
    return max(float(tol), ORBIT_NOISE_G / q_pp) if q_pp > 0 else float(tol)


def fem_orbit_tasks(device: dict, rom_ref: dict, ratio: float, n_elements: int, steps_per_period: int,
                    tol: float, max_periods: int) -> list[Task]:
    """FEM periodic orbits at the probes of ``rom_ref`` (the ROM with the most modes), at equal
    detuning (f_ROM / ratio), each started from its ROM orbit mapped onto the beam (all its modes:
    tasks.fem.beam_initial); Floquet multipliers only at the probes whose label is compared
    (``check_label``: the others serve the peak and fold fits, which use none)."""
    params = DeviceParams.from_dict(device)
    k = GyroscopeROM(params).kappa_s
    tasks = []
    for pr in rom_ref.get("probes") or []:
        if not pr.get("fem", True):   # a flat fold's probe: no FEM orbit (its fold: fem_fold_task)
            continue
        f = pr["freq_hz"] / ratio
        tasks.append(orbit_task(device, f, params.v_ac_v, n_elements, beam_initial(pr["x"], k), steps_per_period,
                                orbit_tol_for(tol, pr["q_pp"]),
                                max_periods, f"orbit V_DC={params.v_dc_v:g} v_ac={params.v_ac_v:g} f={f:.3f} {pr['role']}",
                                multipliers=pr.get("check_label", True)))
    return tasks


#: the envelope's FEM fold continuations' corrector tolerance: at a flat fold the start (|mu| ~
#: 0.992) amplifies the modified-Newton map's noise past fem.frc.NEWTON_TOL 3e-8 (its corrector
#: then diverges and the run repeats on the full-Newton map, ~3.4x the CPU per period). At
#: 35.6 V / 0.05 V at 1e-7: the fold within 4.3e-5 Hz and q_pp within 6e-7 of the full-Newton
#: run at 3e-8, 490 periods and 53 s CPU against 525 and 181 s
FOLD_NEWTON_TOL = 1e-7


def fem_fold_task(device: dict, probe: dict, rom_fold: dict, ratio: float, n_elements: int,
                  steps_per_period: int) -> Task:
    """The FEM fold by a short Newton-Picard continuation (tasks.fem.fem_fold, as the report's)
    from the reference ROM's stable orbit ``probe`` next to ``rom_fold``, at equal detuning."""
    params = DeviceParams.from_dict(device)
    f = probe["freq_hz"] / ratio
    return Task(f"{FEM}:fem_fold", {"device": device, "v_ac_v": params.v_ac_v, "start_freq_hz": f,
                                    "initial": beam_initial(probe["x"], GyroscopeROM(params).kappa_s),
                                    "band_side": 1 if probe["freq_hz"] > rom_fold["freq_hz"] else -1,
                                    "n_elements": n_elements, "steps_per_period": steps_per_period,
                                    "newton_tol": FOLD_NEWTON_TOL},
                f"FEM fold continuation V_DC={params.v_dc_v:g} v_ac={params.v_ac_v:g} from f={f:.3f} {probe['role']}")


def fem_probes(rom_ref: dict) -> list[dict]:
    """The reference ROM's probes at which FEM orbits are run (fem_orbit_tasks), in order."""
    return [pr for pr in rom_ref.get("probes") or [] if pr.get("fem", True)]


def _start_probe(rom_ref: dict, role: str, fold: dict, orbits_by_probe: dict) -> dict | None:
    """The stable-side probe of ``role`` farthest into the band whose FEM orbit converged (any
    when none did or none ran): the start of :func:`fem_fold_task`."""
    side = [(pr, orbits_by_probe.get(id(pr), {})) for pr in rom_ref.get("probes") or []
            if pr["role"] == role and pr["rom_stable"]]
    if not side:
        return None
    good = [t for t in side if t[1].get("outcome") == "converged"] or side
    return max(good, key=lambda t: abs(t[0]["freq_hz"] - fold["freq_hz"]))[0]


def flat_fold_starts(rom_ref: dict) -> list[tuple[str, dict, dict]]:
    """The flat folds of ``rom_ref`` (probes marked ``fem`` False: FLAT_FOLD_SEP), each (role, the
    start probe, the ROM fold): known before any FEM orbit, so their continuations run beside the
    orbits."""
    out = []
    for j, fd in enumerate(rom_ref.get("folds") or [] if rom_ref.get("bistable") else []):
        role = f"fold{j + 1}"
        if any(pr["role"] == role and not pr.get("fem", True) for pr in rom_ref.get("probes") or []):
            pr = _start_probe(rom_ref, role, fd, {})
            if pr is not None:
                out.append((role, pr, fd))
    return out


def fold_fallbacks(rom_ref: dict, orbits: list[dict]) -> list[tuple[str, dict, dict]]:
    """The folds of a bistable reference whose fit from the FEM orbits at its probes is undefined
    (fewer than 3 distinct converged orbits, e.g. the inner probes past the FEM fold or both
    starts on one orbit, or a vertex outside them): per fold (role, the stable-side probe farthest
    into the band whose FEM orbit converged, else the farthest, the ROM fold), the start of
    :func:`fem_fold_task`; flat folds (flat_fold_starts) are not repeated. [] without folds."""
    if not rom_ref.get("bistable") or rom_ref.get("outcome", "ok") != "ok":
        return []
    fem = _fem_peak_and_folds(rom_ref, orbits)
    run = dict(zip(map(id, fem_probes(rom_ref)), orbits))
    flat = {r for r, _, _ in flat_fold_starts(rom_ref)}
    out = []
    for j, fd in enumerate(rom_ref.get("folds") or []):
        role = f"fold{j + 1}"
        if role in flat or fem["folds"].get(role, {}).get("freq_hz") is not None:
            continue
        pr = _start_probe(rom_ref, role, fd, run)
        if pr is not None:
            out.append((role, pr, fd))
    return out


#: two FEM orbits at one probe frequency this close in q_pp (relative) are one orbit: the
#: unstable-side start has landed on the stable orbit (its label is not that branch's). Orbits
#: converged to 1e-8 agree to ~1e-7 (35.6 V / 0.05 V: 5.5e-8); the branches of a fold that is
#: not flat are >= ~4e-3 apart at its innermost probe
SAME_ORBIT_RTOL = 1e-5


def _distinct(pairs: list[tuple[dict, dict]]) -> list[tuple[dict, dict]]:
    """``pairs`` (probe, converged FEM orbit) without an unstable-side probe whose orbit is the
    stable-side probe's at the same frequency and role."""
    keep = []
    for pr, o in pairs:
        twin = [o2 for pr2, o2 in pairs if pr2 is not pr and pr2["role"] == pr["role"] and pr2["rom_stable"]
                and not pr["rom_stable"] and pr2["freq_hz"] == pr["freq_hz"]]
        q = o["q_max"] - o["q_min"]
        if any(abs((o2["q_max"] - o2["q_min"]) - q) <= SAME_ORBIT_RTOL * abs(q) for o2 in twin):
            continue
        keep.append((pr, o))
    return keep


# --- errors ------------------------------------------------------------------------------
def _fem_peak_and_folds(rom_ref: dict, orbits: list[dict], fem_folds: dict | None = None) -> dict:
    """FEM peak amplitudes and fold frequencies (FEM Hz) from its orbits at the reference ROM's
    probes; a fold whose fit is undefined from ``fem_folds`` {role: tasks.fem.fem_fold result}
    when given (fold_fallbacks)."""
    pairs = _distinct([(pr, o) for pr, o in zip(fem_probes(rom_ref), orbits) if o.get("outcome") == "converged"])
    amp = {pr_o[0]["role"]: [] for pr_o in pairs}
    out = {"folds": {}, "agree": [pr["rom_stable"] == (o["mu_max"] < 1.0) for pr, o in pairs
                                  if o.get("mu_max") is not None and pr.get("check_label", True)],
           "converged": len(pairs), "orbits": len(orbits),
           "pull_in": any(o.get("outcome") == "pull-in" for o in orbits)}
    for pr, o in pairs:
        amp[pr["role"]].append((o["freq_hz"], o["q_max"] - o["q_min"], o["p_max"] - o["p_min"], o["mu_max"]))
    if not rom_ref.get("bistable"):
        f, q, p, _ = zip(*amp["peak"]) if len(amp.get("peak", [])) == 3 else ((), (), (), ())
        out["q_pp"], out["p_pp"] = peak_from_orbits(f, q, p)
        return out
    for role in dict.fromkeys([*amp, *(fem_folds or {})]):
        f, q, p, _ = zip(*amp[role]) if amp.get(role) else ((), (), (), ())
        j, rom_folds = int(role[4:]) - 1, rom_ref.get("folds") or []
        # a reference without its folds (an older baseline): the fold is missing, never a number
        fold = corrected_fold(q, f, [pr for pr, _ in pairs if pr["role"] == role], rom_folds[j]) \
            if j < len(rom_folds) and len(q) >= 3 else None
        if fold is not None:
            out["folds"][role] = {**fold, "p_pp": at_fold(q, p, fold["q_pp"]), "source": "orbits"}
            continue
        cont = (fem_folds or {}).get(role) or {}
        if cont.get("outcome") == "fold":   # the FEM's own fold (its continuation's fold event)
            out["folds"][role] = {"freq_hz": cont["freq_hz"], "q_pp": cont["q_pp"], "p_pp": cont.get("p_pp"),
                                  "source": "continuation"}
        else:
            out["folds"][role] = {"freq_hz": None, "q_pp": None, "p_pp": None, "source": None}
    return out


def corrected_fold(q_pp, freq_hz, rom_probes: list[dict], rom_fold: dict) -> dict | None:
    """The FEM fold from its orbits at one fold's probes: the vertex of f(q_pp)
    (fold_vertex), corrected by the same fit's own error on the reference ROM's orbits at
    the same probes (its continuation fold ``rom_fold`` minus its vertex: the two curves have the
    same shape to ~1e-3, so the fit's cubic-term error, up to 8e-4 in q_pp and 0.04 Hz in narrow
    bands, cancels to first order). None where either fit is undefined."""
    fem = fold_vertex(q_pp, freq_hz)
    rom = fold_vertex([pr["q_pp"] for pr in rom_probes], [pr["freq_hz"] for pr in rom_probes])
    if fem is None or rom is None:
        return None
    return {"freq_hz": fem["freq_hz"] + (rom_fold["freq_hz"] - rom["freq_hz"]),
            "q_pp": fem["q_pp"] + (rom_fold["q_pp"] - rom["q_pp"])}


def point_errors(rom: dict, rom_ref: dict, fem_modes: dict, fem_static: dict, fem_pullin_v: float | None,
                 orbits: list[dict], v_dc_v: float, fem_folds: dict | None = None) -> dict:
    """Relative errors ROM (``rom``, N modes) against FEM at one point (docs/validation.md,
    "Envelope"): name -> ROM/FEM - 1 (None where undefined or the FEM result is missing)."""
    s = rom["statics"]
    e = {"sense_freq": rel_diff(s.get("sense_hz"), fem_modes.get("sense_hz")),
         "drive_freq": rel_diff(s.get("drive_hz"), fem_modes.get("drive_hz")),
         "static_deflection": rel_diff(s.get("sense_deflection_m"), fem_static.get("sense_deflection_m"))
         if v_dc_v > 0 else None,
         "pullin_margin": rel_diff(1 - v_dc_v / s["pullin_v"], 1 - v_dc_v / fem_pullin_v) if fem_pullin_v else None}
    fem = _fem_peak_and_folds(rom_ref, orbits, fem_folds)
    ratio = freq_ratio(s, fem_modes)
    if rom["bistable"]:
        top = max(range(len(rom["folds"])), key=lambda i: rom["folds"][i]["q_pp"])
        ftop = fem["folds"].get(f"fold{top + 1}", {}) if rom["peak"].get("at", "fold") == "fold" else {}
        e["peak_drive_amplitude"] = rel_diff(rom["peak"]["q_pp"], ftop.get("q_pp"))
        e["peak_sense_amplitude"] = rel_diff(rom["peak"]["p_pp"], ftop.get("p_pp"))
        for i, fd in enumerate(rom["folds"]):
            f_fem = fem["folds"].get(f"fold{i + 1}", {}).get("freq_hz")
            shift = fd["freq_hz"] - s["drive_hz_at_omega"]
            e[f"fold{i + 1}_freq"] = (None if f_fem is None or ratio is None
                                      else float((fd["freq_hz"] - f_fem * ratio) / shift))
    else:
        e["peak_drive_amplitude"] = rel_diff(rom["peak"]["q_pp"], fem.get("q_pp"))
        e["peak_sense_amplitude"] = rel_diff(rom["peak"]["p_pp"], fem.get("p_pp"))
    e["stability"] = (1.0 - sum(fem["agree"]) / len(fem["agree"])) if fem["agree"] else None
    # undefined (not missing) at V_DC = 0: no static deflection, and the force (v_ac cos)^2 has no
    # component at the excitation frequency, so the FRC has no resonance peak in its range (and no
    # FEM orbits whose stability could be compared)
    undefined = ["static_deflection", *FRC_ERRORS, "stability"] if v_dc_v == 0 else []
    if rom["peak"].get("at") in NO_PEAK:   # the response has no resonance peak (validation.envelope.capture)
        undefined += [k for k in FRC_ERRORS if k not in undefined]
    return {"errors": e, "undefined": undefined, "fem_orbits_converged": fem["converged"], "fem_orbits": fem["orbits"],
            "fem_pull_in": fem["pull_in"], "fold_sources": {r: fd.get("source") for r, fd in fem["folds"].items()}}
