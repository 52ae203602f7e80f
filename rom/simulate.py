"""Time integration of the ROM: per-period extrema, steady state, dynamic pull-in.

The forced ROM (R1-R2) is integrated one forcing period at a time (scipy
``solve_ivp``; implicit methods receive the analytic Jacobian). After each period
the max/min of p and q are found from the dense output (roots of p' and q').
Steady state: the extrema converge geometrically, d_n ~ r^n, so the distance of
the current extrema from their limit is estimated as d_n r / (1 - r) (Aitken);
the run is steady when that estimate is below ``tol`` (relative to the amplitude).
Dynamic pull-in: a terminal event when the CoM gap closes to ``PULLIN_GAP`` of g.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from .model import GyroscopeROM
from .statics import static_equilibrium

#: Remaining CoM gap (fraction of g) at which a transient is declared pulled in.
PULLIN_GAP = 0.01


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
    # step started on an orbit that no longer exists was declared steady after 10 periods.
    # 0 gives the plain estimate
    min_ratio: float | None = None

    def __post_init__(self) -> None:
        if self.start not in ("linear", "rest"):
            raise ValueError(f"start = {self.start!r}: must be 'linear' or 'rest'")
        if self.min_ratio is not None and not (0.0 <= self.min_ratio < 1.0):
            raise ValueError(f"min_ratio = {self.min_ratio!r}: must be in [0, 1)")
        if not (0 < self.tol < 1):
            raise ValueError(f"tol = {self.tol!r}: must be in (0, 1)")
        if self.max_periods < self.min_periods or self.min_periods < 2:
            raise ValueError(f"min_periods = {self.min_periods}, max_periods = {self.max_periods}:"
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

    def to_dict(self) -> dict:
        return {"outcome": self.outcome, "freq_hz": self.freq_hz, "periods": self.periods,
                "p_max": self.p_max, "p_min": self.p_min, "q_max": self.q_max, "q_min": self.q_min,
                "message": self.message}


def linear_response_state(rom: GyroscopeROM, par: np.ndarray) -> np.ndarray:
    """State at t = 0 on the steady response of the ROM linearised about its statics.

    The drive force's first harmonic 2 nu V_DC v_ac cos(om_e t) e_d/(1-u_q)^2 is applied to
    the linearised equations of (R5): complex amplitudes Z from
    (K_t - w^2 M + i w (C - Om Gy)) Z = F (a 2x2 solve for N = 1).
    """
    om_e, v_ac, v_dc = par
    st = static_equilibrium(rom, v_dc)
    n = rom.n_dof
    if not st.has_equilibrium:
        return np.zeros(2 * n)
    w = om_e
    if rom.n_modes == 1:
        c = rom.coeffs
        p0, q0 = st.sense.coordinate, st.drive.coordinate
        kp, kq = rom.linear_stiffness(p0, q0, v_dc)
        g = c.gyro * c.omega
        dyn = np.array([[kp - w * w * c.m_p + 1j * w * c.c_p, -1j * w * g],
                        [1j * w * g, kq - w * w * c.m_q + 1j * w * c.c_q]])
        force = np.array([0.0, 2 * c.nu * c.psi_com * v_dc * v_ac / (1 - c.psi_com * q0) ** 2])
        z0 = np.array([p0, q0])
    else:
        s = rom.system
        z0 = st.coordinates()
        u_d = rom.com_gap_fraction(np.concatenate([z0, np.zeros(n)]))[1]
        dyn = (rom.tangent_stiffness(z0, v_dc) - w * w * s.mass
               + 1j * w * (s.damping - rom.coeffs.omega * s.gyro))
        force = 2 * rom.coeffs.nu * v_dc * v_ac / (1 - u_d) ** 2 * s.e_d
    amp = np.linalg.solve(dyn, force)
    return np.concatenate([z0 + amp.real, (1j * w * amp).real])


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


def simulate_steady(rom: GyroscopeROM, freq_hz: float, v_ac_v: float | None = None,
                    v_dc_v: float | None = None, x0: np.ndarray | None = None,
                    options: SimulationOptions = SimulationOptions()) -> SteadyState:
    """Integrate the forced ROM at ``freq_hz`` until steady state (or pull-in)."""
    if not np.isfinite(freq_hz) or freq_hz <= 0:
        raise ValueError(f"freq_hz = {freq_hz!r}: must be a finite positive frequency")
    par = rom.par(freq_hz, v_ac_v, v_dc_v)
    if x0 is None:
        x0 = linear_response_state(rom, par) if options.start == "linear" else _rest_state(rom, par)
    x = np.asarray(x0, dtype=float)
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
            scale = max(ext[0] - ext[1], ext[2] - ext[3], 1e-300)
            deltas.append(np.max(np.abs(np.subtract(ext, hist[-1]))) / scale)
        hist.append(ext)
        if n + 1 >= options.min_periods and len(deltas) >= 3 and _remaining(deltas, r_min) < options.tol:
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


def _remaining(deltas: list[float], r_min: float = 0.0) -> float:
    """Aitken estimate of the distance to the limit from the last per-period changes; the
    ratio is at least ``r_min``."""
    d0, d1, d2 = deltas[-3:]
    if d2 == 0.0:
        return 0.0
    r = max(d1 / d0 if d0 > 0 else 1.0, d2 / d1 if d1 > 0 else 1.0, r_min)
    if r >= 1.0:
        return np.inf
    return d2 * r / (1.0 - r)


def _rest_state(rom: GyroscopeROM, par: np.ndarray) -> np.ndarray:
    """At rest at the static equilibrium under V_DC (or undeflected if there is none)."""
    st = static_equilibrium(rom, par[2])
    if not st.has_equilibrium:
        return np.zeros(rom.state_size)
    return np.concatenate([st.coordinates(), np.zeros(rom.n_dof)])


def frequency_sweep(rom: GyroscopeROM, freqs_hz: np.ndarray, v_ac_v: float | None = None,
                    v_dc_v: float | None = None,
                    options: SimulationOptions = SimulationOptions()) -> list[SteadyState]:
    """Stepped sweep: each frequency starts from the previous steady state (the order of
    ``freqs_hz`` sets the direction, up or down), the first from ``options.start``.
    A pulled-in step ends the sweep (later frequencies are not run)."""
    out: list[SteadyState] = []
    x = None
    for f in np.asarray(freqs_hz, dtype=float):
        res = simulate_steady(rom, float(f), v_ac_v, v_dc_v, x0=x, options=options)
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
