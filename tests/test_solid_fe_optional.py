"""The solid is an optional extra: without NGSolve ``import gyroval.fem`` and
``gyroval.fem.solid`` work and meshing raises one UsageError naming the extra."""

import subprocess
import sys

CODE = """
import sys
sys.modules['ngsolve'] = None; sys.modules['netgen'] = None; sys.modules['netgen.occ'] = None
import gyroval.fem, gyroval.fem.solid
from gyroval.fem.solid.settings import SolidSettings
from gyroval.fem.solid.geometry import solid_mesh
from gyroval.rom.device import Device
from gyroval.rom.errors import UsageError
try:
    solid_mesh(Device(), SolidSettings())
except UsageError as exc:
    msg = str(exc)
    assert "\\n" not in msg and "gyroval[solid]" in msg, msg
    print("ok")
"""


def test_missing_ngsolve_is_one_usage_error():
    out = subprocess.run([sys.executable, "-c", CODE], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().endswith("ok")
