"""AUTO-07p bridge: periodic orbits of periodically forced ODEs, continued by AUTO-07p.

Generic (knows nothing of gyroscopes; validation.adapters.gyroscope_auto builds the ROM as a system).  It runs AUTO-07p through the optional PyPI package
``bifpy`` (which vendors AUTO-07p and compiles it with gfortran at install time) on

    x' = f(t, x, p),      the forcing entering only through cos(omega t) and sin(omega t),

using the standard autonomous trick: the stable oscillator

    u' = u + omega v - u (u^2 + v^2),     v' = -omega u + v - v (u^2 + v^2)

has the attracting periodic solution u = sin(omega t), v = cos(omega t); it is appended to
the n original states and cos(omega t), sin(omega t) in the forcing are replaced by v, u.
The extended autonomous system (n + 2 states) is continued with AUTO's periodic-orbit
problem type (IPS=2, ISP=2: folds LP, period doublings PD, torus TR and branch points BP
are detected), the free parameters being the continued one and the period PAR(11).

The right-hand side is given as a :class:`ForcedODE`: either a Python callable
``rhs(x, p, c, s)`` (x the state sequence, p a mapping parameter name -> value,
c = cos(omega t), s = sin(omega t)) built only from arithmetic and ``math``/numpy
elementary functions with no branching on values -- exactly what bifpy's
``transpile=True`` can trace symbolically (sympy) into Fortran, with an exact analytic
Jacobian -- or, more conveniently, by :meth:`ForcedODE.from_expressions` from expression
strings plus a dict of float constants (baked into the Fortran bit-exactly) and a dict of
(continuable) parameters, the time dependence written as ``cos(omega*t)``, ``sin(2*omega*t)``,
``cos(omega*t + phi)``, ... (any integer harmonic) or with the symbols ``cos_wt``/``sin_wt``.

Entry points: :func:`frequency_response` (optional homotopy in the forcing amplitude from 0
at fixed frequency, then continuation in the frequency, one or both directions) and
:func:`continue_orbits` (one AUTO run in any parameter, from a start orbit made by
:func:`start_from_equilibrium`, :func:`start_from_linear_response`,
:func:`start_from_time_series`, or from a saved point of an earlier branch).

Per point the result gives the continued parameters, the period, the L2 norm, max and min
of every original state component over the orbit (the collocation polynomials maximised,
not just the mesh values), AUTO's stability and Floquet multipliers, and the labelled
special points.  bifpy is imported lazily: without it every entry point raises ImportError
with :data:`AUTO_MISSING_MESSAGE`.

Runtime needs (bifpy 0.3.0): gfortran on PATH (``transpile=True`` compiles and links one
small Fortran file per AUTO run against bifpy's bundled libbifpy.a, ~0.3 s), a writable
temporary directory (``tempfile.mkdtemp(prefix="bifpy-")``, i.e. $TMPDIR or /tmp; removed
after a successful run, left in place after a failed one unless ``keep_failed=False``);
no environment variables.  ``transpile=False`` uses bifpy's ctypes callbacks in a forked
subprocess instead: no compilation, but ~10x slower, and AUTO finite-differences the
Jacobian.

Things AUTO-07p does that the caller must know (all measured, see tests/test_auto07p.py):

- Output has 11 significant digits (fort.7/fort.8 format): parameters, extrema and restart
  data are rounded to ~5e-12 relative.  The fold frequencies themselves come out to that
  floor (LP location is quadratic in the location error); the orbit extrema at an LP are
  linear in it and need EPSS <= 1e-8 for ~1e-9.
- A cold start's first point is the starting data, not Newton-corrected: the bridge drops it.
- The end point at a parameter bound is the first step beyond it (not located).
- PD and TR are detected through the one non-trivial multiplier closest to the unit circle
  only: another multiplier closer to the circle than the crossing one on both neighbouring
  steps (a lightly damped second mode, |mu| ~ 1 - pi/Q) masks the crossing and AUTO
  labels nothing.  Symmetry-breaking branch points of periodic orbits (a multiplier
  through +1 with the parameter monotone) were not labelled either, and an LP whose
  location fails ("Possible special point" in fort.9, e.g. on a too coarse mesh) is
  dropped silently.  The bridge audits every branch from the multipliers and the
  parameter's turning points and lists such crossings in ``AutoBranch.unlabelled``.
- Fort.9 multipliers have 6 significant digits.

API: ``ForcedODE(state_names, rhs, parameters, frequency)`` /
``ForcedODE.from_expressions(state_names, expressions, parameters, constants, frequency,
time, auxiliaries)``; ``frequency_response(system, omega_range, *, omega_start, amplitude,
amplitude_target, start, x_guess, options, homotopy_options, label_at) -> AutoBranch``;
``continue_orbits(system, parameter, bounds, start, direction, options, stop_at, label_at,
max_steps) -> AutoBranch``; starts ``start_from_equilibrium``,
``start_from_linear_response``, ``start_from_time_series``; ``AutoOptions`` for AUTO's
constants.
"""

from __future__ import annotations

import math
import os
import shutil
import time as _time
from dataclasses import dataclass, field, replace
from typing import Callable, Mapping, Sequence

import numpy as np
from scipy.interpolate import CubicSpline

__all__ = [
    "AUTO_MISSING_MESSAGE",
    "auto_available",
    "ForcedODE",
    "AutoOptions",
    "StartOrbit",
    "AutoPoint",
    "SpecialPoint",
    "AutoBranch",
    "AutoRunInfo",
    "UnlabelledCrossing",
    "AutoRunError",
    "start_from_equilibrium",
    "start_from_linear_response",
    "start_from_time_series",
    "continue_orbits",
    "frequency_response",
]

AUTO_MISSING_MESSAGE = (
    "AUTO-07p cross-check needs the optional extra 'auto' (pip install 'gyroval[auto]') "
    "and gfortran"
)

PERIOD_INDEX = 11  # AUTO's PAR(11): the period of a periodic orbit (IPS=2)
# PAR indices given to the user's parameters: PAR(1) is the frequency; 11 (period) and
# 12-14 (used by AUTO internally for torus angle / time) are skipped.
_FREE_INDICES = tuple(range(2, 11)) + tuple(range(15, 37))

# AUTO's TY codes for periodic orbits (and the algebraic codes, for completeness).
_TYPE_CODES = {5: "LP", 2: "LP", 6: "BP", 1: "BP", 7: "PD", 8: "TR", 9: "EP",
               -9: "MX", -4: "UZ", 4: "", 0: ""}


def _import_auto():
    """bifpy.auto, or ImportError with AUTO_MISSING_MESSAGE."""
    try:
        from bifpy import auto  # noqa: PLC0415  (optional dependency, imported lazily)
    except ImportError as exc:  # pragma: no cover - exercised only without the extra
        raise ImportError(AUTO_MISSING_MESSAGE) from exc
    return auto


def auto_available(transpile: bool = True) -> bool:
    """True if bifpy imports (and, for ``transpile=True``, gfortran is on PATH)."""
    try:
        _import_auto()
    except ImportError:
        return False
    return (not transpile) or shutil.which("gfortran") is not None


# ---------------------------------------------------------------------------------------
# The system
# ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ForcedODE:
    """x' = rhs(x, p, cos(omega t), sin(omega t)) with named states and parameters.

    rhs(x, p, c, s) -> sequence of n values; x is a sequence of the n states, p a mapping
    name -> value holding every entry of ``parameters``.  It must be traceable by bifpy:
    arithmetic, ``math.*`` / numpy elementwise functions (exp, log, sqrt, sin, cos, tan,
    sinh, ..., arctan2, abs), no ``if`` on state or parameter values, no float(), no
    min()/max().  ``parameters`` are the values handed to AUTO's PAR array (continuable);
    ``frequency`` names the angular forcing frequency (T = 2 pi / omega), which becomes
    PAR(1).  Everything else should be a Python float constant inside rhs.
    """

    state_names: tuple[str, ...]
    rhs: Callable
    parameters: Mapping[str, float]
    frequency: str = "omega"
    expressions: tuple | None = None  # the sympy expressions, when built from_expressions

    def __post_init__(self):
        object.__setattr__(self, "state_names", tuple(self.state_names))
        object.__setattr__(self, "parameters", {k: float(v) for k, v in dict(self.parameters).items()})
        if self.frequency not in self.parameters:
            raise ValueError(f"frequency parameter {self.frequency!r} missing from parameters "
                             f"{tuple(self.parameters)}")
        if len(self.parameters) > 1 + len(_FREE_INDICES):
            raise ValueError("too many parameters for AUTO's PAR array")
        for name in self.parameters:
            if name in self.state_names:
                raise ValueError(f"{name!r} is both a state and a parameter")

    # -- numbers ----------------------------------------------------------------------
    @property
    def n(self) -> int:
        return len(self.state_names)

    @property
    def par_index(self) -> dict[str, int]:
        """AUTO PAR index (1-based) of every parameter: frequency -> 1, the others in order
        over 2..10, 15..36."""
        others = [k for k in self.parameters if k != self.frequency]
        out = {self.frequency: 1}
        out.update({k: i for k, i in zip(others, _FREE_INDICES)})
        return out

    def params(self, **overrides: float) -> dict[str, float]:
        """The parameter dict with some values replaced."""
        unknown = set(overrides) - set(self.parameters)
        if unknown:
            raise KeyError(f"unknown parameters {sorted(unknown)}; known: {tuple(self.parameters)}")
        p = dict(self.parameters)
        p.update({k: float(v) for k, v in overrides.items()})
        return p

    def with_parameters(self, **overrides: float) -> "ForcedODE":
        return replace(self, parameters=self.params(**overrides))

    def f(self, t: float, x, p: Mapping[str, float] | None = None) -> np.ndarray:
        """Numerical right-hand side x' at time t (for integrators): cos/sin of omega t."""
        p = self.parameters if p is None else p
        w = p[self.frequency]
        return np.asarray(self.rhs(list(x), p, math.cos(w * t), math.sin(w * t)), dtype=float)

    def f_phase(self, x, p: Mapping[str, float], c: float, s: float) -> np.ndarray:
        return np.asarray(self.rhs(list(x), p, c, s), dtype=float)

    # -- construction from expression strings --------------------------------------------
    @classmethod
    def from_expressions(cls, state_names: Sequence[str], expressions: Sequence,
                         parameters: Mapping[str, float],
                         constants: Mapping[str, float] | None = None,
                         frequency: str = "omega", time: str = "t",
                         auxiliaries: Mapping[str, str] | None = None) -> "ForcedODE":
        """Build the system from expression strings (sympy syntax, ``**`` for powers).

        Names allowed in the expressions: the states, the parameters (continuable, PAR
        entries), the constants (float values, substituted exactly), the auxiliaries
        (named sub-expressions, e.g. ``{"V": "v_dc + v_ac*cos(omega*t)"}``, substituted in
        the order given), and the time ``t`` -- which may appear only as cos/sin of integer
        multiples of omega*t (plus constant phases) -- or the symbols ``cos_wt``/``sin_wt``.

        Example (a forced softening Duffing oscillator)::

            ForcedODE.from_expressions(
                ["x", "y"], ["y", "-2*zeta*y - x + a3*x**3 + F*cos(omega*t)"],
                parameters={"omega": 0.9, "F": 0.02}, constants={"zeta": 0.01, "a3": 0.1})
        """
        import sympy  # noqa: PLC0415  (bifpy depends on sympy; only needed here)

        constants = dict(constants or {})
        auxiliaries = dict(auxiliaries or {})
        parameters = {k: float(v) for k, v in parameters.items()}
        state_names = tuple(state_names)
        names = list(state_names) + list(parameters) + list(constants) + list(auxiliaries)
        if len(set(names)) != len(names):
            raise ValueError("state, parameter, constant and auxiliary names must be distinct")
        if time in names or "cos_wt" in names or "sin_wt" in names:
            raise ValueError(f"{time!r}, 'cos_wt' and 'sin_wt' are reserved names")
        if len(expressions) != len(state_names):
            raise ValueError(f"{len(expressions)} expressions for {len(state_names)} states")

        xs = [sympy.Symbol(f"_x{i}", real=True) for i in range(len(state_names))]
        ps = {k: sympy.Symbol(f"_p_{k}", real=True) for k in parameters}
        C, S = sympy.Symbol("_cos_wt", real=True), sympy.Symbol("_sin_wt", real=True)
        tt = sympy.Symbol("_t", real=True)
        theta = sympy.Symbol("_theta", real=True)
        local = {name: x for name, x in zip(state_names, xs)}
        local.update({k: v for k, v in ps.items()})
        local.update({k: sympy.Float(float(v)) for k, v in constants.items()})
        local.update({time: tt, "cos_wt": C, "sin_wt": S})
        for k, txt in auxiliaries.items():
            local[k] = sympy.sympify(txt, locals=dict(local)) if isinstance(txt, str) else sympy.sympify(txt)

        w = ps[frequency]
        out = []
        for i, e in enumerate(expressions):
            expr = sympy.sympify(e, locals=dict(local)) if isinstance(e, str) else sympy.sympify(e)
            if expr.has(tt):
                expr = sympy.expand_trig(expr.subs(tt, theta / w))
                expr = expr.subs({sympy.cos(theta): C, sympy.sin(theta): S})
                if expr.has(theta):
                    raise ValueError(
                        f"expression {i} ({e!r}): the time may enter only as cos/sin of integer "
                        f"multiples of {frequency}*{time} (plus constant phases)")
            free = expr.free_symbols - set(xs) - set(ps.values()) - {C, S}
            if free:
                raise ValueError(f"expression {i} ({e!r}) has unknown names {sorted(map(str, free))}")
            out.append(expr)

        par_names = tuple(parameters)
        fn = sympy.lambdify(xs + [C, S] + [ps[k] for k in par_names], out, modules="math")

        def rhs(x, p, c, s, _fn=fn, _par_names=par_names):
            return _fn(*x, c, s, *[p[k] for k in _par_names])

        return cls(state_names, rhs, parameters, frequency, expressions=tuple(out))


# ---------------------------------------------------------------------------------------
# Options, start orbits, results
# ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class AutoOptions:
    """AUTO-07p constants used by the bridge (see the AUTO-07p manual for each).

    The defaults favour accuracy: Newton tolerances 1e-10, EPSS = 1e-8 (special-point
    location), NTST = 60 intervals of NCOL = 4 collocation points.  ds/dsmin/dsmax are
    pseudo-arclength steps (the arclength mixes the orbit's L2 norm and the parameter);
    the sign of ds is set by the ``direction`` of a run.  ``save_every`` is AUTO's NPR: 1
    saves every point's full orbit (needed for min/max of every component at every point
    -- AUTO's own fort.7 has only the maxima); larger values keep only the maxima between
    saves.  ``extra`` overrides any AUTO constant by bifpy's settings name (lower case).
    """

    ntst: int = 60
    ncol: int = 4
    iad: int = 3
    ds: float = 2e-3
    dsmin: float = 1e-8
    dsmax: float = 2e-2
    nmx: int = 2000
    epsl: float = 1e-10
    epsu: float = 1e-10
    epss: float = 1e-8
    itmx: int = 9
    itnw: int = 7
    nwtn: int = 3
    save_every: int = 1
    max_norm: float | None = None
    transpile: bool = True
    keep_output: bool = False
    keep_failed: bool = True
    extra: Mapping[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class StartOrbit:
    """A starting orbit for a cold AUTO start: parameter values and either a closed-form
    orbit (``constant`` + ``cos_amp``*cos(2 pi s) + ``sin_amp``*sin(2 pi s) in the scaled
    time s = t/T, the forcing phase being omega t = 2 pi s) or sampled data
    (``times`` in [0, 1], ``states`` (k, n)) of one forcing period starting at forcing
    phase ``phase0``."""

    parameters: Mapping[str, float]
    constant: np.ndarray | None = None
    cos_amp: np.ndarray | None = None
    sin_amp: np.ndarray | None = None
    times: np.ndarray | None = None
    states: np.ndarray | None = None
    phase0: float = 0.0  # forcing phase omega t at times[0] (sampled starts only)


@dataclass(frozen=True)
class AutoPoint:
    """One point of an AUTO branch.

    ``parameters`` holds every parameter of the system at the point (continued and fixed).
    ``l2_norm`` is the L2 norm over the scaled period of the original states only,
    sqrt(L2_AUTO^2 - 1) (AUTO's own L2-NORM, ``l2_norm_auto``, includes the oscillator,
    whose u^2 + v^2 = 1).  ``x_max``/``x_min`` (n,) maximise/minimise the collocation
    polynomials of each original component (None where the orbit was not saved, see
    AutoOptions.save_every); ``x_max_mesh`` is AUTO's fort.7 MAX over the mesh values.
    ``stable`` is AUTO's stability (sign of PT); ``multipliers`` the n Floquet multipliers
    of the forced system (AUTO's n + 2 minus the trivial one at 1 and the oscillator's
    exp(-2T)), ``multipliers_all`` AUTO's full list (fort.9: 6 significant digits).
    ``type`` is AUTO's label ('' for a regular point, 'LP', 'PD', 'TR', 'BP', 'EP', 'UZ',
    'MX').  ``orbit`` = (scaled times (k,), states (k, n), forcing phase omega*t (k,)).
    """

    index: int
    parameters: dict[str, float]
    period: float
    l2_norm: float
    l2_norm_auto: float
    x_max: np.ndarray | None
    x_min: np.ndarray | None
    x_max_mesh: np.ndarray
    stable: bool | None
    multipliers: np.ndarray | None
    multipliers_all: np.ndarray | None
    type: str
    label: int
    orbit: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
    raw: object = field(default=None, repr=False, compare=False)  # bifpy SolutionPoint
    run: int = 0  # which AUTO run of the branch produced it

    def __getitem__(self, name: str) -> float:
        return self.parameters[name]


@dataclass(frozen=True)
class SpecialPoint:
    """A labelled special point: type ('LP', 'PD', 'TR', 'BP', 'MX', 'UZ', 'EP'), the
    parameters there, and the point (``point``, also at ``branch.points[index]``)."""

    type: str
    index: int
    parameters: dict[str, float]
    point: AutoPoint

    def __getitem__(self, name: str) -> float:
        return self.parameters[name]


class AutoRunError(RuntimeError):
    """AUTO-07p (or compiling the generated model) failed; ``output_directory`` holds its
    files (fort.7/8/9, stdout.txt, model.f90) unless AutoOptions.keep_failed is False."""

    def __init__(self, message: str, output_directory: str | None = None):
        super().__init__(message)
        self.output_directory = output_directory


@dataclass(frozen=True)
class UnlabelledCrossing:
    """A bifurcation the Floquet multipliers (or the parameter turning back) show between
    ``branch.points[index]`` and ``[index + 1]`` that AUTO did not label: kind 'LP' (the
    parameter turns back), 'PD' (a real multiplier crosses -1), 'TR' (a complex pair
    crosses the unit circle), 'BP' (a real multiplier crosses +1 with the parameter
    monotone), or 'stability' (AUTO's stability flag changes, none of the above found).
    ``bracket`` holds the parameter values at the two points."""

    kind: str
    index: int
    bracket: tuple[float, float]


@dataclass(frozen=True)
class AutoRunInfo:
    """One AUTO invocation: what was continued, how, how long (s, compilation included)."""

    parameter: str
    direction: int
    n_points: int
    seconds: float
    stop_reason: str
    output_directory: str | None = None
    stdout: str = ""


@dataclass(frozen=True)
class AutoBranch:
    """A branch of periodic orbits: points in order along the branch, the special points,
    why it ended, and the AUTO runs (with wall times) that produced it.  ``unlabelled``
    lists bifurcations visible in the multipliers / parameter turning points that AUTO
    did not label (see :class:`UnlabelledCrossing`) -- AUTO-07p does miss some."""

    system: ForcedODE
    parameter: str
    points: tuple[AutoPoint, ...]
    special_points: tuple[SpecialPoint, ...]
    stop_reason: str
    runs: tuple[AutoRunInfo, ...]
    wall_time: float
    unlabelled: tuple[UnlabelledCrossing, ...] = ()

    def special(self, kind: str) -> list[SpecialPoint]:
        """The special points of one type, e.g. ``branch.special('LP')``."""
        return [sp for sp in self.special_points if sp.type == kind]

    def values(self, name: str) -> np.ndarray:
        """Parameter ``name`` at every point."""
        return np.array([pt.parameters[name] for pt in self.points])

    def arrays(self) -> dict[str, np.ndarray]:
        """Column arrays: each parameter, 'period', 'l2_norm', 'stable', and
        '<state>_max' / '<state>_min' for each state (NaN where not saved)."""
        out = {name: self.values(name) for name in self.system.parameters}
        out["period"] = np.array([pt.period for pt in self.points])
        out["l2_norm"] = np.array([pt.l2_norm for pt in self.points])
        out["stable"] = np.array([bool(pt.stable) for pt in self.points])
        nan = np.full(self.system.n, np.nan)
        for i, name in enumerate(self.system.state_names):
            out[f"{name}_max"] = np.array([(pt.x_max if pt.x_max is not None else nan)[i]
                                           for pt in self.points])
            out[f"{name}_min"] = np.array([(pt.x_min if pt.x_min is not None else nan)[i]
                                           for pt in self.points])
        return out


# ---------------------------------------------------------------------------------------
# Start orbits
# ---------------------------------------------------------------------------------------


def _num_jac(fun, x, h=1e-7):
    x = np.asarray(x, dtype=float)
    f0 = fun(x)
    J = np.empty((f0.size, x.size))
    for j in range(x.size):
        dx = h * max(1.0, abs(x[j]))
        xp, xm = x.copy(), x.copy()
        xp[j] += dx
        xm[j] -= dx
        J[:, j] = (fun(xp) - fun(xm)) / (2 * dx)
    return J


def _equilibrium(system: ForcedODE, p: Mapping[str, float], guess) -> np.ndarray:
    """Newton on rhs(x, p, c, s) = 0, which must not depend on the forcing phase."""
    x = np.zeros(system.n) if guess is None else np.asarray(guess, dtype=float).copy()

    def fun(z):
        return system.f_phase(z, p, 1.0, 0.0)

    for _ in range(100):
        r = fun(x)
        J = _num_jac(fun, x)
        dx = np.linalg.solve(J, -r)
        x = x + dx
        if np.linalg.norm(dx) <= 1e-14 * (1 + np.linalg.norm(x)):
            break
    else:
        raise RuntimeError("Newton for the unforced equilibrium did not converge")
    r = max(np.abs(system.f_phase(x, p, c, s)).max() for c, s in ((1, 0), (0, 1), (-1, 0), (0, -1)))
    if r > 1e-10 * (1 + np.abs(x).max()):
        raise ValueError("the right-hand side still depends on the forcing phase at this "
                         "parameter point: the amplitude parameter does not switch the forcing off")
    return x


def start_from_equilibrium(system: ForcedODE, parameters: Mapping[str, float] | None = None,
                           x_guess=None) -> StartOrbit:
    """The unforced equilibrium as a (constant) periodic orbit: valid where the forcing is
    off (amplitude 0) -- the start of an amplitude homotopy."""
    p = system.params(**(parameters or {}))
    x = _equilibrium(system, p, x_guess)
    return StartOrbit(p, constant=x, cos_amp=np.zeros(system.n), sin_amp=np.zeros(system.n))


def start_from_linear_response(system: ForcedODE, parameters: Mapping[str, float] | None = None,
                               amplitude: str | None = None, x_guess=None) -> StartOrbit:
    """The harmonic response of the system linearised about its unforced equilibrium:
    x = x* + Re[(i omega I - A)^-1 (b_c - i b_s) exp(i omega t)], A = df/dx, b_c = df/dc,
    b_s = df/ds (finite differences).  ``amplitude`` names the forcing-amplitude parameter
    (set to 0 to find x*); without it x* is computed with the forcing phase frozen at
    c = s = 0.  Exact for linear systems; a good guess far from resonance otherwise."""
    p = system.params(**(parameters or {}))
    p0 = dict(p)
    if amplitude is not None:
        p0[amplitude] = 0.0
        xs = _equilibrium(system, p0, x_guess)
    else:
        x = np.zeros(system.n) if x_guess is None else np.asarray(x_guess, dtype=float)
        for _ in range(100):
            r = system.f_phase(x, p, 0.0, 0.0)
            dx = np.linalg.solve(_num_jac(lambda z: system.f_phase(z, p, 0.0, 0.0), x), -r)
            x = x + dx
            if np.linalg.norm(dx) <= 1e-14 * (1 + np.linalg.norm(x)):
                break
        xs = x
    A = _num_jac(lambda z: system.f_phase(z, p, 0.0, 0.0), xs)
    bc = _num_jac(lambda cs: system.f_phase(xs, p, cs[0], cs[1]), np.zeros(2))
    b = bc[:, 0] - 1j * bc[:, 1]
    w = p[system.frequency]
    X = np.linalg.solve(1j * w * np.eye(system.n) - A, b)
    return StartOrbit(p, constant=xs, cos_amp=X.real.copy(), sin_amp=-X.imag.copy())


def start_from_time_series(system: ForcedODE, t, x, parameters: Mapping[str, float] | None = None,
                           samples: int = 400) -> StartOrbit:
    """A start from a simulated (or measured) time series x(t) of the forced system, e.g. a
    converged transient (t in the system's time, forcing cos(omega t)): its last full
    forcing period is resampled (cubic interpolation) at ``samples`` points."""

    p = system.params(**(parameters or {}))
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    if x.shape[0] != t.size and x.shape[-1] == t.size:
        x = x.T
    if x.shape != (t.size, system.n):
        raise ValueError(f"x must be ({t.size}, {system.n}) or its transpose, got {x.shape}")
    T = 2 * math.pi / p[system.frequency]
    if t[-1] - t[0] < T * (1 - 1e-12):
        raise ValueError("the time series must cover at least one forcing period")
    t0 = t[-1] - T  # the last full period; its forcing phase omega t0 goes with it
    spl = CubicSpline(t, x, axis=0)
    s = np.linspace(0.0, 1.0, samples + 1)
    tt = np.clip(t0 + s * T, t[0], t[-1])
    return StartOrbit(p, times=s, states=spl(tt),
                      phase0=float(math.remainder(p[system.frequency] * t0, 2 * math.pi)))


# ---------------------------------------------------------------------------------------
# bifpy callbacks
# ---------------------------------------------------------------------------------------


def _make_func(system: ForcedODE):
    """func(state, parameters) for bifpy: the n + 2 state extended autonomous system."""
    n = system.n
    idx = system.par_index
    names = tuple(system.parameters)

    def func(state, parameters):
        x = [state[i] for i in range(n)]
        u, v = state[n], state[n + 1]
        p = {k: parameters[idx[k] - 1] for k in names}
        w = p[system.frequency]
        f = list(system.rhs(x, p, v, u))
        if len(f) != n:
            raise ValueError(f"rhs returned {len(f)} values for {n} states")
        r2 = u * u + v * v
        return f + [u + w * v - u * r2, -w * u + v - v * r2]

    return func


def _make_stpnt(system: ForcedODE, start: StartOrbit):
    n = system.n
    idx = system.par_index
    pars = system.params(**dict(start.parameters))
    two_pi = 2.0 * math.pi
    T = two_pi / pars[system.frequency]
    if start.constant is not None:
        c0 = [float(a) for a in start.constant]
        ca = [float(a) for a in start.cos_amp]
        sa = [float(a) for a in start.sin_amp]
    else:
        c0 = ca = sa = None

    def stpnt(state, parameters, t):
        for k, val in pars.items():
            parameters[idx[k] - 1] = val
        parameters[PERIOD_INDEX - 1] = T
        if c0 is not None:
            cs, sn = math.cos(two_pi * t), math.sin(two_pi * t)
            for i in range(n):
                state[i] = c0[i] + ca[i] * cs + sa[i] * sn
            state[n] = sn
            state[n + 1] = cs

    return stpnt


def _settings(system: ForcedODE, opts: AutoOptions, par_idx: int, bounds, direction: int,
              max_steps: int | None):
    lo, hi = float(min(bounds)), float(max(bounds))
    # AUTO stops at once if the start lies outside [RL0, RL1]; restart files carry only 11
    # significant digits, so a start on a bound may round to just outside it.
    margin = 1e-9 * max(abs(lo), abs(hi), hi - lo)
    lo, hi = lo - margin, hi + margin
    s = dict(
        ips=2, ndim=system.n + 2, npar=max(max(system.par_index.values()), 14) + 2,
        ntst=opts.ntst, ncol=opts.ncol, iad=opts.iad, ilp=1, isp=2, mxbf=10, iads=1,
        itmx=opts.itmx, itnw=opts.itnw, nwtn=opts.nwtn, jac=1 if opts.transpile else 0,
        ds=abs(opts.ds) * (1 if direction >= 0 else -1), dsmin=opts.dsmin, dsmax=opts.dsmax,
        rl0=lo, rl1=hi, epsl=opts.epsl, epsu=opts.epsu, epss=opts.epss,
        nmx=int(max_steps if max_steps is not None else opts.nmx),
        npr=int(opts.save_every), iid=2,
    )
    if opts.max_norm is not None:
        s["a1"] = float(opts.max_norm)
    s.update(dict(opts.extra))
    return s


# ---------------------------------------------------------------------------------------
# Post-processing
# ---------------------------------------------------------------------------------------


def _interval_extrema(tn: np.ndarray, X: np.ndarray, ncol: int):
    """Max and min (n,) of the piecewise collocation polynomials through the saved values:
    AUTO saves each interval's degree-ncol polynomial at ncol + 1 equally spaced points."""
    k = X.shape[0]
    m = (k - 1) // ncol
    if m * ncol + 1 != k:  # unexpected layout: mesh values only
        return X.max(axis=0), X.min(axis=0)
    nodes = np.linspace(0.0, 1.0, ncol + 1)
    Vinv = np.linalg.inv(np.vander(nodes, ncol + 1, increasing=True))
    blocks = np.stack([X[j * ncol: j * ncol + ncol + 1] for j in range(m)])  # (m, ncol+1, n)
    coef = np.einsum("ab,mbn->man", Vinv, blocks)  # monomial coefficients in local s
    sd = np.linspace(0.0, 1.0, 33)
    Vd = np.vander(sd, ncol + 1, increasing=True)
    dense = np.einsum("sa,man->msn", Vd, coef)  # (m, 33, n)
    xmax, xmin = np.empty(X.shape[1]), np.empty(X.shape[1])
    for i in range(X.shape[1]):
        for sign, out in ((1.0, xmax), (-1.0, xmin)):
            flat = sign * dense[:, :, i]
            j = int(np.unravel_index(np.argmax(flat), flat.shape)[0])
            best = float(flat.max())
            for jj in {(j - 1) % m, j, (j + 1) % m}:  # the extremum may sit in a neighbour
                c = sign * coef[jj, :, i]
                dc = (c[1:] * np.arange(1, ncol + 1))[::-1]  # p'(s), highest power first
                for r in np.roots(dc) if np.any(dc) else ():
                    if abs(r.imag) < 1e-9 and -1e-12 <= r.real <= 1 + 1e-12:
                        sr = min(max(r.real, 0.0), 1.0)
                        best = max(best, float(np.polyval(c[::-1], sr)))
            out[i] = sign * best
    return xmax, xmin


def _physical_multipliers(mults, T: float, n: int):
    """Drop the trivial multiplier (closest to 1) and the oscillator's exp(-2T)."""
    if mults is None:
        return None, None
    allm = np.asarray(mults, dtype=complex)
    if allm.size != n + 2:
        return None, allm
    rest = list(allm)
    rest.pop(int(np.argmin(np.abs(np.asarray(rest) - 1.0))))
    osc = math.exp(-2.0 * T)
    rest.pop(int(np.argmin(np.abs(np.asarray(rest) - osc))))
    return np.asarray(rest), allm


def _convert_point(system: ForcedODE, raw, k: int, fixed: Mapping[str, float],
                   icu: Sequence[int], run: int) -> AutoPoint:
    n = system.n
    inv = {i: name for name, i in system.par_index.items()}
    pars = dict(fixed)
    if raw.all_parameters is not None:
        for name, i in system.par_index.items():
            pars[name] = float(raw.all_parameters[i - 1])
        period = float(raw.all_parameters[PERIOD_INDEX - 1])
    else:
        period = float("nan")
    for j, i in enumerate(icu):
        if i == PERIOD_INDEX:
            period = float(raw.parameters[j])
        elif i in inv:
            pars[inv[i]] = float(raw.parameters[j])
    l2a = float(raw.solution_measure)
    x_max = x_min = orbit = None
    po = raw.periodic_orbit
    if po is not None:
        tn = np.asarray(po.normalized_time, dtype=float)
        Y = np.asarray(po.state, dtype=float)
        X = Y[:, :n]
        x_max, x_min = _interval_extrema(tn, X, int(po.collocation_points_per_interval))
        phase = np.unwrap(np.arctan2(Y[:, n], Y[:, n + 1]))
        orbit = (tn, X, phase)
        period = float(po.period)
    mult, allm = _physical_multipliers(raw.floquet_multipliers, period, n)
    stab = {"STABLE": True, "UNSTABLE": False}.get(raw.stability.name)
    typ = _TYPE_CODES.get(int(raw.point_type_code), raw.point_type.name)
    return AutoPoint(index=k, parameters=pars, period=period,
                     l2_norm=math.sqrt(max(l2a * l2a - 1.0, 0.0)), l2_norm_auto=l2a,
                     x_max=x_max, x_min=x_min,
                     x_max_mesh=np.asarray(raw.state, dtype=float)[:n],
                     stable=stab, multipliers=mult, multipliers_all=allm, type=typ,
                     label=int(raw.label), orbit=orbit, raw=raw, run=run)


def _stop_reason(points: Sequence[AutoPoint], name: str, bounds, nmx: int, max_norm) -> str:
    if not points:
        return "no points"
    last = points[-1]
    lo, hi = min(bounds), max(bounds)
    val = last.parameters[name]
    if last.type == "MX":
        return f"MX: AUTO failed to converge at {name}={val:.10g} (step size below dsmin)"
    if last.type == "UZ":
        return f"UZ: reached the target {name}={val:.10g}"
    tol = 1e-9 * max(1.0, abs(lo), abs(hi))
    if abs(val - lo) <= tol or abs(val - hi) <= tol or val < lo or val > hi:
        return f"EP: reached the bound {name}={val:.10g}"
    if max_norm is not None and last.l2_norm_auto >= max_norm * (1 - 1e-9):
        return f"EP: reached the norm bound {max_norm}"
    if len(points) >= nmx:
        return f"EP: NMX={nmx} steps used up at {name}={val:.10g}"
    return f"{last.type or 'end'}: stopped at {name}={val:.10g}"


# ---------------------------------------------------------------------------------------
# Running AUTO
# ---------------------------------------------------------------------------------------


def _run_once(system: ForcedODE, parameter: str, bounds, start, direction: int,
              opts: AutoOptions, stop_at: float | None, label_at: Mapping[str, Sequence[float]] | None,
              max_steps: int | None, run_no: int, _retry: bool = True):
    auto = _import_auto()
    idx = system.par_index
    if parameter not in idx:
        raise KeyError(f"unknown parameter {parameter!r}; known: {tuple(idx)}")
    pi_ = idx[parameter]
    icu = [pi_, PERIOD_INDEX]
    settings = _settings(system, opts, pi_, bounds, direction, max_steps)
    func = _make_func(system)
    kw = {}
    if opts.transpile:
        kw = dict(transpile=True, jac=auto.AUTO_JACOBIAN)
    uzr = {idx[k]: list(map(float, v)) for k, v in (label_at or {}).items()} or None
    uzstop = {pi_: [float(stop_at)]} if stop_at is not None else None
    t0 = _time.perf_counter()
    try:
        if isinstance(start, AutoPoint):
            raw = start.raw
            if raw is None or not raw.is_labeled or raw.periodic_orbit is None:
                raise ValueError("restart needs a saved (labelled) AutoPoint with its orbit")
            fixed = dict(start.parameters)
            res = auto.restart(func, settings, restart_point=raw, icu=icu, isw=1,
                               uzr=uzr, uzstop=uzstop, keep_output=opts.keep_output, **kw)
        else:
            fixed = system.params(**dict(start.parameters))
            stpnt = _make_stpnt(system, start)
            dat = None
            if start.times is not None:
                tt = np.asarray(start.times, dtype=float)
                ph = start.phase0 + 2 * math.pi * tt  # forcing phase omega t
                dat = (tt, np.column_stack([np.asarray(start.states, dtype=float),
                                            np.sin(ph), np.cos(ph)]))
            res = auto.run(func, stpnt, settings, icu=icu, uzr=uzr, uzstop=uzstop, dat=dat,
                           keep_output=opts.keep_output, **kw)
    except auto.TranspileError as exc:
        raise AutoRunError(f"the right-hand side cannot be traced into Fortran by bifpy "
                           f"(transpile=True): {exc}") from exc
    except auto.AutoError as exc:
        where = getattr(exc, "output_directory", None)
        if not opts.keep_failed and where:
            shutil.rmtree(where, ignore_errors=True)
            where = None
        raise AutoRunError(f"AUTO-07p run in {parameter} failed: {exc}", where) from exc
    seconds = _time.perf_counter() - t0
    raws = [pt for br in res.branches for pt in br.points]
    if (_retry and len(raws) >= 2 and direction != 0
            and (float(raws[1].parameters[0]) - float(raws[0].parameters[0])) * direction < 0):
        # AUTO chose the tangent's orientation itself (new ICP or a cold start): go again
        # with the opposite sign of DS so that the first step follows ``direction``.
        pts, info = _run_once(system, parameter, bounds, start, -direction, opts, stop_at,
                              label_at, max_steps, run_no, _retry=False)
        return pts, replace(info, direction=direction, seconds=info.seconds + seconds)
    if not isinstance(start, AutoPoint) and raws:
        # A cold start's first point is AUTO's starting data as given (not Newton-corrected):
        # exact for the equilibrium / a linear system, only a guess otherwise.  Drop it.
        raws = raws[1:]
    pts = [_convert_point(system, r, k, fixed, icu, run_no) for k, r in enumerate(raws)]
    stdout = ""
    if res.output_directory:
        try:
            with open(os.path.join(res.output_directory, "stdout.txt")) as fh:
                stdout = fh.read()
        except OSError:
            pass
    nmx = settings["nmx"]
    info = AutoRunInfo(parameter, direction, len(pts), seconds,
                       _stop_reason(pts, parameter, bounds if stop_at is None else (min(bounds), max(bounds)),
                                    nmx, opts.max_norm),
                       res.output_directory, stdout)
    return pts, info


def _specials(points: Sequence[AutoPoint]) -> tuple[SpecialPoint, ...]:
    out = []
    last = len(points) - 1
    for k, pt in enumerate(points):
        if pt.type in ("LP", "PD", "TR", "BP", "MX", "UZ") or (pt.type == "EP" and k in (0, last)):
            out.append(SpecialPoint(pt.type, k, dict(pt.parameters), pt))
    return tuple(out)


def _counts(m, tol=1e-5):
    """(real multipliers < -1, real multipliers > 1, complex multipliers outside |z| = 1)."""
    if m is None:
        return None
    re_ = m[m.imag == 0].real
    cx = m[m.imag != 0]
    return (int(np.sum(re_ < -1 - tol)), int(np.sum(re_ > 1 + tol)),
            int(np.sum(np.abs(cx) > 1 + tol)))


def _audit(points: Sequence[AutoPoint], name: str) -> tuple[UnlabelledCrossing, ...]:
    """Bifurcations between consecutive points that no AUTO label within one point covers."""
    out = []
    vals = np.array([pt.parameters[name] for pt in points])
    types = [pt.type for pt in points]

    def labelled(k, kinds):
        return any(types[j] in kinds for j in range(max(k - 1, 0), min(k + 3, len(points))))

    dv = np.diff(vals)
    folds = set()
    for k in range(1, len(dv)):
        if dv[k - 1] * dv[k] < 0:  # the parameter turns back at point k
            folds.add(k)
            if not labelled(k - 1, ("LP",)):
                out.append(UnlabelledCrossing("LP", k - 1, (float(vals[k - 1]), float(vals[k + 1]))))
    for k in range(len(points) - 1):
        a, b = _counts(points[k].multipliers), _counts(points[k + 1].multipliers)
        br = (float(vals[k]), float(vals[k + 1]))
        found = False
        if a is not None and b is not None:
            if a[0] != b[0]:
                found = True
                if not labelled(k, ("PD",)):
                    out.append(UnlabelledCrossing("PD", k, br))
            if a[2] != b[2]:
                found = True
                if not labelled(k, ("TR",)):
                    out.append(UnlabelledCrossing("TR", k, br))
            if a[1] != b[1]:
                found = True
                near_fold = any(j in folds for j in range(k - 1, k + 3))
                if not near_fold and not labelled(k, ("BP", "LP")):
                    out.append(UnlabelledCrossing("BP", k, br))
        sa, sb = points[k].stable, points[k + 1].stable
        if (not found and sa is not None and sb is not None and sa != sb
                and not labelled(k, ("LP", "PD", "TR", "BP"))
                and not any(j in folds for j in range(k - 1, k + 3))):
            out.append(UnlabelledCrossing("stability", k, br))
    return tuple(out)


def continue_orbits(system: ForcedODE, parameter: str, bounds: tuple[float, float], start,
                    direction: int = +1, options: AutoOptions | None = None,
                    stop_at: float | None = None,
                    label_at: Mapping[str, Sequence[float]] | None = None,
                    max_steps: int | None = None) -> AutoBranch:
    """One AUTO-07p run: continue periodic orbits in ``parameter`` (and the period) within
    ``bounds`` from ``start`` (a :class:`StartOrbit`, or a saved :class:`AutoPoint` of an
    earlier branch -- a restart), initially in the ``direction`` (+1/-1) of the parameter.
    ``stop_at`` ends the run at that parameter value (AUTO's UZSTOP, located to EPSS);
    ``label_at`` = {parameter name: values} labels points there (UZR) without stopping."""
    opts = options or AutoOptions()
    t0 = _time.perf_counter()
    pts, info = _run_once(system, parameter, bounds, start, direction, opts, stop_at, label_at,
                          max_steps, 0)
    return AutoBranch(system, parameter, tuple(pts), _specials(pts), info.stop_reason, (info,),
                      _time.perf_counter() - t0, _audit(pts, parameter))


def _set_parameter(system: ForcedODE, point: AutoPoint, name: str, value: float) -> AutoPoint:
    """The saved point with one (non-continued) parameter set exactly (AUTO's UZSTOP locates
    its target only to ~EPSS; the restart's first Newton step absorbs the tiny change)."""
    raw = point.raw
    allp = list(raw.all_parameters)
    allp[system.par_index[name] - 1] = float(value)
    pars = dict(point.parameters)
    pars[name] = float(value)
    return replace(point, raw=replace(raw, all_parameters=tuple(allp)), parameters=pars)


def _reindex(points: Sequence[AutoPoint]) -> list[AutoPoint]:
    return [replace(pt, index=k) for k, pt in enumerate(points)]


def frequency_response(system: ForcedODE, omega_range: tuple[float, float], *,
                       omega_start: float | None = None,
                       amplitude: str | None = None, amplitude_target: float | None = None,
                       start: str | StartOrbit | AutoPoint = "homotopy",
                       x_guess=None, options: AutoOptions | None = None,
                       homotopy_options: AutoOptions | None = None,
                       label_at: Mapping[str, Sequence[float]] | None = None) -> AutoBranch:
    """Frequency-response curve with AUTO-07p: periodic orbits continued in the frequency
    over ``omega_range`` starting at ``omega_start`` (default: the lower end).

    start = "homotopy" (needs ``amplitude``): begin at the unforced equilibrium with the
    amplitude parameter 0 at omega_start, continue the amplitude (IPS=2, ICP=[amp, 11])
    to ``amplitude_target`` (default: the system's value), then restart in the frequency.
    start = "linear": begin from the linearised harmonic response at omega_start.
    Or pass a :class:`StartOrbit` (e.g. from :func:`start_from_time_series`) or a saved
    :class:`AutoPoint`.  If omega_start is inside the range, both directions are run and
    joined into one branch ordered by the path (low end first).  The homotopy points are
    not part of the returned branch; its run is listed in ``runs``.
    """
    opts = options or AutoOptions()
    lo, hi = float(min(omega_range)), float(max(omega_range))
    w0 = lo if omega_start is None else float(omega_start)
    if not lo <= w0 <= hi:
        raise ValueError(f"omega_start={w0} outside {omega_range}")
    wname = system.frequency
    t_start = _time.perf_counter()
    runs: list[AutoRunInfo] = []
    if isinstance(start, str):
        if start == "homotopy":
            if amplitude is None:
                raise ValueError("start='homotopy' needs the amplitude parameter name")
            target = system.parameters[amplitude] if amplitude_target is None else float(amplitude_target)
            p0 = system.params(**{wname: w0, amplitude: 0.0})
            st = start_from_equilibrium(system, p0, x_guess)
            # only the end point is needed: no per-point orbits, steps scaled to the target
            hopts = homotopy_options or replace(
                opts, save_every=0, ds=abs(target) / 50 if target else opts.ds,
                dsmax=abs(target) / 10 if target else opts.dsmax)
            span = abs(target) if target != 0 else 1.0
            hb = (min(0.0, target) - 0.5 * span, max(0.0, target) + 0.5 * span)
            hpts, hinfo = _run_once(system, amplitude, hb, st, 1 if target >= 0 else -1, hopts,
                                    target, None, None, 0)
            runs.append(hinfo)
            ends = [p for p in hpts if p.type == "UZ"]
            if not ends:
                raise RuntimeError(f"amplitude homotopy did not reach {amplitude}={target}: "
                                   f"{hinfo.stop_reason}")
            start_pt = _set_parameter(system, ends[0], amplitude, target)
            start_pt = _set_parameter(system, start_pt, wname, w0)
        elif start == "linear":
            p = system.params(**{wname: w0})
            if amplitude is not None and amplitude_target is not None:
                p[amplitude] = float(amplitude_target)
            start_pt = start_from_linear_response(system, p, amplitude, x_guess)
        else:
            raise ValueError(f"unknown start {start!r}")
    else:
        start_pt = start
        if amplitude is not None and amplitude_target is not None:
            raise ValueError("amplitude_target applies to start='homotopy'/'linear' only")

    directions = []
    tol = 1e-12 * max(1.0, abs(hi))
    if w0 < hi - tol:
        directions.append(+1)
    if w0 > lo + tol:
        directions.append(-1)
    pieces = {}
    for d in directions:
        pts, info = _run_once(system, wname, (lo, hi), start_pt, d, opts, None, label_at, None,
                              len(runs))
        runs.append(info)
        pieces[d] = pts
    if +1 in pieces and -1 in pieces:
        # a restart's first point is the (converged) start itself, in both runs
        skip = 1 if isinstance(start_pt, AutoPoint) else 0
        points = list(reversed(pieces[-1])) + list(pieces[+1][skip:])
        reason = f"low end: {runs[-1].stop_reason}; high end: {runs[-2].stop_reason}"
    else:
        d = directions[0]
        points = pieces[d]
        reason = runs[-1].stop_reason
    points = _reindex(points)
    return AutoBranch(system, wname, tuple(points), _specials(points), reason, tuple(runs),
                      _time.perf_counter() - t_start, _audit(points, wname))
