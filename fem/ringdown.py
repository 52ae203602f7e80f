"""Ring-down of the exudyn gyroscope model: free decay at any Omega about the static
equilibrium under V_DC; the two (gyroscopically split) frequencies and damping ratios by a
two-channel matrix-pencil fit of damped sinusoids (Hua & Sarkar, IEEE Trans. ASSP 38 (1990)
814-824) to p(t), q(t)."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sl
import exudyn as exu

from gyroval.rom.errors import NumericalFailure, UsageError
from gyroval.rom import modes as rom_modes
from gyroval.rom.device import Device, OperatingPoint

from . import units as U
from .interrupt import Interruptible
from .model import FemOptions, build_model
from .observe import BaseFrameMonitor
from .settings import STEPS_PER_PERIOD, JacobianRefresh, Quiet, dynamic_settings, integrator_frequency_ratio
from .states import RomState, set_initial_from_rom
from .statics import equilibrium_model


@dataclass(frozen=True)
class RingdownResult:
    """Free decay about the static state under V_DC at spin Omega; two fitted modes."""

    frequencies_hz: np.ndarray     # (2,) damped frequencies, ascending
    damping_ratios: np.ndarray     # (2,)
    omega_rad_s: float
    v_dc_v: float
    fit_rms: float                 # rms residual of the fit / rms signal
    n_elements: int
    steps_per_period: int
    wall_s: float
    fit_quality: str = "ok"        # "ok", "too-damped", "too-short": see fit_quality()
    fit_message: str = ""

    @property
    def quality_factors(self) -> np.ndarray:
        return 1.0 / (2.0 * self.damping_ratios)

    @property
    def natural_frequencies_hz(self) -> np.ndarray:
        """Undamped frequencies of the continuous model, (2,): the fitted damped ones divided by
        sqrt(1 - zeta^2) and by the integrator's frequency ratio (:func:`integrator_frequency_ratio`,
        -9.25e-6 at 600 steps per period); comparable with the ROM's undamped frequencies."""
        return self.frequencies_hz / np.sqrt(1.0 - self.damping_ratios**2) / integrator_frequency_ratio(
            self.steps_per_period)


def ringdown(device: Device, op: OperatingPoint, n_elements: int = 8, periods: int = 120,
             steps_per_period: int = STEPS_PER_PERIOD, kick: RomState = RomState(0.0, 0.0, 1.0, 1.0),
             samples_per_period: int = 12, damping: bool = True) -> RingdownResult:
    """Free decay from the static equilibrium under op's biases (v_dc_sense_v sense,
    v_dc_drive_v drive; op's v_ac does not enter) with initial velocities ``kick`` (dp/dt,
    dq/dt in 1/s, scaled to ~1e-3 g amplitude) at op's spin; fits 2 damped sinusoids + offsets to
    p(t), q(t). UsageError without a static equilibrium (the static pull-in is passed). The
    start is the equilibrium, not the straight beam: V_DC switched on at rest is a step load,
    which overshoots to twice the static deflection (dynamic pull-in already at ~0.92 of the
    static one) and rings at the amplitude of the static deflection, not about it.
    ``fit_quality`` says whether the record was long and undamped enough (:func:`fit_quality`)."""
    v, vd = op.v_dc_sense_v, op.v_dc_drive_v
    f_ref = rom_modes.first_frequencies_hz(device, 1)["sense"][0]
    scale = 1e-3 * 2 * math.pi * f_ref
    model = build_model(device, op.replace(v_ac_v=0.0), FemOptions(n_elements=n_elements, damping=damping,
                                                                   electrostatics=v != 0.0 or vd != 0.0))
    set_initial_from_rom(model, RomState(kick.p, kick.q, kick.dp_dt * scale, kick.dq_dt * scale))
    if v != 0.0 or vd != 0.0:
        _add_static_state(model, n_elements)
    period = U.to_model(1.0 / f_ref, "time")
    h = period / steps_per_period
    every = max(1, steps_per_period // samples_per_period)
    mon = BaseFrameMonitor(model)
    rec: list[tuple[float, float, float]] = []
    state = {"step": 0}

    refresh = JacobianRefresh()

    def post_step(mbs, t):
        refresh(mbs)
        state["step"] += 1
        if state["step"] % every == 0:
            p, q, _, _ = mon.observe(t)
            rec.append((t, p, q))
        return True

    model.mbs.SetPostStepUserFunction(post_step)
    t0 = time.perf_counter()
    try:
        with Quiet(), Interruptible():
            model.mbs.SolveDynamic(dynamic_settings(n_elements, h, periods * steps_per_period))
    except exu.ExudynError as exc:
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise NumericalFailure(f"fem.ringdown: the exudyn solver failed after {state['step']} of "
                               f"{periods * steps_per_period} steps at V_DC = {v:g} V: {first}") from None
    wall = time.perf_counter() - t0
    data = np.array(rec)
    dt = U.to_si(h * every, "time")
    poles, rms = fit_damped_modes(data[:, 1:].T, dt, n_modes=2, offset=True)
    freqs = poles.imag / (2 * math.pi)
    zeta = -poles.real / np.abs(poles)
    order = np.argsort(freqs)
    quality, message = fit_quality(freqs[order], zeta[order], periods / f_ref)
    return RingdownResult(freqs[order], zeta[order], op.omega_rad_s, v, rms, n_elements, steps_per_period,
                          wall, quality, message)


def _add_static_state(model, n_elements: int) -> None:
    """Add to the model's initial state the static equilibrium under its biases (Omega = 0,
    fem.statics; the spin's centrifugal shift is ~2e-7 of it, docs/fem-model.md) and the
    velocities Omega e_x x r of that deflection turning with the base: beam-node positions and
    slopes, the tip body's position (its angle rates are the base's, already set)."""
    static, st = equilibrium_model(model.device, model.op, n_elements)
    if not st.has_equilibrium:
        raise UsageError(st.reason)
    sd, initial = model.mbs.systemData, exu.ConfigurationType.Initial
    qs = np.array(static.mbs.systemData.GetODE2Coordinates(initial))
    q = np.array(sd.GetODE2Coordinates(initial)) + qs
    u = np.array(sd.GetODE2Coordinates_t(initial))
    om = U.to_model(model.omega_rad_s, "rate")
    for node, offsets in [(b, (1, 4)) for b in model.beam_nodes] + [(model.tip_node, (1,))]:
        j = model.mbs.GetNodeODE2Index(node)
        for k in (j + o for o in offsets):     # (y, z) of a position or a slope
            u[k] -= om * qs[k + 1]
            u[k + 1] += om * qs[k]
    sd.SetODE2Coordinates(list(q), initial)
    sd.SetODE2Coordinates_t(list(u), initial)


#: Amplitude ratio (signal / kick) below which a decaying record carries no information for
#: the fit: the kick is ~1e-3 g, Newton leaves ~1e-10 g (settings.newton_abs_tol), so below
#: 1e-6 of the kick the samples are round-off and solver noise.
RECORD_FLOOR = 1e-6
#: Oscillation cycles of usable record a mode needs for a trustworthy matrix-pencil fit.
MIN_FIT_CYCLES = 10


def fit_quality(freqs_hz: np.ndarray, zetas: np.ndarray, record_s: float) -> tuple[str, str]:
    """("ok" | "too-damped" | "too-short", message): the usable cycles of each fitted mode are
    those within the record (f T) and before its envelope exp(-zeta w t) falls below
    RECORD_FLOOR (ln(1/RECORD_FLOOR) sqrt(1 - zeta^2) / (2 pi zeta) cycles: 3.8 at Q = 1,
    zeta = 0.5). Fewer than MIN_FIT_CYCLES: the fitted frequencies and damping are not to be
    trusted (at Q = 1 the FEM's differed from the ROM's by 0.7 %)."""
    z = np.clip(np.asarray(zetas, dtype=float), 1e-300, 1.0 - 1e-12)
    decay_cycles = np.log(1.0 / RECORD_FLOOR) * np.sqrt(1.0 - z**2) / (2.0 * np.pi * z)
    record_cycles = np.asarray(freqs_hz, dtype=float) * record_s
    worst = int(np.argmin(np.minimum(decay_cycles, record_cycles)))
    usable = float(min(decay_cycles[worst], record_cycles[worst]))
    if usable >= MIN_FIT_CYCLES:
        return "ok", ""
    if decay_cycles[worst] < record_cycles[worst]:
        return "too-damped", (f"mode at {freqs_hz[worst]:.6g} Hz (zeta = {zetas[worst]:.3g}) decays to "
                              f"{RECORD_FLOOR:g} of the kick in {usable:.3g} cycles (< {MIN_FIT_CYCLES}): "
                              f"fit not reliable; use the eigen solve (fem.eigen)")
    return "too-short", (f"record holds {usable:.3g} cycles of the mode at {freqs_hz[worst]:.6g} Hz "
                         f"(< {MIN_FIT_CYCLES}): fit not reliable; run more periods")


def fit_damped_modes(y: np.ndarray, dt: float, n_modes: int, offset: bool = True) -> tuple[np.ndarray, float]:
    """Matrix-pencil fit of sum_k Re(c_k exp(s_k t)) (+ constant) to channels y (n_ch, N).

    Returns the poles s_k with Im s_k > 0, shape (n_modes,), and the relative rms residual
    of the linear least-squares amplitude fit with these poles.
    """
    y = np.atleast_2d(np.asarray(y, dtype=float))
    n_ch, n = y.shape
    order = 2 * n_modes + (1 if offset else 0)
    lp = n // 3
    blocks = [sl.hankel(ch[: n - lp], ch[n - lp - 1:]) for ch in y]
    hk = np.vstack(blocks)                     # (n_ch (n-lp), lp+1)
    _, _, vh = np.linalg.svd(hk, full_matrices=False)
    v = vh[:order].conj().T                    # (lp+1, order)
    z = np.linalg.eigvals(np.linalg.pinv(v[:-1]) @ v[1:])
    s = np.log(z.astype(complex)) / dt
    osc = s[s.imag > 1e-9 * np.abs(s)]
    osc = osc[np.argsort(-np.abs(np.exp(osc * dt)))][:n_modes]  # least damped first
    if len(osc) < n_modes:
        raise NumericalFailure(f"fit_damped_modes: found {len(osc)} oscillatory poles, expected {n_modes}")
    t = np.arange(n) * dt
    cols = [np.exp(np.outer(t, [sk, np.conj(sk)])) for sk in osc]
    basis = np.hstack(cols + ([np.ones((n, 1))] if offset else []))
    coef, *_ = np.linalg.lstsq(basis, y.T.astype(complex), rcond=None)
    resid = y.T - (basis @ coef).real
    rms = float(np.sqrt(np.mean(resid**2)) / max(np.sqrt(np.mean((y - y.mean(axis=1, keepdims=True))**2)), 1e-300))
    return osc, rms
