"""Convergence studies of the full solid (docs/solid-model.md, "Convergence"): the first
frequencies, the CoM flexibility and the static pull-in over a sequence of settings (p- or
h-refinement), with the fitted convergence rate and the extrapolated limit.

Extrapolation: from the last three values x0, x1, x2 with differences d1 = x1 - x0,
d2 = x2 - x1, the observed contraction q = d2 / d1 and the limit x2 + d2 q / (1 - q) (Aitken;
exact for geometric convergence, the p-version on a graded mesh; for h-refinement with a
constant ratio r of mesh sizes it is Richardson's with the observed order log(1/q) / log r).
"""

from __future__ import annotations

import time
from dataclasses import dataclass


from gyroval.rom.device import Device, OperatingPoint

from .full import SolidFE
from .settings import SolidSettings


@dataclass(frozen=True)
class StudyRow:
    """One discretisation: DOFs, first sense/drive frequencies (Hz), CoM flexibility under a CoM
    force (m/N, sense y and drive z), equal-bias static pull-in (V) and wall time (s)."""

    settings: SolidSettings
    ndof: int
    sense_hz: float
    drive_hz: float
    sense_flex_m_n: float
    drive_flex_m_n: float
    pull_in_v: float
    seconds: float


def study_row(device: Device, settings: SolidSettings, pull_in: bool = True) -> StudyRow:
    t0 = time.perf_counter()
    fe = SolidFE(device, settings)
    m = fe.modes(4)
    fy = fe.com_deflection_m(fe.tip_load(1.0, "sense"))[0]
    fz = fe.com_deflection_m(fe.tip_load(1.0, "drive"))[1]
    v = fe.pull_in(OperatingPoint(1.0)).voltage_v if pull_in else float("nan")
    return StudyRow(settings, fe.fes.ndof, m.sense_hz, m.drive_hz, fy, fz, v, time.perf_counter() - t0)


def extrapolate(values) -> tuple[float, float, float]:
    """(limit, contraction q of the last differences, estimated error of the last value) from
    the last three values (Aitken); q >= 1 or no sign consistency: limit nan."""
    x0, x1, x2 = (float(v) for v in values[-3:])
    d1, d2 = x1 - x0, x2 - x1
    if d1 == 0.0:
        return x2, 0.0, 0.0
    q = d2 / d1
    if not 0.0 < q < 1.0:
        return float("nan"), q, float("nan")
    limit = x2 + d2 * q / (1.0 - q)
    return limit, q, abs(x2 - limit)
