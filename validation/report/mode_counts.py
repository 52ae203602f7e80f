"""ROM accuracy against mode count, the report's way (``--modes 1 2 3``): the N-mode ROM for
each N re-scored against one and the same set of FEM results of a report run: the FEM periodic
orbits at the FRC check points (extrema at equal excitation frequency and at equal detuning), the
FEM folds, the FEM statics and eigenfrequencies. The FEM does not depend on N, so it runs once;
only the ROM side is recomputed per N (seconds), by :func:`per_mode` from the results alone, which
is how `gyroval regress` recomputes it from a baseline's stored reference; the metrics
``modes.N<n>.*`` and the table.

Floors (what a ROM-FEM difference cannot resolve): the FEM orbits' own residual
||P(z) - z|| / ||z|| at the check points, the fold fit's own error on ROM orbits
(scoring.folds.fold_from_orbits; the report's frc.fold<i>_fit_method_error_hz) for folds, and the
FEM's mesh residual (first frequencies vs exact) for all. Definitions: docs/validation.md, "ROM
accuracy against mode count".
"""

from __future__ import annotations

import copy

from gyroval.rom.frc import frequency_response, gyroscope_problem
from gyroval.rom.interface import RomModel
from gyroval.rom.model import GyroscopeROM
from gyroval.rom.params import DeviceParams
from gyroval.validation.report.base import fmt
from gyroval.validation.report.linear import rescore_linear
from gyroval.validation.report.statics import rescore_statics
from gyroval.validation.scoring.errors import EXTREMA, SETTLED, max_abs, rel_diff
from gyroval.validation.scoring.metric import metric
from gyroval.validation.scoring.rom_orbits import rescore_orbit_row


def _row(quantity: str, n: int, error, floor=None, **where) -> dict:
    return {"quantity": quantity, "modes": n, **where, "error": error, "floor": floor}


def linear_static_rows(params: DeviceParams, rom: GyroscopeROM, lin: dict, stat: dict) -> list[dict]:
    """Per-N first frequencies (every FEM row of the report's linear section) and statics of
    ``rom`` (the N-mode ROM, through the model protocol: RomModel.of_rom), re-scored as the report
    scores its own (rescore_linear, rescore_statics)."""
    rows, n = [], rom.n_modes
    model, op = RomModel.of_rom(rom), params.operating
    for r in rescore_linear(model, op, copy.deepcopy(lin["rows"])):
        for ax in ("sense", "drive"):
            rows.append(_row(f"linear.{ax}_rel_diff", n, r[f"{ax}_rel_diff"], omega_rad_s=r["omega_rad_s"],
                             v_dc_v=r["v_dc_v"]))
    st = rescore_statics(model, op, copy.deepcopy(stat))
    for r in st["rows"]:
        rows.append(_row("static.sense_deflection_rel_diff", n, r["rel_diff"], v_dc_v=r["v_dc_v"]))
    rows.append(_row("static.pullin_rel_diff", n, st["pullin_rel_diff"]))
    return rows


def _check_rows(rom: GyroscopeROM, checks: list[dict], ratio: float) -> list[dict]:
    """The N-mode ROM at every stable check point whose FEM orbit converged: its orbit (Newton
    from the report ROM's orbit), scored at equal frequency and equal detuning (rescore_orbit_row)."""
    problem = gyroscope_problem(rom)
    out = []
    for c in checks:
        if not (c["rom_stable"] and c["fem_outcome"] in SETTLED):
            continue
        row = {k: c[k] for k in ("vac_v", "freq_hz", "role", "rom_stable", "fem_outcome", "fem_residual", "rom_x0")}
        row |= {f"fem_{k}": c[f"fem_{k}"] for k in EXTREMA}
        out.append(rescore_orbit_row(rom, problem, row, ratio))
    return out


def _rom_folds_hz(frc: dict, vac: float) -> list[float] | None:
    """The report ROM's fold frequencies at ``vac`` from its curves (None: not in ``frc``)."""
    for c in frc.get("curves") or []:
        if c["vac_v"] == vac:
            return sorted(sp["freq_hz"] for sp in c["special_points"] if sp["type"] == "fold")
    return None


def _frc_rows(rom: GyroscopeROM, frc: dict, ratio: float, same_rom: bool) -> list[dict]:
    """The FRC rows of ``rom``; the report's own ROM (``same_rom``) keeps the checks it scored
    (rows with ``abs_freq``: a report's or regress's), others are re-solved (_check_rows)."""
    n, rows = rom.n_modes, []
    settled = [c for c in frc["checks"] if c["rom_stable"] and c["fem_outcome"] in SETTLED]
    scored = same_rom and all("abs_freq" in c for c in settled)
    checks = settled if scored else _check_rows(rom, frc["checks"], ratio)
    for vac in sorted({c["vac_v"] for c in frc["checks"]}):
        at = [c for c in checks if c["vac_v"] == vac]
        res = [c["fem_residual"] for c in at if c.get("fem_residual") is not None]
        for mode in ("abs_freq", "detuning"):
            err = max_abs((c.get(mode) or {}).get("max_rel") for c in at)
            rows.append(_row(f"frc.max_rel_err.{mode}", n, err, max(res, default=None), vac_v=vac))
    by_vac: dict[float, list[dict]] = {}
    for fd in frc.get("folds") or []:
        by_vac.setdefault(fd["vac_v"], []).append(fd)
    for vac, fds in by_vac.items():
        rom_folds = _rom_folds_hz(frc, vac) if same_rom else None
        if rom_folds is None:
            rom_folds = sorted(sp["freq_hz"] for sp in frequency_response(rom, vac).folds())
        for i, fd in enumerate(sorted(fds, key=lambda d: d["rom_fold_hz"])):
            fem_hz = fd["fem"]["freq_hz"]
            rom_hz = rom_folds[i] if i < len(rom_folds) else None
            fit = fd["rom_fit"]["freq_hz"]
            floor = abs(fit / fd["rom_fold_hz"] - 1) if fit is not None else None
            for mode, ref in (("abs_freq", fem_hz), ("detuning", None if fem_hz is None else fem_hz * ratio)):
                rows.append(_row(f"frc.fold{i + 1}_rel_err.{mode}", n, rel_diff(rom_hz, ref), floor, vac_v=vac))
    return rows


def per_mode(params: DeviceParams, modes, lin: dict, stat: dict, frc: dict) -> dict:
    """{"modes": [...], "rows": [...]}: per N, the ROM - FEM relative errors of every quantity of the
    report's linear, static and FRC sections (FEM results in ``lin``, ``stat``, ``frc``; ROM side
    recomputed). Row: quantity, modes, (vac_v | v_dc_v, omega_rad_s), error, floor. The ROM folds
    of N = modes[0] (the report's ROM) come from frc["curves"] where they are there."""
    rows = []
    for n in modes:
        rom = GyroscopeROM(params, n_modes=n)   # its statics, frequencies (protocol) and orbits at the checks
        ratio = RomModel.of_rom(rom).frequencies(params.operating).drive_hz / frc["fem_linear_drive_hz"]
        rows += linear_static_rows(params, rom, lin, stat)
        rows += _frc_rows(rom, frc, ratio, n == modes[0])
    return {"modes": list(modes), "rows": rows}


def metric_name(row: dict) -> str:
    """modes.N<n>.<quantity>[.omega..._vdc... | .vdc... | .vac...]: the report's own names, prefixed."""
    if "omega_rad_s" in row:
        tag = f".omega{row['omega_rad_s']:g}_vdc{row['v_dc_v']:g}"
    elif "v_dc_v" in row:
        tag = f".vdc{row['v_dc_v']:g}"
    elif "vac_v" in row:
        tag = f".vac{row['vac_v']:g}"
    else:
        tag = ""
    return f"modes.N{row['modes']}.{row['quantity']}{tag}"


def mode_metrics(per: dict | None) -> dict[str, dict]:
    """Per-N errors (validation.report.mode_counts.per_mode) as metrics modes.N<n>.<report metric name>."""
    return {metric_name(r): metric(r["error"], "1", f"ROM with {r['modes']} modes per plane / FEM - 1 of "
                                    f"{r['quantity']} (docs/validation.md, ROM accuracy against mode count)", "error")
            for r in (per or {}).get("rows", [])}


def render_modes(per: dict | None) -> list[str]:
    """The ROM-FEM errors per mode count (per_mode: report --modes 1 2 3), one
    row per quantity, one column per N, with the quantity's floor (FEM orbit residual or the fold
    fit's own error) beside them; what the numbers mean is in docs/validation.md."""
    if not per or len(per.get("modes", [])) < 2:
        return []
    modes = list(per["modes"])
    table: dict[str, dict] = {}
    for r in per["rows"]:
        name = metric_name(r).split(".", 2)[2]   # drop "modes.N<n>."
        entry = table.setdefault(name, {"floor": None})
        entry[r["modes"]] = r["error"]
        if r.get("floor") is not None:
            entry["floor"] = r["floor"]
    L = ["", "### ROM accuracy against mode count", "",
         f"Every error above repeated for N = {', '.join(map(str, modes))} modes per plane against the same FEM "
         "results (metrics `modes.N<n>.*`). Where N = 3 stays above the floor, docs/validation.md "
         "(\"FRC check points per N\") says why: the single-mode floor is truncation; near resonance and next "
         "to the folds what remains does not change with N or with the mesh.", "",
         "| quantity | " + " | ".join(f"N = {n}" for n in modes) + " | floor |",
         "|---|" + "---:|" * (len(modes) + 1)]
    for name, e in table.items():
        L.append(f"| {name} | " + " | ".join(fmt(e.get(n), "+.2e") for n in modes) + f" | {fmt(e['floor'], '.1e')} |")
    return L
