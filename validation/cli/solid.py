"""The options of ``--model solid`` (the reduced 3D solid, fem.solid; docs/solid-model.md): mesh,
order, reduced-basis size, grading, material, electrode patch and the basis cache, checked
against validation.ranges before any computation, and the settings they give model_for."""

from __future__ import annotations

import argparse
import os

from gyroval.rom.errors import UsageError
from gyroval.validation.cli.inputs import CliError
from gyroval.validation.ranges import GRADING_LEVELS, MESH_SIZE, ORDER, SOLID_MODES

#: fem.solid.settings.MATERIALS and ELECTRODE_PATCHES (importing that module loads exudyn: the
#: parser must not; tests/test_solid_cli.py checks that they agree)
MATERIALS = ("isotropic", "cubic")
ELECTRODE_PATCHES = ("rom-area", "face")


def add_solid_options(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("solid model (--model solid)")
    g.add_argument("--mesh-size", type=float, metavar="M",
                   help="Netgen mesh size (maxh), m, [0.5e-06, 5e-05] (default 2.5e-06)")
    g.add_argument("--order", type=int, metavar="P", help="element order, 2..8 (default 4)")
    g.add_argument("--solid-modes", type=int, metavar="N",
                   help="clamped modes of the reduced basis (plus one static mode per electrode), 1..64 (default 6)")
    g.add_argument("--grading-levels", type=int, metavar="N",
                   help="geometric mesh layers towards the clamp and junction edges, 0..8 (default 2)")
    g.add_argument("--material", choices=MATERIALS, help="isotropic (default: E and poissons_ratio) or cubic silicon")
    g.add_argument("--electrode-patch", choices=ELECTRODE_PATCHES,
                   help="electrode patch: the ROM's area A = e*h on the face (default) or the whole face")
    g.add_argument("--cache-dir", metavar="DIR",
                   help="disk cache of the reduced basis (default $XDG_CACHE_HOME/gyroval/solid, "
                        "~/.cache/gyroval/solid without it); 'none': no cache")


def _checked(rng, value, option: str):
    try:
        return rng.check(value, option)
    except UsageError as exc:
        raise CliError(str(exc)) from None


def _cache_dir(value: str | None) -> str | None:
    if value is not None and value.strip().lower() == "none":
        return None
    if value is not None:
        if not value.strip():
            raise CliError("--cache-dir '': give a directory name (or 'none')")
        if os.path.exists(value) and not os.path.isdir(value):
            raise CliError(f"--cache-dir {value}: exists and is not a directory")
        return value
    from gyroval.fem.solid.basis_cache import default_cache_dir

    return str(default_cache_dir())


ROM_STARTED = ("orbit", "frc", "simulate")   # commands whose solid runs start from a ROM state
                                             # (unless --start rest)


def solid_settings(args: argparse.Namespace) -> dict:
    """model_for('solid') settings of the solid options given (the others: SolidSettings'
    defaults), each checked against its range; a missing NGSolve is the one-line usage error
    naming the extra (before anything is computed or written)."""
    out = {}
    for option, attr, key, rng in (("--mesh-size", "mesh_size", "mesh_size_m", MESH_SIZE),
                                   ("--order", "order", "order", ORDER),
                                   ("--solid-modes", "solid_modes", "solid_modes", SOLID_MODES),
                                   ("--grading-levels", "grading_levels", "grading_levels", GRADING_LEVELS)):
        value = getattr(args, attr, None)
        if value is not None:
            out[key] = _checked(rng, value, option)
    if (getattr(args, "command", None) in ROM_STARTED and getattr(args, "start", None) != "rest"
            and out.get("solid_modes") == 1):
        raise CliError(f"--solid-modes 1: {args.command} maps the ROM's sense and drive motion onto the "
                       "solid's first sense and drive modes; give >= 2 clamped modes"
                       + (" (or --start rest)" if hasattr(args, "start") else ""))
    for attr in ("material", "electrode_patch"):
        if getattr(args, attr, None) is not None:
            out[attr] = getattr(args, attr)
    out["cache_dir"] = _cache_dir(getattr(args, "cache_dir", None))
    from gyroval.fem.solid import _ngsolve

    _ngsolve.ngsolve()   # UsageError naming the extra (console: one line, exit 2)
    return out

