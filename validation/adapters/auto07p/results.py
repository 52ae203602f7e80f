"""The AUTO bridge's options and results: run options, start orbits, points, special points,
branches and the run record."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping

import numpy as np

from gyroval.validation.adapters.auto07p.system import ForcedODE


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
