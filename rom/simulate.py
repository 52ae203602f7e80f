"""Time integration of the ROM: per-period extrema, steady state, dynamic pull-in.

The forced ROM (R1-R2) is integrated one forcing period at a time (scipy
``solve_ivp``; implicit methods receive the analytic Jacobian). After each period
the max/min of p and q are found from the dense output (roots of p' and q').
Steady state: the extrema converge geometrically, d_n ~ r^n, so the distance of
the current extrema from their limit is estimated as d_n r / (1 - r) (Aitken);
the run is steady when that estimate is below ``tol`` (relative to the amplitude; the one
rule of rom.steady, shared with the FEM transient).
Dynamic pull-in: a terminal event when the CoM gap closes to ``PULLIN_GAP`` of g.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from .errors import UsageError
from .model import GyroscopeROM
from .statics import static_equilibrium_at
from .steady import aitken_remaining, period_change

#: Remaining CoM gap (fraction of g) at which a transient is declared pulled in.
PULLIN_GAP = 0.01
#: Largest CoM deflection toward an electrode (fraction of g) a linear start orbit may reach:
#: 1/3 is the parallel-plate static pull-in deflection; beyond it the linearised
#: electrostatic force 1 + 2u is more than 25 % below 1/(1-u)^2 and the orbit is no estimate
#: of the response (at high Q it lies beyond the gap: 1.9 g at Q = 2e4 at resonance, and a
#: transient started there pulls in while one from rest stays bounded). Such a start is
#: replaced by rest (docs/validation.md, "Outcomes").
START_GAP_FRACTION = 1.0 / 3.0


@dataclass(frozen=True)
class SimulationOptions:
    method: str = "DOP853"
    rtol: float = 1e-10
    atol: float = 1e-12
    tol: float = 1e-8             # steady state: estimated remaining change of extrema (relative)
    min_periods: int = 10
    max_periods: int = 5000
    start: str = "linear"          # "linear" (harmonic response of the linearised ROM) or "rest"
    # floor of the Aitken ratio; None: the first modes' free decay per forcing period
    # (free_decay_per_period), the slowest contraction the linear ROM has. Without it,
    # fast-decaying components make the ratio small and the estimate optimistic: a sweep
    # step started on an orbit that has ended (past a fold) looks steady after 10 periods.
    # 0 gives the plain estimate
    min_ratio: float | None = None

    def __post_init__(self) -> None:
        if self.start not in ("linear", "rest"):
            raise UsageError(f"start = {self.start!r}: must be 'linear' or 'rest'")
        if self.min_ratio is not None and not (0.0 <= self.min_ratio < 1.0):
            raise UsageError(f"min_ratio = {self.min_ratio!r}: must be in [0, 1)")
        if not (0 < self.tol < 1):
            raise UsageError(f"tol = {self.tol!r}: must be in (0, 1)")
        if self.max_periods < self.min_periods or self.min_periods < 2:
            raise UsageError(f"min_periods = {self.min_periods}, max_periods = {self.max_periods}:"
                             " need 2 <= min_periods <= max_periods")


@dataclass
class SteadyState:
    """Outcome of a forced transient. Extrema in gap units (p = v(L)/g, q = w(L)/g)."""

    outcome: str                  # "steady", "pull-in", "not-converged", "failed"
    freq_hz: float
    periods: int
    p_max: float = np.nan
    p_min: float = np.nan
    q_max: float = np.nan
    q_min: float = np.nan
    state: np.ndarray = field(default_factory=lambda: np.full(4, np.nan))  # x (4N,) at the period start
    history: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))   # per-period extrema
    message: str = ""
    start_replaced: str = ""      # "" or what replaced the requested start ("rest"), see StartState

    def to_dict(self) -> dict:
        return {"outcome": self.outcome, "freq_hz": self.freq_hz, "periods": self.periods,
                "p_max": self.p_max, "p_min": self.p_min, "q_max": self.q_max, "q_min": self.q_min,
                "message": self.message, "start_replaced": self.start_replaced}


@dataclass(frozen=True)
class StartState:
    """A transient's start: the state x (4N,), what replaced the requested start ("" if
    nothing did, else "rest") and why."""

    x: np.ndarray
    replaced: str = ""
    message: str = ""


def start_state(rom: GyroscopeROM, par: np.ndarray, start: str = "linear") -> StartState:
    """The start state ``start`` ("linear" or "rest") at ``par``; a linear orbit whose CoM
    comes nearer an electrode than START_GAP_FRACTION of g (bound from the orbit's
    per-coordinate extrema z0 +- |Z|, rom.com_max_bound) is replaced by rest, and said so."""
    if start == "rest":
        return StartState(_rest_state(rom, par))
    lin = _linear_orbit(rom, par)
    if lin is None:
        return StartState(np.zeros(rom.state_size))
    z0, amp, w = lin
    reach = max(rom.com_max_bound(z0 + np.abs(amp), z0 - np.abs(amp)))
    if not np.isfinite(reach) or reach >= START_GAP_FRACTION:
        return StartState(_rest_state(rom, par), "rest",
                          f"linear start replaced by rest: its orbit reaches {reach:.3g} g toward an electrode "
                          f"(limit {START_GAP_FRACTION:.3g} g)")
    return StartState(np.concatenate([z0 + amp.real, (1j * w * amp).real]))


def linear_response_state(rom: GyroscopeROM, par: np.ndarray) -> np.ndarray:
    """State at t = 0 on the steady response of the ROM linearised about its statics.

    The drive force's first harmonic 2 nu V_DC v_ac cos(om_e t) e_d/(1-u_q)^2 is applied to
    the linearised equations of (R5): complex amplitudes Z from
    (K_t - w^2 M + i w (C - Om Gy)) Z = F (a 2x2 solve for N = 1).
    Zeros when there is no static equilibrium. :func:`start_state` checks it against the gap.
    """
    lin = _linear_orbit(rom, par)
    if lin is None:
        return np.zeros(2 * rom.n_dof)
    z0, amp, w = lin
    return np.concatenate([z0 + amp.real, (1j * w * amp).real])


def _linear_orbit(rom: GyroscopeROM, par: np.ndarray) -> tuple[np.ndarray, np.ndarray, float] | None:
    """(z0, Z, w) of the linear response z0 + Re(Z e^{i w t}) (see linear_response_state);
    None without a static equilibrium."""
    om_e, v_ac, v_s, v_d, _ = rom.unpack(par)
    rom, st = static_equilibrium_at(rom, par)  # the ROM at par's spin
    n = rom.n_dof
    if not st.has_equilibrium:
        return None
    w = om_e
    if rom.n_modes == 1:
        c = rom.coeffs
        p0, q0 = st.sense.coordinate, st.drive.coordinate
        kp, kq = rom.linear_stiffness(p0, q0, v_s, v_d)
        g = c.gyro * c.omega
        dyn = np.array([[kp - w * w * c.m_p + 1j * w * c.c_p, -1j * w * g],
                        [1j * w * g, kq - w * w * c.m_q + 1j * w * c.c_q]])
        force = np.array([0.0, 2 * c.nu * c.psi_com * v_d * v_ac / (1 - c.psi_com * q0) ** 2])
        z0 = np.array([p0, q0])
    else:
        s = rom.system
        z0 = st.coordinates()
        u_d = rom.com_gap_fraction(np.concatenate([z0, np.zeros(n)]))[1]
        dyn = (rom.tangent_stiffness(z0, v_s, v_d) - w * w * s.mass
               + 1j * w * (s.damping - rom.coeffs.omega * s.gyro))
        force = 2 * rom.coeffs.nu * v_d * v_ac / (1 - u_d) ** 2 * s.e_d
    amp = np.linalg.solve(dyn, force)
    return np.asarray(z0, dtype=float), amp, w


def _extrema(sol, t0: float, t1: float, k: int, n_dof: int = 2) -> tuple[float, float]:
    """Max and min of coordinate k over [t0, t1] from the dense output (roots of x_k', the
    state component k + n_dof)."""
    ts = np.linspace(t0, t1, 65)
    xs = sol.sol(ts)
    vals = list(xs[k, [0, -1]])
    dv = xs[k + n_dof]
    for i in np.nonzero(np.sign(dv[:-1]) * np.sign(dv[1:]) < 0)[0]:
        tr = brentq(lambda t: sol.sol(t)[k + n_dof], ts[i], ts[i + 1], xtol=1e-14 * (t1 - t0))
        vals.append(sol.sol(tr)[k])
    return max(vals), min(vals)


def simulate_steady(rom: GyroscopeROM, freq_hz: float, v_ac_v: float, x0: np.ndarray | None = None,
                    options: SimulationOptions = SimulationOptions()) -> SteadyState:
    """Integrate the forced ROM at ``freq_hz`` (Hz) and drive amplitude ``v_ac_v`` (V) at the
    ROM's operating point (its biases and spin: rom.par) until steady state (or pull-in), from
    ``x0`` or else from ``options.start`` (:func:`start_state`: a linear start too near the gap is
    replaced by rest; ``start_replaced`` and the message say so)."""
    if not np.isfinite(freq_hz) or freq_hz <= 0:
        raise UsageError(f"freq_hz = {freq_hz!r}: must be a finite positive frequency")
    return simulate_par(rom, freq_hz, rom.par(freq_hz, v_ac_v), x0, options)


def simulate_par(rom: GyroscopeROM, freq_hz: float, par: np.ndarray, x0: np.ndarray | None = None,
                 options: SimulationOptions = SimulationOptions()) -> SteadyState:
    """:func:`simulate_steady` at the operating point of a parameter vector (rom.model.PAR_NAMES:
    spin and both electrode biases); ``freq_hz`` is par's excitation frequency in Hz."""
    if x0 is None and par[1] == 0.0:
        return _static_result(rom, freq_hz, par)
    replaced = ""
    if x0 is None:
        start = start_state(rom, par, options.start)
        x0, replaced = start.x, start.replaced
    res = _integrate(rom, freq_hz, par, np.asarray(x0, dtype=float), options)
    if replaced:
        res.start_replaced = replaced
        res.message = "; ".join(m for m in (start.message, res.message) if m)
    return res


def _static_result(rom: GyroscopeROM, freq_hz: float, par: np.ndarray) -> SteadyState:
    """v_ac = 0 from the static state: the system is autonomous and the static equilibrium
    under V_DC (rom.statics) is its steady state, exactly; without one, static pull-in."""
    rom, st = static_equilibrium_at(rom, par)
    if not st.has_equilibrium:
        reason = "; ".join(r for r in (st.sense.reason, st.drive.reason) if r)
        return SteadyState("pull-in", freq_hz, 0, message=f"v_ac = 0 and no static equilibrium: {reason}")
    z = np.asarray(st.coordinates(), dtype=float)
    x = np.concatenate([z, np.zeros(rom.n_dof)])
    return SteadyState("steady", freq_hz, 0, z[0], z[0], z[1], z[1], state=x, history=np.zeros((0, 4)),
                       message="v_ac = 0: the static equilibrium under V_DC (no forcing, no transient)")


def _integrate(rom: GyroscopeROM, freq_hz: float, par: np.ndarray, x: np.ndarray,
               options: SimulationOptions) -> SteadyState:
    """Periods of the forced ROM from x until steady state, pull-in, failure or max_periods."""
    period = 2 * np.pi / par[0]
    nd = rom.n_dof
    r_min = free_decay_per_period(rom, freq_hz) if options.min_ratio is None else options.min_ratio

    def gap_event(t, y, _par):
        u_p, u_q = rom.com_gap_fraction(y)
        return min(1 - u_p, 1 - u_q) - PULLIN_GAP
    gap_event.terminal = True

    kwargs = dict(method=options.method, rtol=options.rtol, atol=options.atol, dense_output=True,
                  events=gap_event, args=(par,))
    if options.method in ("Radau", "BDF", "LSODA"):
        kwargs["jac"] = rom.jac_x
    hist: list[tuple[float, float, float, float]] = []
    deltas: list[float] = []
    for n in range(options.max_periods):
        t0 = n * period
        sol = solve_ivp(rom.rhs, (t0, t0 + period), x, **kwargs)
        if sol.status == 1:
            return SteadyState("pull-in", freq_hz, n + 1, history=np.array(hist),
                               message=f"CoM gap closed to {PULLIN_GAP:.0%} of g at "
                                       f"t = {sol.t_events[0][0] * rom.kappa_s:.6g} s")
        if sol.status != 0 or not np.all(np.isfinite(sol.y[:, -1])):
            return SteadyState("failed", freq_hz, n + 1, history=np.array(hist), message=sol.message)
        ext = (*_extrema(sol, t0, t0 + period, 0, nd), *_extrema(sol, t0, t0 + period, 1, nd))
        x = sol.y[:, -1]
        if hist:
            deltas.append(period_change(hist[-1], ext))
        hist.append(ext)
        if (n + 1 >= options.min_periods and len(deltas) >= 3
                and aitken_remaining(*deltas[-3:], r_min) < options.tol):  # rom.steady: the one rule
            return SteadyState("steady", freq_hz, n + 1, *ext, state=x.copy(), history=np.array(hist))
    ext = hist[-1]
    return SteadyState("not-converged", freq_hz, options.max_periods, *ext, state=x.copy(),
                       history=np.array(hist),
                       message=f"extrema still changing by {deltas[-1]:.2g} per period")


def free_decay_per_period(rom: GyroscopeROM, freq_hz: float) -> float:
    """exp(-pi f_mech / (Q f)): the first modes' free decay over one forcing period (damping
    c = sqrt(k m)/Q decays at omega_mech / 2Q; f_mech the lower uncoupled mechanical frequency).
    With N modes this is still the slowest decay: mode i decays at zeta_1 omega_i^2 / omega_1."""
    c = rom.coeffs
    w = min(np.sqrt(c.k_p / c.m_p), np.sqrt(c.k_q / c.m_q)) / rom.kappa_s
    return float(np.exp(-w / (2 * rom.params.quality_factor) / freq_hz))


def _rest_state(rom: GyroscopeROM, par: np.ndarray) -> np.ndarray:
    """At rest at the static equilibrium under V_DC (or undeflected if there is none)."""
    rom, st = static_equilibrium_at(rom, par)
    if not st.has_equilibrium:
        return np.zeros(rom.state_size)
    return np.concatenate([st.coordinates(), np.zeros(rom.n_dof)])


def frequency_sweep(rom: GyroscopeROM, freqs_hz: np.ndarray, v_ac_v: float,
                    options: SimulationOptions = SimulationOptions()) -> list[SteadyState]:
    """Stepped sweep: each frequency starts from the previous steady state (the order of
    ``freqs_hz`` sets the direction, up or down), the first from ``options.start``.
    A pulled-in step ends the sweep (later frequencies are not run)."""
    out: list[SteadyState] = []
    x = None
    for f in np.asarray(freqs_hz, dtype=float):
        res = simulate_steady(rom, float(f), v_ac_v, x0=x, options=options)
        out.append(res)
        if res.outcome == "pull-in":
            break
        if res.outcome in ("steady", "not-converged"):
            x = res.state
    return out


def orbit_extrema(rom: GyroscopeROM, x0: np.ndarray, par: np.ndarray) -> dict[str, float]:
    """Max/min of p and q over one forcing period of the orbit through x0 at t_hat = 0."""
    period = 2 * np.pi / par[0]
    sol = solve_ivp(rom.rhs, (0.0, period), np.asarray(x0, dtype=float), method="DOP853", rtol=1e-11,
                    atol=1e-13, dense_output=True, args=(par,))
    p_max, p_min = _extrema(sol, 0.0, period, 0, rom.n_dof)
    q_max, q_min = _extrema(sol, 0.0, period, 1, rom.n_dof)
    return {"p_max": p_max, "p_min": p_min, "q_max": q_max, "q_min": q_min}
