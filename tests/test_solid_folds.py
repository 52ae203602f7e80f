"""The solid's fold locator (fem.solid.folds, SolidProtocolModel.fold) on the coarse solid (5 um,
p = 2, no grading, 2 + 2 modes, 300 steps per period) at 1 V, 10 V, 100 rad/s, started from the
ROM's fold orbit mapped onto the solid at equal detuning."""

from __future__ import annotations

import numpy as np
import pytest

from gyroval.fem.states import RomState
from gyroval.rom.device import Device, OperatingPoint

OP = OperatingPoint(10.0, v_ac_v=1.0, omega_rad_s=100.0)


def test_the_locator_on_the_roms_flow_is_the_roms_continuation_fold():
    """A second method, on the ROM: the locator on the ROM's one-period flow (DOP853, rtol 1e-12;
    validation.report.solid_folds.rom_fold), started from each fold orbit of the ROM's FRC
    0.5 Hz off its fold, lands on the fold event of the ROM's pseudo-arclength continuation
    (rom.frc, collocation) to 2e-3 Hz: the two discretisations of the same orbits differ by
    ~1e-8 relative in the fold (0.3 mHz), the vertex settles to 1e-4 Hz."""
    from gyroval.rom.frc import FrcOptions, frequency_response
    from gyroval.rom.model import GyroscopeROM
    from gyroval.validation.report.solid_folds import rom_fold

    rom = GyroscopeROM.of(Device(), OP)
    curve = frequency_response(rom, OP.v_ac_v, FrcOptions())
    sps = [sp for sp in curve.branch.special_points if sp.type == "fold"]
    assert len(sps) == 2
    for d, sp in zip(curve.folds(), sps):
        res = rom_fold(rom, OP.v_ac_v, d["freq_hz"] + 0.5, sp.x0)
        assert res["outcome"] == "fold", res["message"]
        assert res["freq_hz"] == pytest.approx(d["freq_hz"], abs=2e-3)
        # the flow's extrema are the largest of 65 samples per period: low by up to 1 - cos(pi/64) = 1.2e-3
        assert res["q_pp"] == pytest.approx(d["q_max"] - d["q_min"], rel=2e-3)


@pytest.fixture(scope="module")
def coarse(tmp_path_factory):
    pytest.importorskip("ngsolve")
    from gyroval.fem.solid.protocol_model import SolidProtocolModel
    from gyroval.fem.solid.settings import SolidSettings

    model = SolidProtocolModel(Device(), SolidSettings(mesh_size_m=5e-6, order=2, grading_levels=0, solid_modes=2),
                               steps_per_period=300, cache_dir=tmp_path_factory.mktemp("basis"))
    model.basis  # noqa: B018
    return model


@pytest.fixture(scope="module")
def upper_fold(coarse):
    """(the ROM's upper fold frequency, the drive ratio f_ROM / f_solid, the solid's SolidFold)."""
    from gyroval.rom.frc import FrcOptions, frequency_response
    from gyroval.rom.interface import RomModel
    from gyroval.rom.model import GyroscopeROM

    rom = GyroscopeROM.of(coarse.device, OP)
    curve = frequency_response(rom, OP.v_ac_v, FrcOptions())
    sp = max((s for s in curve.branch.special_points if s.type == "fold"), key=lambda s: s.par)
    f_rom = max(d["freq_hz"] for d in curve.folds())
    ratio = RomModel(coarse.device).frequencies(OP).drive_hz / coarse.frequencies(OP).drive_hz
    rs = RomState.from_rom(sp.x0, rom.kappa_s)
    fold = coarse.fold(OP, f_rom / ratio, RomState(rs.p, rs.q, rs.dp_dt, rs.dq_dt))
    return f_rom, ratio, fold


def test_the_fold_is_where_the_leading_multiplier_reaches_one(upper_fold):
    """The located fold's orbit has a real multiplier 1 (a fold of the map): on the map's own
    forward-difference monodromy there, |mu - 1| <= 1e-4 (the products' accuracy ~1e-5, and the
    solve nearest to the vertex lies within c (s - s*)^2 of it). The vertex settled to 1e-4 Hz,
    every solve of the bordered system reached its 1e-10 residual, in <= 80 periods (two dozen
    Newton periods and 2 x 13 for the start Jacobian and the check: "tens of periods")."""
    _, _, fold = upper_fold
    assert fold.outcome == "fold", fold.message
    assert abs(fold.mu - 1.0) <= 1e-4
    assert fold.vertex_change_hz <= 1e-4
    assert max(p[2] for p in fold.points) <= 1e-10
    assert fold.periods <= 80


@pytest.mark.slow
def test_the_fold_is_the_vertex_of_orbits_on_both_branches(coarse, upper_fold):
    """Slow (~2 min on loaded cores: six orbit solves): a second method. Periodic orbits at fixed frequency (the
    orbit solver, not the bordered system) 0.2, 0.4 and 0.6 Hz into the bistable band on the
    stable and the unstable branch, each from the ROM's orbit of that branch at equal detuning;
    the turning point of the parabola f(q_pp) through the six (validation.scoring.folds.
    fold_vertex) equals the located fold to 0.03 Hz (the same fit on ROM orbits at these offsets
    is within 0.02 Hz of the ROM's continuation fold: the fit's own error) and its q_pp to 1e-2."""
    from gyroval.validation.scoring.folds import fold_vertex

    _, _, fold = upper_fold
    amp, freq = [], []
    for off in (0.2, 0.4, 0.6):
        f = fold.freq_hz - off
        for start in ("rom-lower", "rom-unstable"):
            o = coarse.periodic_orbit(OP, f, start, tol=1e-9, max_periods=80, end_state=False)
            assert o.outcome.value == "converged", (f, start, o.message)
            amp.append(o.q_max - o.q_min)
            freq.append(f)
    v = fold_vertex(amp, freq)
    assert v is not None
    assert v["freq_hz"] == pytest.approx(fold.freq_hz, abs=0.03)
    assert v["q_pp"] == pytest.approx(fold.q_pp, rel=1e-2)
