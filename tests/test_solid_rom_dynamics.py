"""Dynamics of the reduced solid in exudyn (fem/solid/body.py, period_map.py, dynamics.py,
protocol_model.py; docs/solid-model.md): modal damping gives every reduced mode the device's
Q, the one-period map restarts exactly, a small-drive periodic orbit equals the harmonic
response of the reduced linearisation, and the protocol's results carry the beam model's keys."""

import math

import numpy as np
import pytest

from gyroval.rom.device import Device, OperatingPoint
from gyroval.fem.solid.settings import SolidSettings

ngs = pytest.importorskip("ngsolve")

from gyroval.fem.solid.body import SolidBody, modal_damping  # noqa: E402
from gyroval.fem.solid.dynamics import orbit, start_vector  # noqa: E402
from gyroval.fem.solid.geometry import PATCHES  # noqa: E402
from gyroval.fem.solid.protocol_model import SolidProtocolModel  # noqa: E402

DEVICE = Device()
SETTINGS = SolidSettings(mesh_size_m=5e-6, order=2, grading_levels=0, solid_modes=2)


@pytest.fixture(scope="module")
def model():
    m = SolidProtocolModel(DEVICE, SETTINGS, steps_per_period=300)
    m.basis  # noqa: B018  build once
    return m


def test_modal_damping_gives_every_mode_q(model):
    """(S2): the damped reduced system's eigenvalues -sigma +- i w_d have Q = w_n / (2 sigma)
    = 200 for every mode to round-off (1e-9), and exudyn's linearised damping of the body at
    Omega = 0 is that matrix (1e-12)."""
    import exudyn as exu

    b = model.basis
    d = modal_damping(b.stiffness, b.mass, DEVICE.quality_factor)
    n = b.size
    a = np.block([[np.zeros((n, n)), np.eye(n)], [-np.linalg.solve(b.mass, b.stiffness), -np.linalg.solve(b.mass, d)]])
    lam = np.linalg.eigvals(a)
    lam = lam[lam.imag > 0]
    q = np.abs(lam) / (-2 * lam.real)
    np.testing.assert_allclose(q, DEVICE.quality_factor, rtol=1e-9)
    body = SolidBody(b, PATCHES, DEVICE.gap_m, DEVICE.permittivity_f_m, DEVICE.quality_factor, 0.0, 0.0, 0.0,
                     electrostatics=False)
    _, _, dx = (np.asarray(x) for x in body.mbs.ComputeLinearizedSystem(exu.SimulationSettings()))
    s = slice(body.modal_index, body.modal_index + n)
    np.testing.assert_allclose(dx[s, s], body.damping_model, rtol=0, atol=1e-12 * np.abs(body.damping_model).max())


def test_period_map_restart_equals_a_continuous_run(model):
    """Two one-period evaluations from z equal one continuous two-period exudyn run from z
    (the beam map's restart rule, fem.period_map): 1e-9 of each block (Newton tolerance)."""
    from gyroval.fem.solid.dynamics import SolidState

    op = OperatingPoint(10.0, v_ac_v=1.0)
    fmap = model._map(op, 34700.0)
    z0 = start_vector(fmap, SolidState(tuple(np.full(fmap.n, 1e-8)), tuple(np.zeros(fmap.n))))
    z2 = fmap(fmap(z0).state).state
    fmap._set_start(*fmap.unpack(z0))
    ti = fmap.settings.timeIntegration
    ti.numberOfSteps, ti.endTime = 2 * fmap.steps_per_period, 2 * fmap.steps_per_period * fmap.h
    fmap.solver.SolveSystem(fmap.body.mbs, fmap.settings)
    sd, sl = fmap.body.mbs.systemData, fmap._sl
    zc = fmap.restart_vector(np.array(sd.GetODE2Coordinates())[sl], np.array(sd.GetODE2Coordinates_t())[sl],
                             np.array(sd.GetODE2Coordinates_tt())[sl], np.array(fmap.solver.GetAAlgorithmic())[sl])
    n = fmap.n
    for k in range(3):
        blk = slice(k * n, (k + 1) * n)
        assert np.linalg.norm(zc[blk] - z2[blk]) <= 1e-9 * np.linalg.norm(z2[blk])


def _stepwise_record(fmap, z):
    """One period of fmap from z with a Python post-step that records the observed channels
    (p, q, CoM y, z, patch extreme points; / g) at the start and after every step: (k, channels)."""
    rows = []

    def post(mbs, t):
        rows.append(np.array(mbs.systemData.GetODE2Coordinates())[fmap._sl] @ fmap._observe_t)
        return True

    fmap.body.mbs.SetPostStepUserFunction(post)
    fmap(z)
    fmap.body.mbs.SetPostStepUserFunction(0)
    return np.array(rows)


def test_period_extrema_and_pull_in_come_from_every_step(model):
    """The map reads the steps from an exudyn sensor after the period (no Python per step): its
    extrema equal those of a per-step Python record of the same period (the start and all 300
    steps; 1e-14 of the channel's range), and a period that drives the sense electrode past
    DYNAMIC_PULLIN_FRACTION of the gap ends as 'pull-in' with the extrema of the steps up to the
    first one at or beyond it, as if the run had stopped there."""
    from gyroval.fem.settings import DYNAMIC_PULLIN_FRACTION
    from gyroval.fem.solid.dynamics import from_rom_state
    from gyroval.fem.solid.period_map import refined_extrema
    from gyroval.fem.states import RomState

    op = OperatingPoint(10.0, v_ac_v=1.0)
    fmap = model._map(op, 34700.0)
    statics = model._statics_pair(op)
    w = 2 * math.pi * 34700.0
    starts = ((RomState(0.05, 0.2, 0.0, 0.1 * w), "ok"), (RomState(0.3, 0.0, 0.8 * w, 0.0), "pull-in"))
    for rom_state, outcome in starts:
        z = start_vector(fmap, from_rom_state(model.basis, DEVICE.gap_m, rom_state, statics))
        value = fmap(z)
        assert value.outcome == outcome
        rec = _stepwise_record(fmap, z)
        if outcome == "ok":
            assert len(rec) == fmap.steps_per_period + 1
        else:
            first = int(np.flatnonzero(rec[:, 2:].max(axis=1) >= DYNAMIC_PULLIN_FRACTION)[0])
            assert 0 < first < fmap.steps_per_period and value.state is None
            rec = rec[:first + 1]
        expect = refined_extrema(rec[:, :4])
        span = np.repeat(rec[:, :4].max(axis=0) - rec[:, :4].min(axis=0), 2)
        assert np.all(np.abs(value.extrema - expect) <= 1e-14 * span)


def test_small_drive_orbit_equals_the_harmonic_response(model):
    """At v_ac = 1e-4 V, Omega = 0 the converged orbit's drive amplitude (q_max - q_min)/2
    equals |(K_t - w^2 M + i w D)^-1 F| at the beam end (K_t the reduced tangent about the
    10 V static state, F the first harmonic 2 V_DC v_ac of the drive patch's pressure on the
    modal coordinates), at 0.99 of the drive resonance: 1e-5 (the orbit's extrema refinement
    and the period correction; the nonlinear terms are O(v_ac / V_DC) = 1e-5 smaller)."""
    from gyroval.fem.solid.statics import equilibrium

    op = OperatingPoint(10.0, v_ac_v=1e-4, omega_rad_s=0.0)
    b = model.basis
    f_drive = model.frequencies(op).drive_hz
    freq = 0.99 * f_drive
    fmap = model._map(op, freq)
    st = equilibrium(b, PATCHES, DEVICE.gap_m, DEVICE.permittivity_f_m, 10.0, 10.0)
    from gyroval.fem.solid.dynamics import SolidState

    res = orbit(fmap, start_vector(fmap, SolidState(tuple(st.zeta), tuple(np.zeros(b.size)))), 1e-10, 120)
    assert res.outcome == "converged"
    amp = 0.5 * (res.extrema[2] - res.extrema[3]) * DEVICE.gap_m
    # harmonic response of the reduced linearisation (SI)
    name = PATCHES["drive"]
    phi, w = b.patch_shapes[name], b.patches[name].weights_m2
    gap = DEVICE.gap_m - phi @ st.zeta
    f1 = phi.T @ (DEVICE.permittivity_f_m * w * 10.0 * 1e-4 / gap**2)     # d/dV of eps0 w V^2/(2 gap^2) x v_ac
    om = 2 * math.pi * freq
    d = modal_damping(b.stiffness, b.mass, DEVICE.quality_factor)
    x = np.linalg.solve(st.tangent - om**2 * b.mass + 1j * om * d, f1)
    amp_h = abs((b.points["beam_end"] @ x)[2])
    assert amp == pytest.approx(amp_h, rel=1e-5)


def test_protocol_results_carry_the_beam_keys(model):
    """statics / frequencies details hold the beam model's keys plus the settings echo; the
    frequencies at Omega = 0 are the reduced eigen solve's and the gyroscopic pair at 100 rad/s
    splits around them (sense below drive, as the ROM)."""
    op = OperatingPoint(10.0)
    st = model.statics(op, pullin=False)
    for key in ("pullin_voltage_v", "pullin_bracket_v", "v_dc_v", "has_equilibrium", "sense_deflection_m",
                "drive_deflection_m", "message", "model", "has_pullin", "pullin_message", "settings", "order",
                "mesh_size_m", "solid_modes"):
        assert key in st.details
    assert st.details["model"] == "solid" and st.details["settings"]["solid_modes"] == 2
    f0 = model.frequencies(op.replace(omega_rad_s=0.0))
    f1 = model.frequencies(op)
    assert f1.sense_hz < f0.sense_hz < f0.drive_hz < f1.drive_hz
    assert f1.details["method"].startswith("eigen of the linearised floating frame")


def test_transient_from_a_converged_orbit_stays_on_it(model):
    """The protocol's transient started at a converged orbit's end state (SolidState) is steady
    and its last period's extrema are the orbit's to 1e-6 of the drive amplitude: a SolidState
    holds positions and velocities only, the restart recomputes consistent accelerations instead
    of the integrator's algorithmic ones (as the beam's FemState hand-off), a perturbation of
    ~2e-7 of the amplitude at 300 steps per period (measured); its final state is a SolidState."""
    from gyroval.fem.solid.dynamics import SolidState

    op = OperatingPoint(10.0, v_ac_v=0.1)
    orb = model.periodic_orbit(op, 34800.0, "rest", initial=SolidState(tuple(np.zeros(model.basis.size)),
                                                                        tuple(np.zeros(model.basis.size))),
                               tol=1e-10, max_periods=200)
    assert orb.outcome.value == "converged"
    tr = model.transient(op, 34800.0, initial=orb.state, min_periods=6, steady_rtol=1e-7)
    assert tr.outcome.value == "steady" and isinstance(tr.final_state, SolidState)
    amp = orb.q_max - orb.q_min
    for a, b in ((tr.q_max, orb.q_max), (tr.q_min, orb.q_min), (tr.p_max, orb.p_max), (tr.p_min, orb.p_min)):
        assert abs(a - b) <= 1e-6 * amp


def test_frc_start_below_the_roms_range_is_the_linear_response(model):
    """The solid FRC starts at the low end of the ROM's default range: there the ROM orbit at
    equal detuning (f x f_drive,ROM / f_drive,solid < f) lies below the ROM FRC's range, so the
    start is the ROM's linear response at f (fem.solid.frc). From it the preconditioned solver
    converges (residual <= 1e-8 in <= 30 periods) onto a stable orbit whose drive amplitude is the
    ROM's at f to 5 %: 3 % below resonance the response is linear-dominated; measured 2.0 %
    smaller, the solid's resonance above the ROM's at this coarse setting and its model form."""
    from gyroval.fem.solid.frc import _start_state
    from gyroval.fem.solid.orbit_solver import linear_monodromy
    from gyroval.rom.errors import UsageError
    from gyroval.rom.frc import default_range_hz
    from gyroval.rom.interface import RomModel
    from gyroval.rom.model import GyroscopeROM

    op = OperatingPoint(10.0, v_ac_v=1.0)
    f_lo = default_range_hz(GyroscopeROM.of(DEVICE, op))[0]
    with pytest.raises(UsageError, match="no such orbit"):
        model._start(op, f_lo, "rom-lower", None)
    fmap = model._map(op, f_lo)
    res = orbit(fmap, start_vector(fmap, _start_state(model, op, f_lo)), 1e-8, 30,
                linear_monodromy(fmap, DEVICE, op, model._static(op)))
    assert res.outcome == "converged" and res.residual <= 1e-8 and res.stable
    rom = RomModel(DEVICE).periodic_orbit(op, f_lo, "rom-lower")
    assert res.extrema[2] - res.extrema[3] == pytest.approx(rom.q_max - rom.q_min, rel=0.05)
