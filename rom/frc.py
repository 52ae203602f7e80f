"""The gyroscope's frequency-response curves (FRC) and fold map, built on rom.continuation.

The ROM (R5; R1-R2 for one mode) becomes a :class:`~rom.continuation.PeriodicForcedProblem` with
parameters (om_e, v_ac, v_dc) and period 2 pi / om_e (nondimensional time). Results are
converted to SI here: frequencies in Hz, voltages in V; p, q stay in gap units.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from .errors import UsageError
from .continuation import (Collocation, ContinuationOptions, PeriodicForcedProblem, Shooting,
                           amplitude_homotopy, continuation, fold_continuation, periodic_orbit)
from .frequencies import linear_frequencies
from .model import PAR_NAMES, GyroscopeROM
from .simulate import start_state

class NoFoldError(UsageError):
    """The FRC at the fold map's start value has no fold to continue (``reason``: why)."""

    def __init__(self, second: str, start_v: float, reason: str = ""):
        self.second, self.start_v, self.reason = second, start_v, reason
        super().__init__(f"no fold on the FRC at {second} = {start_v} V" + (f" ({reason})" if reason else ""))


#: Failures of the start solvers (Newton: RuntimeError/NumericalFailure; the variational
#: integration: FloatingPointError; a singular Jacobian: LinAlgError).
START_FAILURES = (RuntimeError, ArithmeticError, np.linalg.LinAlgError)

#: An orbit whose CoM comes closer to an electrode than this fraction of g ends the branch.
DEFAULT_GAP_LIMIT = 0.9


def gyroscope_problem(rom: GyroscopeROM) -> PeriodicForcedProblem:
    """The forced ROM as a continuation problem (vectorised evaluation for collocation)."""
    return PeriodicForcedProblem(rom.rhs, rom.jac_x, rom.jac_par, n=rom.state_size, par_names=PAR_NAMES,
                                 period="om_e", dfdt=rom.jac_t, vectorized=True, name="gyroscope ROM",
                                 point=rom.point_derivatives)


@dataclass(frozen=True)
class FrcOptions:
    """Range, discretisation and resolution of an FRC.

    freq_min_hz/freq_max_hz default to +-``span`` around the drive resonance (gyroscopic,
    at V_DC). ``max_step_hz`` bounds the frequency change between points.
    """

    freq_min_hz: float | None = None
    freq_max_hz: float | None = None
    span: float = 0.03
    discretisation: str = "collocation"   # or "shooting"
    ntst: int = 40
    ncol: int = 5
    max_step_hz: float | None = None        # default: range / 150
    gap_limit: float = DEFAULT_GAP_LIMIT
    max_points: int = 2000
    sweep: str = "up"                       # "down": start at freq_max_hz, continue to lower frequencies

    def __post_init__(self) -> None:
        if self.discretisation not in ("collocation", "shooting"):
            raise UsageError(f"discretisation = {self.discretisation!r}: must be 'collocation' or 'shooting'")
        if self.sweep not in ("up", "down"):
            raise UsageError(f"sweep = {self.sweep!r}: must be 'up' or 'down'")
        if not 0 < self.span < 0.5:
            raise UsageError(f"span = {self.span!r}: must be in (0, 0.5)")
        if not 0 < self.gap_limit <= 1:
            raise UsageError(f"gap_limit = {self.gap_limit!r}: must be in (0, 1]")
        for name in ("freq_min_hz", "freq_max_hz", "max_step_hz"):
            v = getattr(self, name)
            if v is not None and not (np.isfinite(v) and v > 0):
                raise UsageError(f"{name} = {v!r}: must be a positive frequency in Hz")
        if self.freq_min_hz is not None and self.freq_max_hz is not None and self.freq_min_hz >= self.freq_max_hz:
            raise UsageError(f"freq_min_hz = {self.freq_min_hz} must be below freq_max_hz = {self.freq_max_hz}")

    def discretise(self):
        if self.discretisation == "collocation":
            return Collocation(ntst=self.ntst, m=self.ncol)
        return Shooting(nseg=10, method="rk8", nsteps=60)  # fixed-step RK8: 600 steps per period


@dataclass
class FrcPoint:
    freq_hz: float
    p_max: float
    p_min: float
    q_max: float
    q_min: float
    stable: bool
    multipliers: list  # [[re, im], ...]

    def to_dict(self) -> dict:
        return self.__dict__.copy()


@dataclass
class FrcCurve:
    """One frequency-response curve at fixed v_ac: points and special points, SI."""

    vac_v: float
    points: list[FrcPoint]
    special_points: list[dict]
    stop_reason: str
    discretisation: str
    elapsed_s: float
    branch: object = field(repr=False, default=None)  # the engine's Branch (nondimensional); None: no start

    def to_dict(self) -> dict:
        return {"vac_v": self.vac_v, "points": [p.to_dict() for p in self.points],
                "special_points": self.special_points, "stop_reason": self.stop_reason,
                "discretisation": self.discretisation, "elapsed_s": self.elapsed_s}

    def folds(self) -> list[dict]:
        return [sp for sp in self.special_points if sp["type"] == "fold"]

    def array(self, key: str) -> np.ndarray:
        return np.array([getattr(p, key) for p in self.points])


def default_range_hz(rom: GyroscopeROM, span: float = 0.03) -> tuple[float, float]:
    """+-span around the drive axis's linear (gyroscopic) resonance at V_DC."""
    f = linear_frequencies(rom.params, rom)["drive_hz"]
    return f * (1 - span), f * (1 + span)


def _mults(mu) -> list:
    return [[float(np.real(z)), float(np.imag(z))] for z in np.asarray(mu)]


def _gap_stop(rom: GyroscopeROM, limit: float):
    def stop(pt):
        u = max(rom.com_max_bound(pt.xmax[:rom.n_dof], pt.xmin[:rom.n_dof]))  # exact for N = 1
        if u >= limit:
            return (f"pull-in: the orbit's CoM deflection reached {u:.3f} g "
                    f"(limit {limit:g} g) at {float(rom.hz_from_om(pt.par)):.6f} Hz")
        return None
    return stop


def _special(rom: GyroscopeROM, sp) -> dict:
    d = {"type": sp.type, "freq_hz": float(rom.hz_from_om(sp.params[0])),
         "vac_v": float(sp.params[1]), "vdc_v": float(sp.params[2]),
         "p_max": float(sp.xmax[0]), "p_min": float(sp.xmin[0]),
         "q_max": float(sp.xmax[1]), "q_min": float(sp.xmin[1]),
         "multipliers": _mults(sp.multipliers)}
    return d


def start_orbit(rom: GyroscopeROM, par: np.ndarray, disc, problem: PeriodicForcedProblem | None = None):
    """Unknowns of the periodic orbit at ``par``: Newton from the linear response, else
    homotopy in v_ac from 0 (the unforced static state)."""
    problem = problem or gyroscope_problem(rom)
    # N > 1: the higher modes make adaptive DOP853 with variational equations slow; a start
    # needs no more than fixed-step RK8 (120 N steps per period), the corrector refines it
    shooting = None if rom.n_modes == 1 else Shooting(nseg=10, method="rk8", nsteps=12 * rom.n_modes)
    try:
        # the linear response, or rest where that orbit nears the gap (simulate.start_state)
        x0 = periodic_orbit(problem, par, x_guess=start_state(rom, par).x, shooting=shooting)
        return disc.unknowns_from_orbit(problem, x0, par)
    except START_FAILURES:
        u, _ = amplitude_homotopy(problem, par, "v_ac", disc,
                                  options=ContinuationOptions(ds=0.05, ds_max=0.2))
        return u


def frequency_response(rom: GyroscopeROM, v_ac_v: float, options: FrcOptions = FrcOptions()) -> FrcCurve:
    """FRC of p and q in the excitation frequency at fixed v_ac (V), at the ROM's operating
    point (its two biases and spin: rom.par)."""
    v_ac = float(v_ac_v)
    if not np.isfinite(v_ac):
        raise UsageError(f"v_ac_v = {v_ac!r}: must be finite")
    lo_def, hi_def = default_range_hz(rom, options.span)
    f_lo = options.freq_min_hz or lo_def
    f_hi = options.freq_max_hz or hi_def
    if f_lo >= f_hi:
        raise UsageError(f"frequency range [{f_lo}, {f_hi}] Hz is empty")
    problem = gyroscope_problem(rom)
    disc = options.discretise()
    down = options.sweep == "down"
    f_start = f_hi if down else f_lo
    par0 = rom.par(f_start, v_ac)
    t_start = time.perf_counter()
    try:
        u0 = start_orbit(rom, par0, disc, problem)
    except START_FAILURES as exc:
        # neither Newton from the linear response nor the homotopy from v_ac = 0 reaches an
        # orbit: an outcome (near static or dynamic pull-in), the curve has no points
        return FrcCurve(v_ac, [], [], f"no orbit reachable at {f_start:.6f} Hz (start failed: {exc})", disc.name,
                        time.perf_counter() - t_start, None)
    om_lo, om_hi = float(rom.om_from_hz(f_lo)), float(rom.om_from_hz(f_hi))
    max_step = float(rom.om_from_hz(options.max_step_hz or (f_hi - f_lo) / 150))
    # ds is measured in the weighted (orbit, parameter) norm, where the orbit dominates near
    # resonance: cap the frequency change per step by max_dpar instead (the curve's resolution)
    opts = ContinuationOptions(ds=max_step, ds_max=0.05, ds_min=1e-9, direction=-1 if down else 1,
                               par_min=om_lo * (1 - 1e-12), par_max=om_hi * (1 + 1e-12) if down else om_hi,
                               max_dpar=max_step,
                               max_steps=options.max_points, stop=_gap_stop(rom, options.gap_limit))
    br = continuation(problem, u0, par0, "om_e", disc, opts)
    hz = rom.hz_from_om
    n_inside, stop_reason = _inside_gap(rom, br, options.gap_limit)
    points = [FrcPoint(float(hz(br.par[k])), float(br.xmax[k, 0]), float(br.xmin[k, 0]),
                       float(br.xmax[k, 1]), float(br.xmin[k, 1]), bool(br.stable[k]),
                       _mults(br.multipliers[k])) for k in range(n_inside)]
    specials = [_special(rom, sp) for sp in br.special_points]
    return FrcCurve(v_ac, points, specials, stop_reason, disc.name, br.elapsed_s, br)


def _inside_gap(rom: GyroscopeROM, br, limit: float) -> tuple[int, str]:
    """(number of leading branch points whose orbit's CoM stays below ``limit`` g, stop
    reason). The engine stores the point its stop predicate (_gap_stop) rejects: that point
    and any after it are no result; the branch ends there with a "pull-in" stop reason (at
    the start orbit: no orbit within the gap)."""
    nd = rom.n_dof
    for k in range(len(br)):
        u = max(rom.com_max_bound(br.xmax[k, :nd], br.xmin[k, :nd]))
        if not np.isfinite(u) or u >= limit:
            f = float(rom.hz_from_om(br.par[k]))
            if k == 0:
                return 0, (f"pull-in: no orbit within the gap at the start ({f:.6f} Hz): the orbit found "
                           f"reaches {u:.3f} g (limit {limit:g} g)")
            reason = br.stop_reason if br.stop_reason.startswith("pull-in") else (
                f"pull-in: the orbit's CoM deflection reached {u:.3f} g (limit {limit:g} g) at {f:.6f} Hz")
            return k, reason
    return len(br), br.stop_reason


@dataclass
class FoldMap:
    """Fold curves in the plane (excitation frequency, second parameter): the region of
    bistability lies between the two fold curves, which meet at the cusp."""

    second: str                # "v_ac" or "v_dc"
    fixed: dict                # the other parameters, SI
    curves: list[dict]         # {"label", "freq_hz": [...], "<second>_v": [...], "stop_reasons"}
    cusp: dict | None          # {"freq_hz", "<second>_v"} where the two folds merge
    elapsed_s: float

    def to_dict(self) -> dict:
        return {"second": self.second, "fixed": self.fixed, "curves": self.curves, "cusp": self.cusp,
                "elapsed_s": self.elapsed_s}


def fold_map(rom: GyroscopeROM, second: str = "v_ac", start_v: float = 1.0, bounds_v: tuple[float, float] = (0.0, 2.0),
             options: FrcOptions = FrcOptions()) -> FoldMap:
    """Two-parameter continuation of the FRC's folds in (om_e, ``second``).

    The folds of the FRC at ``second = start_v`` are continued down to the cusp and up to
    ``bounds_v[1]`` (volts). For ``second = "v_dc"`` the drive level is the ROM's v_ac
    (rom.params.v_ac_v; another: ``rom.at_operating_point(v_ac_v=...)``); its drive-bias
    offset v_dc_drive_v - v_dc_v stays fixed while v_dc moves.
    """
    if second not in ("v_ac", "v_dc"):
        raise UsageError(f"second = {second!r}: must be 'v_ac' or 'v_dc'")
    lo_v, hi_v = bounds_v
    if not lo_v <= start_v <= hi_v:
        raise UsageError(f"start_v = {start_v}: must lie in [{lo_v}, {hi_v}] V")
    t0 = time.perf_counter()
    problem = gyroscope_problem(rom)
    if second == "v_ac":
        curve = frequency_response(rom, start_v, options)
        fixed = {"v_dc_v": rom.params.v_dc_v}
        if not rom.params.equal_biases:
            fixed["v_dc_drive_v"] = rom.params.v_dc_drive_v
    else:
        vac, offset = rom.params.v_ac_v, rom.params.v_dc_drive_v - rom.params.v_dc_v
        curve = frequency_response(rom.at_operating_point(v_dc_v=start_v, v_dc_drive_v=start_v + offset), vac,
                                   options)
        fixed = {"v_ac_v": vac}
    if curve.branch is None:
        raise NoFoldError(second, start_v, curve.stop_reason)
    folds = [sp for sp in curve.branch.special_points if sp.type == "fold"]
    if not folds:
        raise NoFoldError(second, start_v, f"the branch ends: {curve.stop_reason}")
    om_lo, om_hi = curve.branch.par.min(), curve.branch.par.max()
    bounds = {"om_e": (om_lo, om_hi), second: (lo_v, hi_v)}
    disc = options.discretise()
    # steps: fold curves are smooth; the voltage direction dominates the arclength
    copts = ContinuationOptions(ds=0.02, ds_max=0.05, ds_min=1e-8, max_steps=400)
    curves, cusps = [], []
    key = f"{second}_v"
    for i, fold in enumerate(folds):
        parts, reasons = [], []
        for direction in (-1, 1):
            fc = fold_continuation(problem, fold, ("om_e", second), disc, options=copts,
                                   bounds=bounds, direction=direction)
            seg = np.column_stack([fc.par_a, fc.par_b])
            parts.append(seg[::-1] if direction == -1 else seg[1:])
            reasons.append(fc.stop_reason)
            cusps += [sp for sp in fc.special_points if sp.type == "cusp"]
        pts = np.vstack(parts)
        curves.append({"label": f"fold {i + 1} (from {float(rom.hz_from_om(fold.par)):.3f} Hz)",
                       "freq_hz": [float(rom.hz_from_om(a)) for a in pts[:, 0]],
                       key: [float(b) for b in pts[:, 1]], "stop_reasons": reasons})
    cusp = None
    if cusps:
        sp = cusps[0]
        cusp = {"freq_hz": float(rom.hz_from_om(sp.params[0])), key: float(sp.params[problem.index(second)])}
    return FoldMap(second, fixed, curves, cusp, time.perf_counter() - t0)

