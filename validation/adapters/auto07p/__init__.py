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

from gyroval.validation.adapters.auto07p.system import AUTO_MISSING_MESSAGE, PERIOD_INDEX, auto_available, ForcedODE
from gyroval.validation.adapters.auto07p.results import (
    AutoOptions, StartOrbit, AutoPoint, SpecialPoint, AutoRunError, UnlabelledCrossing, AutoRunInfo, AutoBranch)
from gyroval.validation.adapters.auto07p.starts import (
    start_from_equilibrium, start_from_linear_response, start_from_time_series)
from gyroval.validation.adapters.auto07p.continuation import continue_orbits, frequency_response

__all__ = ['AUTO_MISSING_MESSAGE', 'PERIOD_INDEX', 'auto_available', 'ForcedODE', 'AutoOptions', 'StartOrbit', 'AutoPoint', 'SpecialPoint', 'AutoRunError', 'UnlabelledCrossing', 'AutoRunInfo', 'AutoBranch', 'start_from_equilibrium', 'start_from_linear_response', 'start_from_time_series', 'continue_orbits', 'frequency_response']
