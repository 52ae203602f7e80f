"""The FEM side of `gyroval envelope`'s points (docs/validation.md, "Envelope"): the FEM tasks
a point's ROM values call for (statics, modes, pull-in, probe orbits at equal detuning, fold
continuations) and the relative errors ROM against FEM (point_errors). The ROM side, and the
definitions of the quantities, are in validation.envelope.points."""

from __future__ import annotations

from gyroval.rom.model import GyroscopeROM
from gyroval.rom.params import DeviceParams

from gyroval.validation.envelope.points import FRC_ERRORS, NO_PEAK, at_fold, peak_from_orbits
from gyroval.validation.scoring.errors import rel_diff
from gyroval.validation.scoring.folds import fold_vertex
from gyroval.validation.tasks.fem import beam_initial, orbit_task
from gyroval.validation.tasks.task import Task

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
