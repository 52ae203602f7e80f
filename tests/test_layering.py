"""The layers import downwards only (docs: ../shared layout): every module of gyroval.rom
imports, and the ROM answers the whole model protocol (periodic orbit included), without
gyroval.fem, gyroval.validation or exudyn being loaded. Run in a fresh interpreter, because the
test session has already imported everything."""

import subprocess
import sys

CHECK = r"""
import importlib, pkgutil, sys
import gyroval.rom
for m in pkgutil.walk_packages(gyroval.rom.__path__, "gyroval.rom."):
    importlib.import_module(m.name)
from gyroval.rom.interface import RomModel
from gyroval.rom.device import OperatingPoint
from gyroval.rom.params import default_params
p = default_params()
model = RomModel(p.device, n_modes=1)
orbit = model.periodic_orbit(p.operating, 34800.0, start="rom-upper")
assert orbit.outcome.value == "converged", orbit.outcome
loaded = sorted(n for n in sys.modules if n.split(".")[0] == "exudyn"
                or n.startswith(("gyroval.fem", "gyroval.validation")))
print(",".join(loaded))
"""


def test_rom_layer_loads_no_fem_validation_or_exudyn():
    out = subprocess.run([sys.executable, "-c", CHECK], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip() == "", f"the ROM layer loaded upper layers: {out.stdout.strip()}"
