"""validation/ reaches the models' analyses only through the model protocol  (item 3:
"the CLI's --model switch and the report call the protocol, never a model-specific branch").

An AST scan of every module of gyroval.validation: each name it imports from gyroval.rom or
gyroval.fem must be in ALLOWED, which says why it is not one of the analyses the protocol
covers (statics, linear frequencies / eigen modes / ring-down, transients, periodic orbits).
The factory validation/models.py alone builds the models. A new direct call of an analysis
(e.g. ``from gyroval.fem import modes``) fails here until it goes through model_for.
"""

from __future__ import annotations

import ast
import importlib
from pathlib import Path

import pytest

import gyroval.validation

VALIDATION = Path(gyroval.validation.__path__[0])
FACTORY = "models.py"

#: the analyses the protocol (gyroval.rom.interface.Model) covers, by the module defining them
PROTOCOL_ANALYSES = {
    "gyroval.rom.statics": ("static_equilibrium", "static_equilibrium_at"),
    "gyroval.rom.frequencies": ("linear_frequencies",),
    "gyroval.rom.simulate": ("simulate_steady", "simulate_par", "frequency_sweep"),
    "gyroval.rom.orbit": ("rom_periodic_orbit",),
    "gyroval.fem.statics": ("static_equilibrium", "static_pullin"),
    "gyroval.fem.eigen": ("modes",),
    "gyroval.fem.ringdown": ("ringdown",),
    "gyroval.fem.transient": ("simulate",),
    "gyroval.fem.orbit": ("periodic_orbit", "solve_fem_orbit"),
    "gyroval.fem.period_map": ("FemPeriodMap",),
}

_TYPES = "a parameter, state or result type, a constant or an error class: no analysis"
_CONT = "the ROM's continuation (FRC, folds, the shooting corrector on its points), not a protocol analysis"
#: (module, name) -> why validation/ may import it
ALLOWED = {
    **{("gyroval.rom.errors", n): _TYPES for n in ("EXIT_FAILURE", "EXIT_INTERRUPTED", "EXIT_USAGE",
                                                   "NumericalFailure", "UsageError")},
    **{("gyroval.rom.params", n): _TYPES for n in ("DeviceParams", "default_params", "load_params")},
    ("gyroval.rom.device", "Device"): _TYPES,
    ("gyroval.rom.device", "OperatingPoint"): _TYPES,
    ("gyroval.rom.interface", "Model"): "the protocol itself",
    ("gyroval.rom.interface", "Frequencies"): _TYPES,
    ("gyroval.rom.interface", "RomModel"): "the protocol's ROM (RomModel.of_rom: regress and mode_frc put it over their own GyroscopeROM)",
    ("gyroval.rom.model", "GyroscopeROM"): "the ROM's equations: the continuation's problem, units (kappa), coefficients",
    ("gyroval.rom.model", "MAX_MODES"): _TYPES,
    ("gyroval.rom.simulate", "SimulationOptions"): _TYPES,
    ("gyroval.rom.unstable_start", "unstable_start"): "the start of the unstable check point's transient: the ROM orbit "
                                                      "moved along its unstable Floquet direction (continuation post-processing)",
    ("gyroval.rom.simulate", "orbit_extrema"): "extrema of a given ROM orbit state (post-processing of the continuation's x)",
    **{("gyroval.rom.frc", n): _CONT for n in ("FrcOptions", "NoFoldError", "default_range_hz", "fold_map",
                                               "frequency_response", "gyroscope_problem")},
    ("gyroval.rom.continuation", "Shooting"): _CONT,
    ("gyroval.rom.continuation", "periodic_orbit"): _CONT,
    ("gyroval.rom.continuation", "chord_orbit"): _CONT + " (the chord corrector of the report's and regress's ROM orbits)",
    ("gyroval.rom.continuation.newton_krylov", "flow_period_map"): _CONT + " (the multipliers of its orbits)",
    ("gyroval.rom.continuation.newton_krylov", "floquet_multipliers_arnoldi"): _CONT + " (the multipliers of its orbits)",
    ("gyroval.rom.modes", "first_frequencies_hz"): "the clamped beam's closed-form frequencies: the independent reference",
    ("gyroval.rom.modes", "sense_plane"): "the beam's closed form (mode study's exact deflection)",
    ("gyroval.rom.modes", "static_flexibility"): "the beam's closed form (mode study's exact deflection)",
    ("gyroval.rom.statics", "beam_pullin_voltage_v"): "closed-form pull-in of the exact beam: the independent reference",
    **{("gyroval.rom.rate", n): "the rate response: a continuation in Omega (rom.rate)"
       for n in ("RateOptions", "RateResponse", "line_through_zero", "rate_response")},
    ("gyroval.rom.tune", "tune"): "the mode-matching bias search (rom.tune), a study over biases",
    ("gyroval.rom.tune", "biases"): "the mode-matching bias search (rom.tune), a study over biases",
    ("gyroval.rom.tune", "frequencies_at"): "the mode-matching bias search (rom.tune), a study over biases",
    ("gyroval.rom.tune", "matching_bias"): "the mode-matching bias search (rom.tune), a study over biases",
    ("gyroval.fem", "FemState"): _TYPES,
    ("gyroval.fem", "RomState"): _TYPES,
    ("gyroval.fem.states", "RomState"): _TYPES,
    ("gyroval.fem.settings", "Quiet"): "exudyn's console output switch",
    ("gyroval.fem.settings", "STEPS_PER_PERIOD"): _TYPES,
    ("gyroval.fem.settings", "integrator_frequency_ratio"): "a closed form of the integrator's period error",
    ("gyroval.fem.orbit", "ORBIT_TOL"): _TYPES,
    ("gyroval.fem.orbit", "ORBIT_MAX_PERIODS"): _TYPES,
    ("gyroval.fem.orbit", "RomOrbitFinder"): "ROM orbits on its FRC (continuation) as the FEM orbits' starts",
    **{("gyroval.fem.convergence", n): "the mesh study: many meshes and formulations, not one model's analysis"
       for n in ("FORMULATIONS", "rates", "run_study")},
    ("gyroval.fem.fold_convergence", "fold_rates"): "the FEM fold's mesh study (continuation over meshes)",
    ("gyroval.fem.fold_convergence", "fold_study"): "the FEM fold's mesh study (continuation over meshes)",
    ("gyroval.fem.frc", "fem_fold"): "the FEM's fold continuation (Newton-Picard), not a protocol analysis",
    ("gyroval.fem.frc", "fem_frequency_response"): "the FEM's FRC continuation, not a protocol analysis",
    ("gyroval.fem.frc", "rom_fold_starts"): "the fold continuation's ROM starts",
    ("gyroval.fem.frc", "FOLD_OFFSET_HZ"): "the fold continuation's start offset (a setting of the report's plan)",
    ("gyroval.fem.fold_direct", "fem_fold_direct"): "the FEM's direct fold solve on its one-period map, not a "
                                                    "protocol analysis",
    ("gyroval.fem.fold_direct", "FOLD_DIRECT_OFFSET_HZ"): "the direct fold solve's start offset (a setting of the "
                                                          "report's plan)",
    ("gyroval.fem.solid.folds", "locate_fold"): "the fold locator (bordered Newton on a one-period map) run on the "
                                                "ROMs' flows in the model-form section: a continuation tool",
    ("gyroval.fem.statics", "PULLIN_RTOL"): _TYPES,
    ("gyroval.rom.continuation.newton_krylov", "RITZ_TOL"): _TYPES,
    ("gyroval.fem.solid", "_ngsolve"): "the optional extra's presence check (a one-line error naming it)",
    ("gyroval.fem.solid.basis_cache", "default_cache_dir"): "the basis cache's default folder (a path)",
    ("gyroval.fem.solid.settings", "SolidSettings"): _TYPES,
    ("gyroval.rom.calibration", "Calibration"): _TYPES,
    ("gyroval.rom.calibration", "calibrated_rom"): "the solid-calibrated ROM's parameters (rom.calibration: a fit "
                                                   "to a reference's frequencies); its analyses run through the protocol",
}

#: not through the protocol yet, and why (each entry is a known gap, reported, not a reason)
PENDING: dict = {}  # every analysis of validation/ goes through the protocol


def imports_of(source: str) -> list[tuple[str, str]]:
    """(module, name) of every import of gyroval.rom / gyroval.fem in ``source`` (name '' for
    ``import gyroval.fem.x``)."""
    out = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module \
                and node.module.split(".")[:2] in (["gyroval", "rom"], ["gyroval", "fem"]):
            out += [(node.module, a.name) for a in node.names]
        elif isinstance(node, ast.Import):
            out += [(a.name, "") for a in node.names if a.name.split(".")[:2] in (["gyroval", "rom"], ["gyroval", "fem"])]
    return out


def _analysis_objects() -> dict[int, str]:
    objs = {}
    for mod, names in PROTOCOL_ANALYSES.items():
        m = importlib.import_module(mod)
        for n in names:
            objs[id(getattr(m, n))] = f"{mod}.{n}"
    return objs


def test_protocol_analyses_exist():
    # the deny list names real objects (a renamed analysis would otherwise pass unnoticed)
    assert len(_analysis_objects()) == sum(len(v) for v in PROTOCOL_ANALYSES.values())


def test_no_allowed_name_is_a_protocol_analysis():
    # an allowed import must not be an analysis under another name (re-export or alias)
    analyses = _analysis_objects()
    bad = [f"{m}:{n} is {analyses[id(getattr(importlib.import_module(m), n))]}"
           for m, n in ALLOWED if id(getattr(importlib.import_module(m), n)) in analyses]
    assert not bad, bad


def test_validation_reaches_the_models_only_through_the_protocol():
    files = sorted(p for p in VALIDATION.rglob("*.py") if p.name != FACTORY)
    assert len(files) > 30  # the scan sees the package (not an empty directory)
    unexplained = []
    for path in files:
        for mod, name in imports_of(path.read_text()):
            if (mod, name) not in ALLOWED and (path.name, mod, name) not in PENDING:
                unexplained.append(f"{path.relative_to(VALIDATION)}: from {mod} import {name or '(module)'}")
    assert not unexplained, ("imports of analyses outside the model protocol (use validation.models.model_for), "
                             "or add the name with its reason to ALLOWED:\n" + "\n".join(unexplained))


def test_pending_entries_are_still_there():
    # a gap closed must leave PENDING (the list says what is not yet done, nothing more)
    present = {(p.name, m, n) for p in VALIDATION.rglob("*.py") for m, n in imports_of(p.read_text())}
    assert set(PENDING) <= present, set(PENDING) - present


@pytest.mark.parametrize("line", ["from gyroval.fem import modes", "from gyroval.rom.statics import static_equilibrium",
                                  "import gyroval.fem.transient", "from gyroval.fem.orbit import periodic_orbit"])
def test_the_scan_catches_a_direct_analysis_import(line):
    # the scan can fail: each of these lines, in a validation module, is reported
    assert all(imp not in ALLOWED for imp in imports_of(line)) and imports_of(line)
