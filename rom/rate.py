"""Rate response of the gyroscope ROM: the sense response against the base rotation rate Omega
at a fixed drive frequency and level, by continuation of the periodic orbit in Omega with the
engine's one driver (rom.continuation), and the scale factor, nonlinearity and quadrature part.

Omega is the ROM parameter ``om`` = kappa Omega (rom.model.PAR_NAMES), with its exact
derivative: d/dOm of -M^-1 (K - Om^2 S) z - M^-1 (C - Om Gy) z' (R5), the centrifugal and
gyroscopic terms (GyroscopeROM.jac_par). The forcing period 2 pi / om_e does not depend on it.

First harmonics (docs/rom-derivation.md, section 12): of the beam-end deflection p = v(L)/g and
of the tip-body CoM deflection u_s = e_s . z (sense) and u_d = e_d . z (drive), from the orbit on
a uniform grid of RATE_SAMPLES points per period (discrete Fourier coefficient X_1 = (2/K)
sum_k x_k exp(-i om_e t_k)). The sense phase is taken against the drive CoM displacement's first
harmonic: the rate part of the sense signal is in phase with the drive velocity (phase +pi/2),
the quadrature part with the drive displacement (phase 0).

Scale factor: least-squares line through zero of the sense CoM amplitude over 0 <= Omega <=
``fit_max_rad_s``; nonlinearity: the largest deviation from it over that range, in ppm of the
fit's full-scale output SF * Omega_fs (Omega_fs the largest rate in the range).
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field

import numpy as np

from .continuation import Collocation, ContinuationOptions, continuation
from .errors import UsageError
from .frc import START_FAILURES, gyroscope_problem, start_orbit
from .frequencies import linear_frequencies
from .model import GyroscopeROM

#: samples per period of the orbit for its first harmonic (collocation polynomials of degree 5 on
#: 40 intervals: the harmonic is exact to the discretisation with 8 samples per interval)
RATE_SAMPLES = 320
#: The sense phase is defined (else nan) only where the orbit solve resolves the sense first
#: harmonic: |X_1(u_s)| above the continuation's relative Newton tolerance (newton_tol,
#: ContinuationOptions: the corrector stops once its step is below newton_tol |u|) times the
#: orbit's largest coordinate |z|_max (gap units, the static offset at small drive). A smaller
#: harmonic is not a computed value. At Omega = 0 the sense plane is unforced (the planes couple
#: through Omega only, R5): its harmonic is round-off, 7e-19 .. 7e-16 g of a 1e-2 g state
#: depending on the BLAS, 1e-16 .. 7e-14 of |z|_max, far below the 1e-10 floor.
#: continuation points at least per fit range (the step in Omega is at most range / this)
POINTS_PER_RANGE = 40


@dataclass(frozen=True)
class RateOptions:
    """Drive amplitude (V), rates (rad/s), drive frequency (Hz; None: the drive resonance at
    the operating point) and collocation mesh of a rate response."""

    v_ac_v: float
    omega_max_rad_s: float = 100.0
    fit_max_rad_s: float | None = None      # default: omega_max_rad_s
    freq_hz: float | None = None
    ntst: int = 40
    ncol: int = 5

    def __post_init__(self) -> None:
        if not (np.isfinite(self.omega_max_rad_s) and self.omega_max_rad_s > 0):
            raise UsageError(f"--omega-max = {self.omega_max_rad_s!r}: must be a positive rate in rad/s")
        fit = self.fit_max_rad_s
        if fit is not None and not (np.isfinite(fit) and 0 < fit <= self.omega_max_rad_s):
            raise UsageError(f"--fit-max = {fit!r}: must be in (0, --omega-max = {self.omega_max_rad_s!r}] rad/s")
        if self.freq_hz is not None and not (np.isfinite(self.freq_hz) and self.freq_hz > 0):
            raise UsageError(f"--freq-hz = {self.freq_hz!r}: must be a positive frequency in Hz")
        if not np.isfinite(self.v_ac_v):
            raise UsageError(f"--vac = {self.v_ac_v!r}: must be finite")


@dataclass
class RatePoint:
    """One orbit of the rate response. Amplitudes: first harmonics (m and gap units g), CoM and
    beam end; phase: sense against the drive CoM displacement (rad); in-phase / quadrature:
    sense CoM components along the drive velocity / the drive displacement (m)."""

    omega_rad_s: float
    sense_amplitude_m: float
    sense_amplitude_gap: float
    sense_end_amplitude_m: float
    sense_end_amplitude_gap: float
    sense_phase_rad: float
    sense_rate_part_m: float
    sense_quadrature_part_m: float
    drive_amplitude_m: float
    drive_amplitude_gap: float
    drive_end_amplitude_m: float
    p_max: float
    p_min: float
    q_max: float
    q_min: float
    stable: bool


@dataclass
class RateResponse:
    """Rate response at one drive frequency and level, with its fit (SI)."""

    freq_hz: float
    v_ac_v: float
    fit_max_rad_s: float
    points: list[RatePoint]
    scale_factor_m_per_rad_s: float
    scale_factor_per_rad_s: float          # CoM, gap units per rad/s
    nonlinearity_ppm: float
    quadrature_m_per_rad_s: float          # line through zero of the quadrature part
    rate_part_m_per_rad_s: float           # ... and of the rate (in-phase) part
    stop_reason: str
    elapsed_s: float
    special_points: list[dict] = field(default_factory=list)

    def to_dict(self) -> dict:
        return asdict(self)     # points as dicts

    def array(self, key: str) -> np.ndarray:
        return np.array([getattr(p, key) for p in self.points])


def first_harmonics(rom: GyroscopeROM, disc, problem, u: np.ndarray, par: np.ndarray) -> dict[str, complex]:
    """Complex first-harmonic amplitudes X_1 (x = Re(X_1 e^{i om_e t}) + ...) of p, q (beam end)
    and u_s, u_d (CoM), gap units, of the orbit with unknowns u at par."""
    s = np.arange(RATE_SAMPLES) / RATE_SAMPLES
    x = disc.orbit(problem, u, par, s)                      # (K, 4N)
    z = x[:, :rom.n_dof].T
    e = np.exp(-2j * np.pi * s)
    sys = rom.system
    series = {"p": z[0], "q": z[1], "u_s": sys.e_s @ z, "u_d": sys.e_d @ z}
    return {k: complex(2.0 * np.mean(v * e)) for k, v in series.items()}


def sense_phase(h: dict[str, complex], floor: float) -> float:
    """Phase (rad) of the sense CoM harmonic h["u_s"] against the drive CoM displacement's
    h["u_d"]; nan where |h["u_s"]| <= ``floor`` (gap units: not resolved, see PHASE rule above)."""
    ref = h["u_d"] / abs(h["u_d"]) if h["u_d"] != 0 else 1.0
    rel = h["u_s"] / ref
    return float(np.angle(rel)) if abs(rel) > floor else float("nan")


def resolution_floor(rom: GyroscopeROM, xmax, xmin, newton_tol: float) -> float:
    """newton_tol |z|_max (gap units): the smallest harmonic the orbit solve resolves."""
    nd = rom.n_dof
    return float(newton_tol * max(np.max(np.abs(xmax[:nd])), np.max(np.abs(xmin[:nd]))))


def _point(rom: GyroscopeROM, h: dict[str, complex], om: float, xmax, xmin, stable: bool,
           newton_tol: float) -> RatePoint:
    g = rom.params.gap_m
    ref = h["u_d"] / abs(h["u_d"]) if h["u_d"] != 0 else 1.0
    rel = h["u_s"] / ref                                    # sense against the drive displacement
    phase = sense_phase(h, resolution_floor(rom, xmax, xmin, newton_tol))
    return RatePoint(float(om / rom.kappa_s), abs(h["u_s"]) * g, abs(h["u_s"]), abs(h["p"]) * g, abs(h["p"]),
                     phase, float(rel.imag) * g, float(rel.real) * g, abs(h["u_d"]) * g,
                     abs(h["u_d"]), abs(h["q"]) * g, float(xmax[0]), float(xmin[0]), float(xmax[1]),
                     float(xmin[1]), bool(stable))


def line_through_zero(x: np.ndarray, y: np.ndarray) -> float:
    """Least-squares slope of y = k x (no offset)."""
    return float(np.dot(x, y) / np.dot(x, x))


def nonlinearity_ppm(omega: np.ndarray, amp: np.ndarray, slope: float) -> float:
    """Largest |amp - slope omega| over the points, in ppm of slope * max(omega)."""
    return float(np.max(np.abs(amp - slope * omega)) / (abs(slope) * np.max(omega)) * 1e6)


def rate_response(rom: GyroscopeROM, options: RateOptions) -> RateResponse:
    """Sense response against Omega in [0, omega_max] by continuation in ``om`` (see module),
    at the ROM's two biases."""
    f = options.freq_hz or linear_frequencies(rom.params, rom)["drive_hz"]
    v_ac = float(options.v_ac_v)
    fit_max = options.fit_max_rad_s or options.omega_max_rad_s
    problem, disc = gyroscope_problem(rom), Collocation(ntst=options.ntst, m=options.ncol)
    par0 = rom.par_at(f, rom.params.operating.replace(v_ac_v=v_ac, omega_rad_s=0.0))
    t0 = time.perf_counter()
    try:
        u0 = start_orbit(rom, par0, disc, problem)
    except START_FAILURES as exc:
        return _empty(f, v_ac, fit_max, f"no orbit reachable at Omega = 0 (start failed: {exc})",
                      time.perf_counter() - t0)
    om_max = rom.kappa_s * options.omega_max_rad_s
    step = rom.kappa_s * fit_max / POINTS_PER_RANGE
    opts = ContinuationOptions(ds=step, ds_max=0.05, ds_min=1e-12, direction=1, par_min=-1e-9 * om_max,
                               par_max=om_max, max_dpar=step, max_steps=20 * POINTS_PER_RANGE)
    br = continuation(problem, u0, par0, "om", disc, opts)
    points = [_point(rom, first_harmonics(rom, disc, problem, br.u[k], br.params[k]), br.par[k], br.xmax[k],
                     br.xmin[k], br.stable[k], opts.newton_tol) for k in range(len(br))]
    res = _fitted(f, v_ac, fit_max, points, br.stop_reason, time.perf_counter() - t0)
    res.special_points = [{"type": sp.type, "omega_rad_s": float(sp.par / rom.kappa_s)} for sp in br.special_points]
    return res


def _fitted(f: float, v_ac: float, fit_max: float, points: list[RatePoint], stop: str, wall: float) -> RateResponse:
    om = np.array([p.omega_rad_s for p in points])
    sel = (om > 0) & (om <= fit_max * (1 + 1e-9))
    if np.count_nonzero(sel) < 2:
        return _empty(f, v_ac, fit_max, f"fewer than 2 orbits with 0 < Omega <= {fit_max:g} rad/s ({stop})", wall,
                      points)
    o = om[sel]
    col = {k: np.array([getattr(p, k) for p in points])[sel] for k in
           ("sense_amplitude_m", "sense_amplitude_gap", "sense_quadrature_part_m", "sense_rate_part_m")}
    sf = line_through_zero(o, col["sense_amplitude_m"])
    return RateResponse(f, v_ac, fit_max, points, sf, line_through_zero(o, col["sense_amplitude_gap"]),
                        nonlinearity_ppm(o, col["sense_amplitude_m"], sf),
                        line_through_zero(o, col["sense_quadrature_part_m"]),
                        line_through_zero(o, col["sense_rate_part_m"]), stop, wall)


def _empty(f, v_ac, fit_max, reason, wall, points=()) -> RateResponse:
    nan = float("nan")
    return RateResponse(f, v_ac, fit_max, list(points), nan, nan, nan, nan, nan, reason, wall)
