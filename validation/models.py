"""The one place where validation/ builds a model (docs/layout.md, "How validation reaches the
models"): :func:`model_for` gives the ROM or the FEM behind the model protocol
(gyroval.rom.interface); the CLI's ``--model``, the report's and the envelope's cached tasks
all call it and then only the protocol's methods, never a model's own analysis functions.
"""

from __future__ import annotations

import dataclasses
import inspect
from typing import Any

from gyroval.rom.device import Device, OperatingPoint
from gyroval.rom.errors import UsageError
from gyroval.rom.interface import Model, RomModel
from gyroval.rom.params import DeviceParams


#: the keys of an orbit's (or a transient's last period's) extrema in every result: p = v(L)/g,
#: q = w(L)/g (rom.interface.Orbit, Transient)
EXTREMA = ("p_max", "p_min", "q_max", "q_min")


def _fem(device: Device, **settings: Any) -> Model:
    from gyroval.fem.protocol_model import FemProtocolModel  # exudyn loads only for a FEM

    return FemProtocolModel(device, **settings)


def _fem_settings() -> tuple[str, ...]:
    from gyroval.fem.protocol_model import FemProtocolModel

    return tuple(inspect.signature(FemProtocolModel).parameters)[1:]


def _solid(device: Device, **settings: Any) -> Model:
    """The reduced solid (fem.solid.protocol_model); ``settings``: the SolidSettings fields
    (mesh_size_m, order, solid_modes, material, ...) and the model's own (steps_per_period,
    start_modes, period_correction). A missing NGSolve is a UsageError naming the extra."""
    from gyroval.fem.solid import _ngsolve
    from gyroval.fem.solid.protocol_model import SolidProtocolModel
    from gyroval.fem.solid.settings import SolidSettings

    _ngsolve.ngsolve()
    own = set(_solid_own())
    solid = SolidSettings().replace(**{k: v for k, v in settings.items() if k not in own})
    return SolidProtocolModel(device, solid, **{k: v for k, v in settings.items() if k in own})


def _solid_own() -> tuple[str, ...]:
    from gyroval.fem.solid.protocol_model import SolidProtocolModel

    return tuple(inspect.signature(SolidProtocolModel).parameters)[2:]


def _solid_settings() -> tuple[str, ...]:
    from gyroval.fem.solid.settings import SolidSettings

    return tuple(f.name for f in dataclasses.fields(SolidSettings)) + _solid_own()


#: model name -> (constructor, its settings' names); ROM: n_modes; FEM: elements,
#: steps_per_period, start_modes (the ROM that starts its transients and orbits), period_correction,
#: ringdown_periods; solid: the SolidSettings fields, steps_per_period, start_modes, period_correction
MODELS = {"rom": (RomModel, lambda: tuple(inspect.signature(RomModel).parameters)[1:]),
          "fem": (_fem, _fem_settings),
          "solid": (_solid, _solid_settings)}


def model_for(name: str, device: Device, **settings: Any) -> Model:
    """The model ``name`` ('rom', 'fem' or 'solid') of ``device`` with its ``settings`` (UsageError
    naming an unknown name or setting)."""
    if name not in MODELS:
        raise UsageError(f"model = {name!r}: must be one of {', '.join(MODELS)}")
    build, allowed = MODELS[name]
    unknown = sorted(set(settings) - set(allowed()))
    if unknown:
        raise UsageError(f"{name} model settings {unknown}: must be among {', '.join(allowed())}")
    return build(device, **settings)


def task_model(name: str, device: dict, **settings: Any) -> tuple[Model, OperatingPoint]:
    """(model, operating point) of a task's ``device`` (a ``DeviceParams.to_dict()``: device
    and operating point in one dict, the form in which tasks carry it)."""
    params = DeviceParams.from_dict(device)
    return model_for(name, params.device, **settings), params.operating


def rom_pullin_voltage_v(params: DeviceParams) -> float:
    """The ROM's static pull-in voltage (closed form, V) of the device (the ROM model's statics)."""
    return model_for("rom", params.device).statics(params.operating.replace(v_dc_v=0.0)).pullin_voltage_v
