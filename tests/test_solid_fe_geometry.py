"""The solid's geometry and mesh (fem/solid/geometry.py; docs/solid-model.md, "Geometry"):
volumes, the tip body's CoM at L + e, the named faces' areas, against the Device's numbers."""

import math

import pytest

from gyroval.rom.device import Device
from gyroval.rom.errors import UsageError
from gyroval.fem.solid.settings import SolidSettings

ng = pytest.importorskip("ngsolve")

from gyroval.fem.solid.geometry import solid_layout, solid_mesh  # noqa: E402


def _measure(mesh, **kw):
    return ng.Integrate(ng.CoefficientFunction(1.0), mesh, **kw)


@pytest.mark.parametrize("grading_levels", [0, 2])
def test_default_device_volumes_com_and_faces(grading_levels):
    """Volumes and face areas are exact for the flat-faced solid (to rounding, 1e-12); the tip
    box's CoM sits at x = L + e (1e-12 relative) as in the ROM; the patches have A = e*h."""
    d = Device()
    mesh = solid_mesh(d, SolidSettings(mesh_size_m=5e-6, grading_levels=grading_levels))
    vb = _measure(mesh, definedon=mesh.Materials("beam"))
    vt = _measure(mesh, definedon=mesh.Materials("tip"))
    assert vb == pytest.approx(d.beam_length_m * d.beam_area_m2, rel=1e-12)
    assert vt == pytest.approx(d.tip_length_m * d.tip_width_m * d.tip_thickness_m, rel=1e-12)
    com = ng.Integrate(ng.x, mesh, definedon=mesh.Materials("tip")) / vt
    assert abs(com - (d.beam_length_m + d.eccentricity_m)) <= 1e-12 * (d.beam_length_m + d.eccentricity_m)
    for c in (ng.y, ng.z):
        assert abs(ng.Integrate(c, mesh, definedon=mesh.Materials("tip")) / vt) < 1e-12 * d.tip_length_m
    area = {n: _measure(mesh, definedon=mesh.Boundaries(n)) for n in set(mesh.GetBoundaries())}
    A = d.electrode_area_m2
    assert area["clamp"] == pytest.approx(d.beam_area_m2, rel=1e-12)
    assert area["sense_patch"] == pytest.approx(A, rel=1e-12)
    assert area["drive_patch"] == pytest.approx(A, rel=1e-12)
    assert area["sense_face"] + A == pytest.approx(d.tip_length_m * d.tip_thickness_m, rel=1e-12)
    assert area["drive_face"] + A == pytest.approx(d.tip_length_m * d.tip_width_m, rel=1e-12)
    # patch centred on the CoM: first moments over the patch
    for name, t in (("sense_patch", ng.z), ("drive_patch", ng.y)):
        xc = ng.Integrate(ng.x, mesh, definedon=mesh.Boundaries(name)) / A
        tc = ng.Integrate(t, mesh, definedon=mesh.Boundaries(name)) / A
        assert xc == pytest.approx(d.beam_length_m + d.eccentricity_m, rel=1e-12)
        assert abs(tc) < 1e-12 * d.tip_length_m
    if grading_levels:  # geometric layers add prisms/hexes at the singular edges
        assert any(str(el.type) != "ET.TET" for el in mesh.Elements(ng.VOL))


def test_whole_face_patch_and_overlapping_tip():
    """electrode_patch='face': the patch is the whole face; e < L_M/2: the beam ends inside the
    box (union volume), the box's CoM still at L + e."""
    d = Device(eccentricity_m=15e-6)
    mesh = solid_mesh(d, SolidSettings(mesh_size_m=5e-6, grading_levels=0, electrode_patch="face"))
    names = set(mesh.GetBoundaries())
    assert "sense_face" not in names and "drive_face" not in names
    assert _measure(mesh, definedon=mesh.Boundaries("sense_patch")) == pytest.approx(
        d.tip_length_m * d.tip_thickness_m, rel=1e-12)
    vt = _measure(mesh, definedon=mesh.Materials("tip"))
    com = ng.Integrate(ng.x, mesh, definedon=mesh.Materials("tip")) / vt
    assert com == pytest.approx(d.beam_length_m + d.eccentricity_m, rel=1e-12)
    lay = solid_layout(d, SolidSettings())
    assert lay.junction_x_m == pytest.approx(d.beam_length_m - 10e-6, rel=1e-12)
    assert _measure(mesh, definedon=mesh.Materials("beam")) == pytest.approx(lay.junction_x_m * d.beam_area_m2,
                                                                             rel=1e-12)


def test_devices_without_a_solid_counterpart_are_usage_errors():
    with pytest.raises(UsageError, match="eccentricity_m"):
        solid_layout(Device(eccentricity_m=40e-6), SolidSettings())
    with pytest.raises(UsageError, match="electrode_height_m"):
        solid_layout(Device(electrode_height_m=6e-6), SolidSettings())
    with pytest.raises(UsageError, match="electrode_patch"):
        solid_layout(Device(eccentricity_m=0.0), SolidSettings())


@pytest.mark.parametrize("kw, name", [({"order": 1}, "order"), ({"order": 9}, "order"),
                                      ({"mesh_size_m": 0.0}, "mesh_size_m"), ({"material": "steel"}, "material"),
                                      ({"crystal_direction": "111"}, "crystal_direction"),
                                      ({"electrode_patch": "all"}, "electrode_patch"),
                                      ({"grading_factor": 0.7}, "grading_factor"), ({"solid_modes": 0}, "solid_modes"),
                                      ({"order": 3.0}, "order"), ({"mesh_size_m": math.nan}, "mesh_size_m")])
def test_settings_reject_bad_values(kw, name):
    with pytest.raises(UsageError, match=name):
        SolidSettings(**kw)


def test_poissons_ratio_field():
    """New device key: default 0.22, open range (-1, 0.5); not in the legacy dict at its default."""
    from gyroval.rom.params import DeviceParams
    assert Device().poissons_ratio == 0.22
    for bad in (0.5, -1.0, 0.6):
        with pytest.raises(UsageError, match="poissons_ratio"):
            Device(poissons_ratio=bad)
    assert "poissons_ratio" not in DeviceParams().to_dict()
    assert DeviceParams(poissons_ratio=0.0).to_dict()["poissons_ratio"] == 0.0
    assert Device.from_dict(Device(poissons_ratio=0.3).to_dict()).poissons_ratio == 0.3
