"""The report's ROM side recomputed against the FEM reference stored in a baseline (no FEM run):
what `gyroval regress --baseline FILE` compares with the baseline (docs/validation.md,
"Regression")."""

from __future__ import annotations

import copy

from gyroval.rom.frc import gyroscope_problem
from gyroval.rom.interface import RomModel
from gyroval.rom.model import GyroscopeROM
from gyroval.rom.params import DeviceParams
from gyroval.validation.report.linear import rescore_linear
from gyroval.validation.report.metrics import build_metrics
from gyroval.validation.report.metrics_file import report_settings
from gyroval.validation.report.solid import rescore_solid
from gyroval.validation.report.statics import rescore_statics
from gyroval.validation.scoring.rom_orbits import rescore_orbit_row


def rom_metrics_against_baseline(baseline: dict, params: DeviceParams | None = None,
                                 rom: GyroscopeROM | None = None) -> dict:
    """Recompute the ROM side of the baseline's metrics against its stored FEM reference (the ROM
    with the baseline's ``modes``[0] modes per plane, and the per-N errors for all its ``modes``)."""
    params = params or DeviceParams.from_dict(baseline["device"])
    modes = list(baseline.get("modes") or [1])
    rom = rom or GyroscopeROM(params, n_modes=modes[0])
    model, op = RomModel.of_rom(rom), params.operating   # its statics and frequencies: the protocol's
    ref = copy.deepcopy(baseline["reference"])
    lin = ref["linear"]
    rescore_linear(model, op, lin["rows"])
    stat = rescore_statics(model, op, ref["static"])
    ratio = model.frequencies(op).drive_hz / ref["fem_linear_drive_hz"]
    problem = gyroscope_problem(rom)
    # the current ROM's orbit at each point, from the stored orbit (where it lost one, its metrics go missing)
    checks = [rescore_orbit_row(rom, problem, row, ratio) for row in ref["frc_checks"]]
    frc = {"curves": [], "checks": checks, "fem_linear_drive_hz": ref["fem_linear_drive_hz"],
           "folds": ref.get("fem_folds") or [], "modes": modes}
    settings = report_settings(baseline["settings"])
    # the --rate section's metrics are the stored ones (not recomputed here: `regress --metrics` guards them)
    return build_metrics(params, settings, lin, stat, {**ref["mesh"], "rows": []}, frc, {}, rate=ref.get("rate"),
                         solid=rescore_solid(params, model, ref.get("solid"), checks))
