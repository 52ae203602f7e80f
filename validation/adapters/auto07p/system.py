"""The AUTO-07p bridge's system: a forced ODE with its parameters, written for AUTO, and whether
AUTO (bifpy, gfortran) is available."""

from __future__ import annotations

import math
import shutil
from dataclasses import dataclass
from typing import Callable, Mapping, Sequence

import numpy as np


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
