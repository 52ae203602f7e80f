"""What each dimensionless metric is relative to, for the report's raw-metrics table: metrics.json
keeps unit "1" for a ratio; the table shows the ratio's definition instead (the same table as in
docs/validation.md, "Units of the metrics"). First matching pattern wins (fnmatch, on the name
without a ``modes.N<n>.`` prefix)."""

from __future__ import annotations

import re
from fnmatch import fnmatchcase

#: (metric name pattern, the unit shown for it) of every metric whose unit is "1"
RATIO_UNITS = (
    ("linear.fem_vs_exact_*", "FEM/exact - 1"),
    ("mesh.residual_rel_error", "FEM/exact - 1"),
    ("linear.*_rel_diff.*", "ROM/FEM - 1"),
    ("static.*_rel_diff*", "ROM/FEM - 1"),
    ("frc.*fold*_rel_err.*", "ROM/FEM - 1"),
    ("frc.fem_fold*q_pp_rel_diff.*", "FEM/ROM - 1"),
    ("frc.fem_fold*_continuation_mu_max.*", "multiplier (1 at a fold)"),
    ("frc.fem_fold*_continuation_q_pp_residual_rel.*", "of the fold's q_pp"),
    ("frc.max_rel_err*", "of the orbit scale"),
    ("frc.transient_vs_orbit_max_rel.*", "of the orbit scale"),
    ("frc.max_multiplier_diff.*", "abs(mu), absolute"),
    ("frc.max_orbit_residual.*", "||P(z) - z|| / ||z||"),
    ("frc.unstable_growth*_rel_diff.*", "growth / (mu - 1) - 1"),
    ("rate.scale_factor_rel_diff.*", "FEM/ROM - 1"),
    ("rate.max_*_rel_diff.*", "FEM/ROM - 1"),
    ("rate.max_fem_residual.*", "||P(z) - z|| / ||z||"),
    ("solid.frc.max_rel_err.*", "of the orbit scale"),
    ("solid.frc.max_multiplier_diff.*", "abs(mu), absolute"),
    ("solid.mesh_*_rel_error", "solid/converged solid - 1"),
    ("solid.fold*.solid_mu.*", "multiplier (1 at a fold)"),
    ("solid.*.truncation", "ROM/beam FEM - 1"),
    ("solid.*.model_form", "beam FEM/solid - 1"),
    ("solid.*.rom_vs_solid", "ROM/solid - 1"),
    ("solid.*.calibrated_vs_solid", "calibrated ROM/solid - 1"),
)

_PREFIX = re.compile(r"^modes\.N\d+\.")


def display_unit(name: str, unit: str) -> str:
    """The unit shown for metric ``name`` of unit ``unit``: ``unit`` itself unless it is "1", then
    the ratio it is (RATIO_UNITS); "1" only for a ratio the table does not know."""
    if unit != "1":
        return unit
    base = _PREFIX.sub("", name)
    return next((u for pattern, u in RATIO_UNITS if fnmatchcase(base, pattern)), unit)
