"""General periodic-orbit continuation engine for periodically forced ODEs.

problem (PeriodicForcedProblem) | discretisation (Shooting, Collocation) |
one pseudo-arclength driver (driver.run: corrector, tangent, step size, bounds, events on a
typed state) following curve problems: periodic orbits in one parameter
(``continuation``, palc.OrbitProblem) and folds in two (``fold_continuation``,
folds.FoldCurveProblem, minimally augmented; the cusp is an event) | options
(ContinuationOptions) | result (Branch, SpecialPoint, FoldCurve; each with the driver's
``run`` record).  Knows nothing about any particular device.
"""

from .branch import Branch, PointInfo, SpecialPoint
from .collocation import Collocation
from .folds import FoldCurve, fold_continuation
from .options import ContinuationOptions
from .palc import continuation
from .problem import PeriodicForcedProblem
from .shooting import Shooting
from .start import amplitude_homotopy, chord_orbit, periodic_orbit

__all__ = ["PeriodicForcedProblem", "Shooting", "Collocation", "ContinuationOptions",
           "continuation", "fold_continuation", "Branch", "SpecialPoint", "PointInfo",
           "FoldCurve", "periodic_orbit", "chord_orbit", "amplitude_homotopy"]
