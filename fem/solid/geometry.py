"""The device as one 3D solid (docs/solid-model.md, "Geometry"): the OCC geometry from a
:class:`~gyroval.rom.device.Device` and its graded Netgen mesh.

Coordinates as in the ROM (docs/rom-derivation.md, section 1): x along the beam, clamped face
at x = 0; beam [0, L] x [-a/2, a/2] x [-b/2, b/2]; the tip body a homogeneous box
L_M x a_M x b_M centred at (L + e, 0, 0), so its CoM is the ROM's, at x = L + e. With
e = L_M/2 (the seed's device) the box's -x face sits on the beam end; with e < L_M/2 the box
overlaps the beam end by L_M/2 - e and the beam ends inside it (the union is the solid, the
beam's free span is L + e - L_M/2); e > L_M/2 would leave the box detached (a UsageError).

Named boundaries: ``clamp`` (x = 0); ``sense_patch`` on the tip body's +y face and
``drive_patch`` on its +z face (the electrode regions); ``sense_face`` / ``drive_face`` the
rest of those faces (absent with electrode_patch = 'face'); ``free`` every other face.
Domains: ``beam``, ``tip``.
"""

from __future__ import annotations

from dataclasses import dataclass

from gyroval.rom.device import Device
from gyroval.rom.errors import UsageError

from . import _ngsolve
from .settings import SolidSettings

#: boundary names of the solid (docs/solid-model.md)
CLAMP, SENSE_PATCH, SENSE_FACE, DRIVE_PATCH, DRIVE_FACE, FREE = (
    "clamp", "sense_patch", "sense_face", "drive_patch", "drive_face", "free")
#: the electrode patch of each plane, by the ROM's axis names
PATCHES = {"sense": SENSE_PATCH, "drive": DRIVE_PATCH}


@dataclass(frozen=True)
class Rect:
    """An axis-aligned rectangle on a plane normal to axis ``normal`` (1 = y, 2 = z) at
    ``offset_m``; bounds (lo, hi) in m along the two other axes (x first)."""

    normal: int
    offset_m: float
    x_m: tuple[float, float]
    t_m: tuple[float, float]

    @property
    def area_m2(self) -> float:
        return (self.x_m[1] - self.x_m[0]) * (self.t_m[1] - self.t_m[0])

    @property
    def centre_m(self) -> tuple[float, float]:
        return (0.5 * (self.x_m[0] + self.x_m[1]), 0.5 * (self.t_m[0] + self.t_m[1]))


@dataclass(frozen=True)
class SolidLayout:
    """Where the parts of the solid sit (SI): the beam's free span [0, junction_x_m], the tip
    box [tip_x_m[0], tip_x_m[1]] x [-a_M/2, a_M/2] x [-b_M/2, b_M/2], its CoM x, the two
    electrode patches and their faces."""

    beam_end_x_m: float
    junction_x_m: float
    tip_x_m: tuple[float, float]
    com_x_m: float
    patches: dict[str, Rect]
    faces: dict[str, Rect]


def solid_layout(device: Device, settings: SolidSettings) -> SolidLayout:
    """The solid's layout; UsageError when the device has no solid counterpart (detached tip
    body, a beam wider than the body it enters, an electrode patch off its face)."""
    d = device
    L, a, b, LM, aM, bM, e, h = (d.beam_length_m, d.beam_width_m, d.beam_thickness_m, d.tip_length_m,
                                 d.tip_width_m, d.tip_thickness_m, d.eccentricity_m, d.electrode_height_m)
    x0, x1 = L + e - 0.5 * LM, L + e + 0.5 * LM
    if x0 > L * (1.0 + 1e-12):
        raise UsageError(f"eccentricity_m = {e!r}: the solid model needs the tip body on the beam end, allowed "
                         f"[0, tip_length_m/2 = {0.5 * LM!r}] (a larger e leaves the box detached)")
    x0 = min(x0, L)
    if x0 < L and (a > aM or b > bM):
        raise UsageError(f"eccentricity_m = {e!r} < tip_length_m/2 puts the beam end inside the tip body, which "
                         f"needs beam_width_m <= tip_width_m and beam_thickness_m <= tip_thickness_m")
    faces = {"sense": Rect(1, 0.5 * aM, (x0, x1), (-0.5 * bM, 0.5 * bM)),
             "drive": Rect(2, 0.5 * bM, (x0, x1), (-0.5 * aM, 0.5 * aM))}
    if settings.electrode_patch == "face":
        patches = dict(faces)
    else:
        if e <= 0.0:
            raise UsageError("electrode_patch = 'rom-area' with eccentricity_m = 0: the ROM's area A = e*h is 0; "
                             "use electrode_patch = 'face'")
        patches = {}
        for plane, span, name in (("sense", bM, "tip_thickness_m"), ("drive", aM, "tip_width_m")):
            if h > span * (1.0 + 1e-12):
                raise UsageError(f"electrode_height_m = {h!r} exceeds the {plane} face ({name} = {span!r}); "
                                 "use electrode_patch = 'face'")
            hh = min(h, span)
            patches[plane] = Rect(faces[plane].normal, faces[plane].offset_m, (L + 0.5 * e, L + 1.5 * e),
                                  (-0.5 * hh, 0.5 * hh))
    return SolidLayout(beam_end_x_m=L, junction_x_m=x0, tip_x_m=(x0, x1), com_x_m=L + e, patches=patches,
                       faces=faces)


def _patch_face(occ, rect: Rect, thick: float):
    """The rectangle as an OCC face (the outer face of a thin box below it)."""
    lo, hi = [rect.x_m[0], 0.0, 0.0], [rect.x_m[1], 0.0, 0.0]
    t = 2 if rect.normal == 1 else 1
    lo[rect.normal], hi[rect.normal] = rect.offset_m - thick, rect.offset_m
    lo[t], hi[t] = rect.t_m
    box = occ.Box(occ.Pnt(*lo), occ.Pnt(*hi))
    return box.faces.Max(occ.Y if rect.normal == 1 else occ.Z)


def solid_shape(device: Device, settings: SolidSettings):
    """The glued OCC shape (beam + tip box + imprinted electrode patches), faces and solids
    named as in the module docstring; singular edges (clamp and junction) marked hpref."""
    occ = _ngsolve.occ()
    lay = solid_layout(device, settings)
    d = device
    a, b, aM, bM = d.beam_width_m, d.beam_thickness_m, d.tip_width_m, d.tip_thickness_m
    beam = occ.Box(occ.Pnt(0.0, -0.5 * a, -0.5 * b), occ.Pnt(lay.junction_x_m, 0.5 * a, 0.5 * b))
    tip = occ.Box(occ.Pnt(lay.tip_x_m[0], -0.5 * aM, -0.5 * bM), occ.Pnt(lay.tip_x_m[1], 0.5 * aM, 0.5 * bM))
    beam.faces.name, tip.faces.name = FREE, FREE
    beam.solids.name, tip.solids.name = "beam", "tip"
    beam.faces.Min(occ.X).name = CLAMP
    for edge in beam.faces.Min(occ.X).edges:  # clamp edges
        edge.hpref = 1
    for edge in beam.faces.Max(occ.X).edges:  # beam-tip junction edges
        edge.hpref = 1
    parts = [beam, tip]
    imprint = settings.electrode_patch == "rom-area"
    for plane, axis in (("sense", occ.Y), ("drive", occ.Z)):
        face = tip.faces.Max(axis)
        if imprint:
            face.name = SENSE_FACE if plane == "sense" else DRIVE_FACE
            patch = _patch_face(occ, lay.patches[plane], 0.1 * min(bM, aM))
            patch.name = PATCHES[plane]
            parts.append(patch)
        else:
            face.name = PATCHES[plane]
    return occ.Glue(parts)


def solid_mesh(device: Device, settings: SolidSettings):
    """The graded tetrahedral mesh (ngsolve.Mesh) of the solid: Netgen maxh =
    settings.mesh_size_m, then ``grading_levels`` geometric refinement layers (ratio
    ``grading_factor``) towards the clamp and junction edges (Netgen RefineHP)."""
    ng = _ngsolve.ngsolve()
    occ = _ngsolve.occ()
    shape = solid_shape(device, settings)
    ngmesh = occ.OCCGeometry(shape).GenerateMesh(maxh=settings.mesh_size_m)
    mesh = ng.Mesh(ngmesh)
    if settings.grading_levels > 0:
        mesh.RefineHP(settings.grading_levels, settings.grading_factor)
    return mesh
