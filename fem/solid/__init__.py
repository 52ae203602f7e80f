"""The device as a 3D linear-elastic solid (docs/solid-model.md); optional extra ``solid``
(NGSolve). Importing this package needs no NGSolve: the modules that mesh or assemble load it
on first use and raise one UsageError naming the extra when it is missing.

* ``settings`` - :class:`SolidSettings` (mesh size, order, material, electrode patch, grading);
* ``geometry`` - the OCC geometry and graded Netgen mesh from a Device (:func:`solid_mesh`);
* ``material`` - isotropic and cubic (rotated) elasticity tensors;
* ``full``     - the full solid: K, M, eigenfrequencies, static and electrostatic statics, pull-in.
"""

from . import _ngsolve   # the optional extra's lazy loader (no NGSolve import here)
from .settings import SolidSettings

__all__ = ["SolidSettings"]
