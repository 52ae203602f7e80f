"""The folds of the model-form section (validation.report.solid): at the largest v_ac, each ROM
fold beside the beam FEM's (the FRC section's fold continuation, validation.report.folds), the
solid's (fem.solid.folds, started from the ROM's fold orbit at equal detuning) and the
solid-calibrated ROM's, at equal frequency and at equal detuning (each model's fold detuned by its
own linear drive frequency at the bias); the check points that lie past the solid's fold
(``beyond-solid-fold``); their metrics ``solid.fold<i>.*`` and table (docs/validation.md, "Model
form: beam against solid")."""

from __future__ import annotations

from gyroval.validation.report.base import fmt
from gyroval.validation.scoring.errors import SETTLED
from gyroval.validation.scoring.folds import BEYOND_FOLD_MAX_HZ
from gyroval.validation.scoring.metric import metric
from gyroval.validation.tasks.rom import rom_fold

#: the pairs of the section's tables (validation.report.solid): (key, model, reference, what the difference is)
PAIRS = (("truncation", "rom", "beam", "ROM vs beam FEM: truncation (+ beam mesh)"),
         ("model_form", "beam", "solid", "beam FEM vs solid: model form (+ solid mesh)"),
         ("rom_vs_solid", "rom", "solid", "ROM vs solid: truncation + model form"),
         ("calibrated_vs_solid", "calibrated", "solid", "solid-calibrated ROM vs solid: what the calibration leaves"))

#: the models of the fold table, in its column order (the PAIRS' names of validation.report.solid)
MODELS = ("rom", "beam", "solid", "calibrated")


def fold_requests(curve, v_ac_v: float, rom_lin_hz: float, initial) -> list[dict]:
    """Per fold of the ROM curve (rom.frc.FrcCurve at v_ac_v), by increasing frequency: its
    number, frequency, ROM fold state x0, band side (+1: the bistable band lies above) and the
    solid task's request (its fold orbit mapped by ``initial``, at equal detuning from the ROM's
    linear drive frequency ``rom_lin_hz``); none for a curve without a branch (no ROM orbit)."""
    if curve.branch is None:
        return []
    sps = [sp for sp in curve.branch.special_points if sp.type == "fold"]   # curve.folds()' order (rom.frc)
    pairs = sorted(zip(curve.folds(), sps), key=lambda p: p[0]["freq_hz"])
    out = []
    for i, (d, sp) in enumerate(pairs):
        side = (1.0 if i == 0 else -1.0) if len(pairs) == 2 else 0.0   # a bistable band between two folds
        out.append({"index": i + 1, "rom_fold_hz": float(d["freq_hz"]), "rom_x0": [float(v) for v in sp.x0],
                    "band_side": side,
                    "request": {"freq_hz": float(d["freq_hz"]), "v_ac_v": v_ac_v, "initial": initial(sp.x0),
                                "detune_ref_hz": rom_lin_hz}})
    return out


def beam_fold(frc_folds: list[dict], v_ac_v: float, rom_fold_hz: float) -> dict:
    """The beam FEM's fold next to a ROM fold from the FRC section's folds: the fold on the
    one-period map (direct solve or continuation) where it located one, else the orbits' fit; {freq_hz, source}."""
    fd = next((d for d in frc_folds if d["vac_v"] == v_ac_v and abs(d["rom_fold_hz"] - rom_fold_hz) < 1e-6), None)
    if fd is None:
        return {"freq_hz": None, "source": "no beam fold"}
    c = fd.get("continuation") or {}
    if c.get("outcome") == "fold" and c.get("freq_hz") is not None:
        return {"freq_hz": c["freq_hz"], "source": ("direct fold solve (fem.fold_direct)" if c.get("method") == "direct"
                                                    else "Newton-Picard continuation (fem.frc.fem_fold)")}
    return {"freq_hz": (fd.get("fem") or {}).get("freq_hz"), "source": "orbits' fit (scoring.folds.fold_from_orbits)"}


def rom_fold_requests(sol: dict, lin_hz: dict, calibrated: bool) -> list[tuple[str, int, float]]:
    """The ROM folds :func:`score_folds` locates: (model "rom" or "calibrated", index into
    ``sol["folds"]``, start frequency Hz), each from that fold's stored ROM fold state; the
    calibrated ROM's (when ``calibrated``) at equal detuning."""
    out = []
    for i, fd in enumerate(sol.get("folds") or []):
        out.append(("rom", i, fd["rom_fold_hz"]))
        if calibrated and lin_hz.get("calibrated"):
            out.append(("calibrated", i, fd["rom_fold_hz"] * lin_hz["calibrated"] / lin_hz["rom"]))
    return out


def score_folds(sol: dict, rom, cal_rom, lin_hz: dict, located: dict | None = None) -> None:
    """Fill each fold of ``sol["folds"]`` (stored solid and beam folds kept): the ROM's and the
    calibrated ROM's folds by the locator on their flows from the stored ROM fold state (the
    calibrated one at equal detuning; :func:`rom_fold_requests`; ``located``: {(model, index):
    rom_fold result} already found, e.g. as tasks on the pool; the rest located here), every
    model's fold frequency ``hz``, and per PAIRS key model - reference at equal frequency
    (``diff_hz``) and at equal detuning (``detuned_hz``: f_model x f_lin,ref / f_lin,model - f_ref;
    ``lin_hz``: each model's linear drive frequency at the bias)."""
    located = dict(located or {})
    for model, i, f in rom_fold_requests(sol, lin_hz, cal_rom is not None):
        if (model, i) not in located:
            fd = sol["folds"][i]
            located[(model, i)] = rom_fold(rom if model == "rom" else cal_rom, sol["vac_v"], f, fd["rom_x0"])
    for i, fd in enumerate(sol.get("folds") or []):
        fd["rom"] = located[("rom", i)]
        fd["calibrated"] = located.get(("calibrated", i))
        hz = {"rom": fd["rom"]["freq_hz"], "beam": fd["beam"]["freq_hz"], "solid": fd["solid"].get("freq_hz"),
              "calibrated": (fd["calibrated"] or {}).get("freq_hz")}
        fd["hz"] = hz
        fd["rom_shift_hz"] = None if hz["rom"] is None else hz["rom"] - lin_hz["rom"]
        fd["diff_hz"], fd["detuned_hz"] = {}, {}
        for key, a, b, _ in PAIRS:
            ok = hz.get(a) is not None and hz.get(b) is not None
            fd["diff_hz"][key] = hz[a] - hz[b] if ok else None
            fd["detuned_hz"][key] = (hz[a] * lin_hz[b] / lin_hz[a] - hz[b]
                                     if ok and lin_hz.get(a) and lin_hz.get(b) else None)


def name_beyond_solid_fold(sol: dict) -> None:
    """A check point whose solid orbit did not converge at equal frequency and lies past a fold
    of the solid (on the side where the fold's branches end) but not more than
    scoring.folds.BEYOND_FOLD_MAX_HZ outside the ROM's band there (between the two folds: the
    ROM's branch exists, the solid's has ended) has no solid orbit on its branch:
    ``solid_outcome`` "beyond-solid-fold", ``solid_beyond_fold_hz`` how far past (else the
    solid orbit's own outcome); its comparison is the one at equal detuning."""
    for c in sol["checks"]:
        out, past = c["solid"]["outcome"], None
        for fd in sol.get("folds") or [] if out not in SETTLED else []:
            fs, side = fd["solid"].get("freq_hz"), fd["band_side"]
            if fs is None or not side:
                continue
            d = (fs - c["freq_hz"]) * side
            if d > 0 and (c["freq_hz"] - fd["rom_fold_hz"]) * side >= -BEYOND_FOLD_MAX_HZ:
                past = float(d)
        c["solid_outcome"] = "beyond-solid-fold" if past is not None else out
        c["solid_beyond_fold_hz"] = past


def solid_fold_metrics(sol: dict) -> dict[str, dict]:
    """``solid.fold<i>.<model>_hz.vac<v>`` (each model's fold), ``solid.fold<i>.<pair>.<mode>.vac<v>``
    (model - reference in Hz, mode ``equal_freq`` or ``detuning``), the solid locator's periods."""
    m: dict[str, dict] = {}
    vac = sol["vac_v"]
    for fd in sol.get("folds") or []:
        tag = f"solid.fold{fd['index']}"
        for name in MODELS:
            m[f"{tag}.{name}_hz.vac{vac:g}"] = metric(fd["hz"].get(name), "Hz", f"the {name} model's fold frequency "
                                                      f"next to the ROM's fold {fd['index']} at v_ac = {vac:g} V")
        for key, _, _, text in PAIRS:
            m[f"{tag}.{key}.equal_freq.vac{vac:g}"] = metric(fd["diff_hz"][key], "Hz", f"{text}: fold frequency "
                                                             "difference, model - reference", "error")
            m[f"{tag}.{key}.detuning.vac{vac:g}"] = metric(
                fd["detuned_hz"][key], "Hz", f"{text}: fold at equal detuning (model's fold x f_lin,reference / "
                "f_lin,model) minus the reference's fold", "error")
        m[f"{tag}.rom_shift_hz.vac{vac:g}"] = metric(fd.get("rom_shift_hz"), "Hz", "the ROM's fold minus its linear "
                                                     "drive frequency at the bias (the fold's shift from f_lin)")
        m[f"{tag}.solid_mu.vac{vac:g}"] = metric(fd["solid"].get("mu_max"), "1", "the solid's leading real "
                                                 "multiplier at its located fold (forward-difference monodromy)")
        m[f"{tag}.solid_periods.vac{vac:g}"] = metric(fd["solid"].get("periods"), "count",
                                                      "one-period solid integrations of its fold locator", "cost")
    return m


def render_solid_folds(sol: dict) -> list[str]:
    """The fold table: each model's fold and the PAIRS differences at equal frequency / detuning."""
    folds = sol.get("folds") or []
    if not folds:
        return []
    L = ["", f"Folds at v_ac = {sol['vac_v']:g} V (Hz): ROM and calibrated ROM by the fold locator on their "
             "flows, beam FEM by its fold continuation (section 3), solid by its fold locator (fem.solid.folds: "
             "orbit and parametrisation on its one-period map, parabola vertex; started from the ROM's fold orbit "
             "at equal detuning). Differences model - reference, at equal frequency / at equal detuning (each fold "
             "x f_lin,reference / f_lin,model, the linear drive frequencies at the bias: "
             + ", ".join(f"{k} {fmt(v, '.4f')}" for k, v in (sol.get("linear_drive_hz") or {}).items()) + ").", "",
         "| fold | ROM | beam FEM | solid | calibrated ROM | " + " | ".join(t.split(":")[0] for _, _, _, t in PAIRS)
         + " | solid mu | solid periods |",
         "|---:|---:|---:|---:|---:|" + "---:|" * len(PAIRS) + "---:|---:|"]
    for fd in folds:
        hz = fd["hz"]
        diffs = " | ".join(f"{fmt(fd['diff_hz'][k], '+.3f')} / {fmt(fd['detuned_hz'][k], '+.3f')}" for k, *_ in PAIRS)
        L.append(f"| {fd['index']} | {' | '.join(fmt(hz.get(n), '.3f') for n in MODELS)} | {diffs} | "
                 f"{fmt(fd['solid'].get('mu_max'), '.6f')} | {fd['solid'].get('periods')} |")
    return L
