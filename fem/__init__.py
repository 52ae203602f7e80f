"""Flexible multibody (exudyn) model of the beam + tip-body gyroscope (layer 2).

Imports gyroval.rom only (device, exact modes, the ROM as start and reference, the
continuation engine). See docs/fem-model.md. The public API is flat (``from gyroval.fem import
simulate, FemState``); modules, one job each:

* ``model``     - the exudyn system (beam, tip body, clamp, electrostatics, damping);
* ``anisotropic`` - the drive-plane bending correction of a rectangular beam (a != b);
* ``units``     - the scaled internal units (um, us, ng) and their SI conversions;
* ``settings``  - solver settings, Newton tolerances, Jacobian-refresh rule, integrator period error;
* ``interrupt`` - SIGINT / SIGTERM during an exudyn call re-raised as themselves, never a result;
* ``statics``   - static equilibrium and pull-in under V_DC;
* ``eigen``     - natural frequencies about the static equilibrium;
* ``states``    - ROM and FEM states, the ROM -> beam map, rotation about the spin axis;
* ``observe``   - base-frame monitor and per-period extrema;
* ``transient`` - forced transients and steady-state detection;
* ``ringdown``  - free decay and the matrix-pencil fit;
* ``period_map`` - the one-drive-period map (integrator state carried across periods);
* ``parallel``  - one-period integrations on a process pool (the continuation's batches);
* ``harmonic``  - linear harmonic response about the static state (Omega = 0);
* ``orbit``     - FEM periodic orbits by Newton-Krylov shooting, Floquet multipliers;
* ``frc``       - the FEM frequency response and folds by continuation on the period map;
* ``protocol_model`` - the FEM behind the model protocol (gyroval.rom.interface);
* ``convergence``, ``fold_convergence`` - the beam-element convergence studies (linear and of
  the folds; import them as ``gyroval.fem.convergence`` / ``gyroval.fem.fold_convergence``);
* ``solid/``    - the device as a 3D linear-elastic solid (NGSolve, optional; docs/solid-model.md).

The analyses take ``(device, op, ...)`` (gyroval.rom.device; op carries both biases, v_ac and
the spin); those of the device alone (the common-bias static pull-in, the mesh studies) the
Device only.
"""

from .eigen import ModalResult, modes
from .harmonic import drive_amplitude_linear
from .model import FemModel, FemModelError, FemOptions, build_model
from .observe import BaseFrameMonitor, PeriodExtrema
from .orbit import OrbitSummary, RomOrbitFinder, periodic_orbit, rom_orbits_at, rom_state_of
from .period_map import FemPeriodMap, PeriodMapValue
from .ringdown import RingdownResult, fit_damped_modes, ringdown
from .settings import (DYNAMIC_PULLIN_FRACTION, JACOBIAN_REFRESH_EXCESS, SPECTRAL_RADIUS, STEPS_PER_PERIOD,
                       JacobianRefresh, Quiet, dynamic_settings, install_jacobian_refresh,
                       integrator_frequency_ratio, newton_abs_tol, static_settings)
from .states import FemState, RomState, rotated_about_spin_axis, set_initial_from_fem, set_initial_from_rom
from .statics import PullinResult, StaticResult, linearized_system, static_equilibrium, static_pullin
from .transient import TransientResult, remaining_estimate, simulate, slowest_decay_per_period

__all__ = [
    "BaseFrameMonitor", "DYNAMIC_PULLIN_FRACTION", "FemModel", "FemModelError", "FemOptions", "FemPeriodMap",
    "FemState", "OrbitSummary", "PeriodMapValue", "RomOrbitFinder", "periodic_orbit", "rom_orbits_at", "rom_state_of",
    "JACOBIAN_REFRESH_EXCESS", "JacobianRefresh", "ModalResult", "PeriodExtrema", "PullinResult", "Quiet",
    "RingdownResult", "RomState", "SPECTRAL_RADIUS", "STEPS_PER_PERIOD", "StaticResult", "TransientResult",
    "build_model", "drive_amplitude_linear", "dynamic_settings", "fit_damped_modes", "install_jacobian_refresh",
    "integrator_frequency_ratio", "linearized_system", "modes", "newton_abs_tol", "remaining_estimate",
    "ringdown", "rotated_about_spin_axis", "set_initial_from_fem", "set_initial_from_rom", "simulate",
    "slowest_decay_per_period", "static_equilibrium", "static_pullin", "static_settings",
]
