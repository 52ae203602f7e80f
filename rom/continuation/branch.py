"""Results of a continuation: ``Branch`` (points along the curve) and ``SpecialPoint``."""

from __future__ import annotations

import csv
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

__all__ = ["Branch", "SpecialPoint", "PointInfo"]


def _mult_list(mu) -> list:
    """Multipliers as JSON-friendly [re, im] pairs."""
    return [[float(np.real(z)), float(np.imag(z))] for z in np.asarray(mu)]


@dataclass
class PointInfo:
    """One converged point, as handed to the user's stop predicate.

    par: continued parameter; params (npar,); x0 (n,) state at t = 0; xmax, xmin (n,) orbit
    extrema; multipliers (n,) complex; stable: all |mu| < 1; index: point number.
    """

    par: float
    params: np.ndarray
    x0: np.ndarray
    xmax: np.ndarray
    xmin: np.ndarray
    multipliers: np.ndarray
    stable: bool
    index: int


@dataclass
class SpecialPoint:
    """A located special point.

    type: "fold", "branch-point", "period-doubling", "neimark-sacker", "endpoint" or "cusp";
    par: continued-parameter value; params (npar,); u: discretisation unknowns; xmax/xmin (n,);
    multipliers (n,); index: it lies between branch points index and index+1; info: extras.
    """

    type: str
    par: float
    params: np.ndarray
    u: np.ndarray
    x0: np.ndarray
    xmax: np.ndarray
    xmin: np.ndarray
    multipliers: np.ndarray
    index: int
    tangent: np.ndarray | None = None
    info: dict = field(default_factory=dict)

    def to_dict(self, par_names: Sequence[str] = ()) -> dict:
        d = {"type": self.type, "par": float(self.par), "index": int(self.index),
             "params": {name: float(v) for name, v in zip(par_names, self.params)} if par_names
             else [float(v) for v in self.params],
             "x0": [float(v) for v in self.x0], "xmax": [float(v) for v in self.xmax],
             "xmin": [float(v) for v in self.xmin], "multipliers": _mult_list(self.multipliers)}
        d.update({k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in self.info.items()})
        return d


@dataclass
class Branch:
    """A branch of periodic orbits.

    Arrays over the K points: par (K,), params (K, npar), x0 (K, n), xmax/xmin (K, n),
    multipliers (K, n) complex (sorted by decreasing modulus), n_unstable (K,), stable (K,),
    ds (K,) step that produced the point, newton_iters (K,); u: list of unknown vectors;
    tangents (K, N+1); special_points; stop_reason; run: the driver's record
    (``driver.ContinuationRun``: problem kind "periodic-orbit", points, step log).
    """

    par_name: str
    par_names: tuple
    discretisation: str
    par: np.ndarray
    params: np.ndarray
    x0: np.ndarray
    xmax: np.ndarray
    xmin: np.ndarray
    multipliers: np.ndarray
    n_unstable: np.ndarray
    stable: np.ndarray
    ds: np.ndarray
    newton_iters: np.ndarray
    u: list
    tangents: list
    special_points: list
    stop_reason: str
    warnings: list = field(default_factory=list)
    elapsed_s: float = 0.0
    run: object = field(default=None, repr=False)

    def __len__(self) -> int:
        return len(self.par)

    def unexplained_stability_changes(self) -> list:
        """Steps k where the number of unstable multipliers changes between points k and k+1
        without located special points that account for it (fold/BP/PD: 1, NS: 2)."""
        weight = {"fold": 1, "branch-point": 1, "period-doubling": 1, "neimark-sacker": 2}
        bad = []
        for k in np.nonzero(np.diff(self.n_unstable))[0]:
            d = abs(int(self.n_unstable[k + 1]) - int(self.n_unstable[k]))
            tot = sum(weight[sp.type] for sp in self.special_points
                      if sp.index == k and sp.type in weight)
            if d > tot or (tot - d) % 2:
                bad.append(int(k))
        return bad

    def points_of(self, kind: str) -> list:
        """Special points of one type."""
        return [sp for sp in self.special_points if sp.type == kind]

    def to_dict(self) -> dict:
        """JSON-friendly dict (floats, lists; multipliers as [re, im])."""
        pts = []
        for k in range(len(self)):
            pts.append({"par": float(self.par[k]),
                        "params": {nm: float(v) for nm, v in zip(self.par_names, self.params[k])},
                        "x0": self.x0[k].tolist(), "xmax": self.xmax[k].tolist(),
                        "xmin": self.xmin[k].tolist(), "stable": bool(self.stable[k]),
                        "n_unstable": int(self.n_unstable[k]),
                        "multipliers": _mult_list(self.multipliers[k])})
        return {"par_name": self.par_name, "discretisation": self.discretisation,
                "stop_reason": self.stop_reason, "warnings": list(self.warnings),
                "points": pts,
                "special_points": [sp.to_dict(self.par_names) for sp in self.special_points]}

    def to_csv(self, path) -> None:
        """One row per point: par, params, x0, xmax, xmin, stable, |multipliers|; ``path`` a file
        name or an open text file (to write it atomically elsewhere)."""
        if hasattr(path, "write"):
            return self._write_csv(path)
        with open(path, "w", newline="") as fh:
            self._write_csv(fh)

    def _write_csv(self, fh) -> None:
        n = self.x0.shape[1] if self.x0.ndim == 2 else 0
        head = (["par"] + list(self.par_names) + [f"x0_{i}" for i in range(n)]
                + [f"xmax_{i}" for i in range(n)] + [f"xmin_{i}" for i in range(n)]
                + ["stable", "n_unstable"] + [f"mult_re_{i}" for i in range(n)]
                + [f"mult_im_{i}" for i in range(n)])
        w = csv.writer(fh)
        w.writerow(head)
        for k in range(len(self)):
            w.writerow([repr(float(self.par[k]))] + [repr(float(v)) for v in self.params[k]]
                       + [repr(float(v)) for v in self.x0[k]]
                       + [repr(float(v)) for v in self.xmax[k]]
                       + [repr(float(v)) for v in self.xmin[k]]
                       + [int(self.stable[k]), int(self.n_unstable[k])]
                       + [repr(float(v)) for v in self.multipliers[k].real]
                       + [repr(float(v)) for v in self.multipliers[k].imag])
