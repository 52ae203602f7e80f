"""The reduced 3D solid behind the model protocol (gyroval.rom.interface; docs/layout.md,
"The model protocol"; docs/solid-model.md): statics and pull-in of the reduced model
(fem.solid.statics), frequencies (eigen at Omega = 0, the exudyn body's linearised gyroscopic
pair otherwise), transient and periodic orbit on the exudyn one-period map (fem.solid.dynamics).
Results and ``details`` keys as gyroval.fem.protocol_model, with ``model: "solid"`` and the
settings echoed (``settings`` and its mesh_size_m, order, solid_modes at the top level).
"""

from __future__ import annotations

import math
from functools import cached_property

import numpy as np

from gyroval.fem.settings import STEPS_PER_PERIOD
from gyroval.fem.states import RomState
from gyroval.rom.device import Device, OperatingPoint
from gyroval.rom.errors import UsageError
from gyroval.rom.interface import (Frequencies, Orbit, Outcome, RomModel, Statics, Transient,
                                   orbit_details, orbit_from_summary, outcome_of, pair_sense_drive)
from gyroval.rom.orbit import ORBIT_MAX_PERIODS, ORBIT_TOL, OrbitSummary, finder_for, solver_outcome, start_state

from .settings import SolidSettings


class SolidProtocolModel:
    """The reduced solid of ``device`` with ``settings`` (mesh, order, material, patch,
    solid_modes); ``steps_per_period`` time steps per drive period; ``start_modes``: modes of
    the ROM whose linear response / orbit starts a transient / orbit; ``cache_dir``: the disk
    cache of the reduced basis (fem.solid.basis_cache; None: built in memory, not stored)."""

    name = "solid"
    fewest_periods = 1

    def __init__(self, device: Device, settings: SolidSettings | None = None,
                 steps_per_period: int = STEPS_PER_PERIOD, start_modes: int = 1, period_correction: bool = True,
                 cache_dir: str | None = None):
        if isinstance(steps_per_period, bool) or not isinstance(steps_per_period, int) or steps_per_period < 8:
            raise UsageError(f"steps_per_period = {steps_per_period!r}: must be an integer >= 8")
        self.device, self.solid_settings = device, settings or SolidSettings()
        self.steps_per_period, self.start_modes = steps_per_period, start_modes
        self.period_correction = bool(period_correction)
        self.cache_dir = None if cache_dir is None else str(cache_dir)
        self.basis_outcome = None   # fem.solid.basis_cache.CacheOutcome once the basis is there

    @property
    def settings(self) -> dict:
        return self.solid_settings.to_dict()

    def _echo(self) -> dict:
        s = self.solid_settings
        return {"model": "solid", "mesh_size_m": s.mesh_size_m, "order": s.order, "solid_modes": s.solid_modes,
                "settings": s.to_dict()}

    @cached_property
    def basis(self):
        """The reduced basis (fem.solid.reduced.device_basis), built on first use, or read from
        ``cache_dir`` (fem.solid.basis_cache)."""
        from .basis_cache import cached_basis

        basis, self.basis_outcome = cached_basis(self.device, self.solid_settings, self.cache_dir)
        return basis

    @property
    def electrodes(self) -> dict[str, str]:
        from .geometry import PATCHES

        return PATCHES

    # --- statics -----------------------------------------------------------------------
    def _static(self, op: OperatingPoint):
        from .statics import equilibrium

        d = self.device
        return equilibrium(self.basis, self.electrodes, d.gap_m, d.permittivity_f_m, op.v_dc_sense_v, op.v_dc_drive_v)

    def statics(self, op: OperatingPoint, *, pullin: bool = True) -> Statics:
        """Reduced-model equilibrium under op's biases at Omega = 0 (fem.solid.statics) and
        (``pullin``) the common-bias static pull-in, started from the ROM's pull-in voltage."""
        from .statics import pullin as find_pullin

        d, st = self.device, self._static(op)
        pi = None
        if pullin:
            v_rom = RomModel(d).statics(op).pullin_voltage_v
            pi = find_pullin(self.basis, self.electrodes, d.gap_m, d.permittivity_f_m, v_rom)
        g = d.gap_m
        p, q = (float(st.beam_end_m[1] / g), float(st.beam_end_m[2] / g)) if st.stable else (math.nan, math.nan)
        sd, dd = (float(st.com_m[1]), float(st.com_m[2])) if st.stable else (math.nan, math.nan)
        v_pi = pi.pullin_voltage_v if pi else math.nan
        details = {"pullin_voltage_v": v_pi, "pullin_bracket_v": list(pi.bracket_v) if pi else None,
                   "v_dc_v": op.v_dc_sense_v, "has_equilibrium": st.stable,
                   "sense_deflection_m": sd if st.stable else None, "drive_deflection_m": dd if st.stable else None,
                   "message": st.reason, "has_pullin": bool(pi and pi.has_pullin),
                   "pullin_message": pi.message if pi else "pull-in not searched"} | self._echo()
        if not op.equal_biases:
            details["v_dc_drive_v"] = op.v_dc_drive_v
        outcome = Outcome.CONVERGED if st.stable else Outcome.NO_EQUILIBRIUM
        bracket = None if pi is None else (pi.bracket_v[0], pi.bracket_v[1] if math.isfinite(pi.bracket_v[1]) else None)
        return Statics(outcome, p, q, sd, dd, v_pi, st.reason, details, bracket,
                       details["pullin_message"] if pi is None or not pi.has_pullin else "")

    # --- frequencies -------------------------------------------------------------------
    def frequencies(self, op: OperatingPoint) -> Frequencies:
        """Omega = 0: eigen of the reduced tangent (K_r - K_el, M_r) about the static state;
        otherwise the undamped gyroscopic pair of the exudyn body linearised about it
        (ComputeLinearizedSystem: centrifugal and gyroscopic terms of the floating frame).
        UsageError without a static equilibrium."""
        import scipy.linalg as sl

        st = self._static(op)
        if not st.stable:
            raise UsageError(f"v_dc_v = {op.v_dc_sense_v:g}: {st.reason}; solid modes need V_DC below it")
        b = self.basis
        if op.omega_rad_s == 0.0:
            w2, vec = sl.eigh(st.tangent, b.mass)
            f = np.sqrt(np.maximum(w2, 0.0)) / (2 * math.pi)
            com = b.points["com"] @ vec
            sense = next(float(f[k]) for k in range(len(f)) if abs(com[1, k]) >= abs(com[2, k]))
            drive = next(float(f[k]) for k in range(len(f)) if abs(com[2, k]) > abs(com[1, k]))
            method = "eigen (Omega = 0)"
        else:
            lo, hi = self._gyroscopic_pair(op, st)
            sense, drive = pair_sense_drive(lo, hi, RomModel(self.device).frequencies(op))
            method = "eigen of the linearised floating frame (undamped, rotating frame)"
        details = {"sense_hz": sense, "drive_hz": drive, "method": method, "omega_rad_s": op.omega_rad_s,
                   "v_dc_v": op.v_dc_sense_v} | self._echo()
        if not op.equal_biases:
            details["v_dc_drive_v"] = op.v_dc_drive_v
        return Frequencies(sense, drive, details)

    def _gyroscopic_pair(self, op: OperatingPoint, static) -> tuple[float, float]:
        """The first two undamped frequencies (Hz) of the body linearised about ``static``
        (fem.solid.orbit_solver.linearised_matrices: exudyn's floating frame, the statics'
        electrostatic tangent)."""
        from gyroval.fem import units as U

        from .orbit_solver import linearised_matrices

        m, c, k = linearised_matrices(self.basis, self.electrodes, self.device, op, static, damping=False)
        n = m.shape[0]
        a = np.block([[np.zeros((n, n)), np.eye(n)], [-np.linalg.solve(m, k), -np.linalg.solve(m, c)]])
        f = np.sort(np.abs(np.linalg.eigvals(a).imag))[::2] / (2 * math.pi) * U.RATE_1_S
        return float(f[0]), float(f[1])

    # --- dynamics ----------------------------------------------------------------------
    def _start(self, op: OperatingPoint, freq_hz: float, start: str, initial):
        """(SolidState or None, start name, message) for a transient or orbit start."""
        from .dynamics import SolidState, from_rom_state

        if isinstance(initial, SolidState):
            return initial, "initial", ""
        if isinstance(initial, RomState):
            return from_rom_state(self.basis, self.device.gap_m, initial, self._statics_pair(op)), "initial", ""
        if initial is not None:
            raise UsageError(f"initial = {type(initial).__name__}: must be a SolidState or a RomState")
        if start == "rest":
            return None, start, ""
        if start == "linear":
            from gyroval.rom.simulate import start_state as linear_start

            rom_model = RomModel(self.device, self.start_modes)
            rom = rom_model.rom(op)
            begin = linear_start(rom, rom_model.par(op, freq_hz), "linear")
            x, nd = begin.x, rom.n_dof
            rs = RomState(x[0], x[1], x[nd] / rom.kappa_s, x[nd + 1] / rom.kappa_s)
            return from_rom_state(self.basis, self.device.gap_m, rs, self._statics_pair(op)), start, begin.message
        # the ROM orbit at equal detuning: f x f_drive,ROM / f_drive,solid (linear, at op), so that
        # the named branch (upper, lower, unstable) is the solid's branch at freq_hz
        ratio = RomModel(self.device).frequencies(op).drive_hz / self.frequencies(op).drive_hz
        finder = finder_for(self.device, op, self.start_modes, None)
        x = start_state(finder, freq_hz * ratio, op.v_ac_v, start)
        rs = RomState.from_rom(x, finder.rom.kappa_s)
        return (from_rom_state(self.basis, self.device.gap_m, RomState(rs.p, rs.q, rs.dp_dt, rs.dq_dt),
                               self._statics_pair(op)), start, "")

    def _statics_pair(self, op: OperatingPoint):
        """(the solid's static zeta, the ROM's static p, q) at op: a ROM state's motion about
        its static state is mapped onto the solid's static state."""
        st, rom = self._static(op), RomModel(self.device).statics(op, pullin=False)
        return (st.zeta if st.stable else np.zeros(self.basis.size)), rom.p, rom.q

    def _map(self, op: OperatingPoint, freq_hz: float):
        from .dynamics import solid_map

        if not np.isfinite(freq_hz) or freq_hz <= 0:
            raise UsageError(f"freq_hz = {freq_hz!r}: must be a finite positive frequency")
        return solid_map(self.basis, self.device, op, freq_hz, self.steps_per_period, self.period_correction,
                         self.electrodes)

    def transient(self, op: OperatingPoint, freq_hz: float, start: str = "linear", max_periods: int = 2000, *,
                  initial=None, min_periods: int | None = None, steady_rtol: float | None = None,
                  steady_estimate: str | None = None) -> Transient:
        """The one-period map iterated from ``initial`` (SolidState, or a RomState mapped onto
        the first modes), else from rest or the ROM's linear response; steady state by
        fem.transient.simulate's rules (defaults 20 periods, 1e-5, "change")."""
        from .dynamics import decay_per_period, simulate, start_vector

        if start not in ("linear", "rest") and initial is None:
            raise UsageError(f"start = {start!r}: must be 'linear' or 'rest'")
        if steady_estimate not in (None, "change", "aitken"):
            raise UsageError(f"steady_estimate = {steady_estimate!r}: must be 'change' or 'aitken'")
        fmap = self._map(op, freq_hz)
        state, _, message = self._start(op, freq_hz, start, initial)
        res = simulate(fmap, start_vector(fmap, state), max_periods, 20 if min_periods is None else min_periods,
                       1e-5 if steady_rtol is None else steady_rtol, 5, steady_estimate or "change",
                       decay_per_period(self.basis, self.device.quality_factor, freq_hz))
        e = res.extrema
        outcome = outcome_of(res.outcome)
        message = "; ".join(m for m in (message, res.message) if m)
        steps = res.periods * self.steps_per_period
        details = {"outcome": outcome.value, "freq_hz": freq_hz, "periods": res.periods, "p_max": float(e[0]),
                   "p_min": float(e[1]), "q_max": float(e[2]), "q_min": float(e[3]), "wall_s": res.wall_s,
                   "steps": steps, "steps_per_s": steps / res.wall_s if res.wall_s > 0 else math.nan,
                   "steps_per_period": self.steps_per_period, "message": message, "v_ac_v": op.v_ac_v,
                   "start_replaced": ""} | self._echo()
        hist = res.history[:, :4] if len(res.history) else None
        return Transient(outcome, freq_hz, res.periods, float(e[0]), float(e[1]), float(e[2]), float(e[3]), message,
                         details, res.wall_s, res.excitation_hz, hist, res.final_state)

    def periodic_orbit(self, op: OperatingPoint, freq_hz: float, start: str = "rom-upper", *,
                       initial=None, tol: float = ORBIT_TOL, max_periods: int = ORBIT_MAX_PERIODS,
                       end_state: bool = True, multipliers: bool = True) -> Orbit:
        """Newton-Krylov on the solid's one-period map (fem.solid.dynamics.orbit) from the ROM
        orbit ``start`` mapped onto the first modes, or from ``initial``; ``state``: the
        converged SolidState one period on (``end_state``); no Floquet multipliers (and none of
        their periods) without ``multipliers``."""
        import time

        from .dynamics import orbit, start_vector, state_of
        from .orbit_solver import linear_monodromy

        t0 = time.perf_counter()
        state, start_name, _ = self._start(op, freq_hz, start, initial)   # ROM orbit at equal detuning
        fmap = self._map(op, freq_hz)
        st = self._static(op)
        m_lin = linear_monodromy(fmap, self.device, op, st) if st.stable else None
        res = orbit(fmap, start_vector(fmap, state), tol, max_periods, m_lin, multipliers)
        e = res.extrema if res.extrema is not None else np.full(8, math.nan)
        end = None
        if res.outcome == "converged" and end_state:   # P(state): the solver's last evaluation
            v = res.map_value
            end = state_of(fmap, v) if v is not None and v.outcome == "ok" else None
        message = res.message
        if start_name == "rom-unstable" and res.outcome == "converged" and res.stable:
            message = "; ".join(m for m in (message, "started on the ROM's unstable orbit, converged onto a stable "
                                            "orbit of the solid") if m)
        summary = OrbitSummary("solid", float(freq_hz), float(op.v_ac_v), solver_outcome(res.outcome),
                               *[float(x) for x in e[:4]], res.multipliers, float(res.residual),
                               int(fmap.evaluations), res.newton_steps, time.perf_counter() - t0, start_name, 0,
                               message, None, int(res.newton_periods), False, None, int(res.multiplier_periods),
                               0, bool(res.multipliers_converged))
        details = orbit_details(summary) | self._echo()
        return orbit_from_summary(summary, details, end)

    def fold(self, op: OperatingPoint, freq_hz: float, initial, **options):
        """The fold of the solid's frequency response nearest to the start ``initial`` (a
        SolidState, or a RomState mapped onto the first modes, e.g. the ROM's fold orbit at equal
        detuning) at ``freq_hz``, on this mesh and step (fem.solid.folds.locate_fold; ``options``
        its keywords): a fem.solid.folds.SolidFold."""
        from .dynamics import start_vector
        from .folds import locate_fold
        from .frc import SolidMapInFrequency

        if initial is None:
            raise UsageError("initial = None: a fold search needs a start state (SolidState or RomState)")
        state, _, _ = self._start(op, freq_hz, "rest", initial)
        z0 = start_vector(self._map(op, freq_hz), state)
        scale = float(np.max(np.abs(z0)))
        return locate_fold(SolidMapInFrequency(self, op, freq_hz, scale), z0 / scale, 1.0, **options)

    def frequency_response(self, op: OperatingPoint, options=None):
        """The solid's FRC at op by Newton-Picard continuation of its orbits on this mesh and
        step (fem.solid.frc) over ``options``' range (a rom.frc.FrcOptions; default the ROM's
        +-3 %), started from the ROM's lower orbit at equal detuning: a FrcCurve."""
        from .frc import solid_frequency_response

        return solid_frequency_response(self, op, getattr(options, "freq_min_hz", None),
                                        getattr(options, "freq_max_hz", None))
