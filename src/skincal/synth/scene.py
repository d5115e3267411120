"""A static twin scene in the link frame: shell, draped skin, neighbouring links, clutter and
a textured room; one Open3D raycasting scene for every view of a capture."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from skincal.synth.skin_sheet import SkinSheet
from skincal.synth.textures import SolidNoise

SHELL, SKIN, CONTEXT, CLUTTER, ROOM, MARKER = (
    "shell",
    "skin",
    "context",
    "clutter",
    "room",
    "marker",
)
ROOM_RADIUS_M = 1.6


@dataclass
class SceneObject:
    kind: str
    vertices: np.ndarray
    faces: np.ndarray
    rgb: np.ndarray
    specular: float = 0.05
    texture_frequency: float = 60.0
    texture_contrast: float = 0.15
    marker: object = None  # a synth.markers.Marker for MARKER objects


@dataclass
class TwinScene:
    """Objects by Open3D geometry id; ``centre`` (3,) and ``outward`` (3,) of the skin."""

    objects: list[SceneObject]
    sheet: SkinSheet
    centre: np.ndarray
    outward: np.ndarray
    long_axis: np.ndarray
    noise: SolidNoise
    raycaster: object = field(default=None, repr=False)
    # the skin alone, and the full scene's geometry id of each of its objects: the skin is
    # glued on the shell, so where both are hit at nearly one depth the skin is in front
    skin_raycaster: object = field(default=None, repr=False)
    skin_geometry_ids: np.ndarray = field(default=None, repr=False)
    pad_table: np.ndarray = field(default=None, repr=False)
    thermal_table: np.ndarray = field(default=None, repr=False)
    radius_table: np.ndarray = field(default=None, repr=False)
    rgb_table: np.ndarray = field(default=None, repr=False)
    markers: list = field(default_factory=list)
    # a synth.skin_looks.SkinLook, or None for the twin's own look
    skin_look: object = None

    def build(self) -> TwinScene:
        import open3d as o3d

        self.raycaster = o3d.t.geometry.RaycastingScene()
        self.skin_raycaster = o3d.t.geometry.RaycastingScene()
        skin_ids = []
        for gid, obj in enumerate(self.objects):
            vertices = o3d.core.Tensor(obj.vertices.astype(np.float32))
            faces = o3d.core.Tensor(obj.faces.astype(np.uint32))
            self.raycaster.add_triangles(vertices, faces)
            if obj.kind == SKIN:
                self.skin_raycaster.add_triangles(vertices, faces)
                skin_ids.append(gid)
        self.skin_geometry_ids = np.array(skin_ids, dtype=np.int64)
        modules = list(self.sheet.pad_uv)
        size = max(modules) + 1
        self.pad_table = np.full((size, 12, 2), 1e3)
        self.thermal_table = np.zeros((size, 12), bool)
        self.radius_table = np.zeros((size, 12))
        self.rgb_table = np.zeros((size, 3))
        for m in modules:
            self.rgb_table[m] = self.sheet.rgb[m]
            self.pad_table[m] = self.sheet.pad_uv[m]
            self.thermal_table[m] = self.sheet.pad_thermal[m]
            self.radius_table[m] = self.sheet.pad_radius_m[m]
        return self


def _box(centre, size, rotation):
    import trimesh

    mesh = trimesh.creation.box(extents=size)
    T = np.eye(4)
    T[:3, :3] = rotation
    T[:3, 3] = centre
    mesh.apply_transform(T)
    return mesh


def _skin_axes(sheet: SkinSheet) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The skin's taxel centroid (3,) metres, the direction (3,) that sees the most taxels
    well, and its long axis (3,) across that direction, link frame."""
    taxels = sheet.truth_positions
    centre = taxels.mean(axis=0)
    # the direction that sees the most taxels well (a mean normal fails on skin that wraps
    # around a limb)
    k = np.arange(400) + 0.5
    polar, azimuth = np.arccos(1 - 2 * k / 400), np.pi * (1 + 5**0.5) * k
    candidates = np.c_[
        np.sin(polar) * np.cos(azimuth), np.sin(polar) * np.sin(azimuth), np.cos(polar)
    ]
    facing = (sheet.truth_normals @ candidates.T > 0.6).sum(axis=0)
    outward = candidates[int(np.argmax(facing))]
    spread = taxels - centre
    spread -= np.outer(spread @ outward, outward)
    long_axis = np.linalg.svd(spread, full_matrices=False)[2][0]
    return centre, outward, long_axis


def _part_objects(part, sheet: SkinSheet) -> list[SceneObject]:
    """The shell, the draped skin and the neighbouring links."""
    objects = [
        SceneObject(
            SHELL,
            np.asarray(part.shell.vertices),
            np.asarray(part.shell.faces),
            np.asarray(part.shell_rgb),
            0.1,
            120.0,
            0.1,
        ),
        SceneObject(SKIN, sheet.vertices, sheet.faces, np.zeros(3)),
    ]
    for mesh, rgb in part.context:
        objects.append(
            SceneObject(
                CONTEXT,
                np.asarray(mesh.vertices),
                np.asarray(mesh.faces),
                np.asarray(rgb),
                0.1,
                120.0,
                0.1,
            )
        )
    return objects


def _clutter_object(
    index: int, look, rng: np.random.Generator, centre: np.ndarray, outward: np.ndarray
) -> SceneObject:
    """Clutter object ``index``: a box, cylinder or sphere behind or beside the part (seen past
    it, never between a camera and the skin). Draws from ``rng`` in a fixed order."""
    import trimesh
    from scipy.spatial.transform import Rotation

    from skincal.synth.styles import skin_green

    direction = rng.normal(size=3)
    direction /= np.linalg.norm(direction)
    if direction @ outward > -0.25:
        direction = direction - (direction @ outward + 0.25 + rng.uniform(0, 0.6)) * outward
        direction /= np.linalg.norm(direction)
    distance = rng.uniform(0.15, 0.6)
    size = rng.uniform(0.03, 0.18, size=3)
    kind = rng.integers(3)
    rotation = Rotation.random(random_state=int(rng.integers(1 << 31))).as_matrix()
    position = centre + direction * distance
    if kind == 0:
        mesh = _box(position, size, rotation)
    elif kind == 1:
        mesh = trimesh.creation.cylinder(radius=size[0] / 2, height=size[1], sections=24)
        mesh.apply_transform(np.r_[np.c_[rotation, position], [[0, 0, 0, 1]]])
    else:
        mesh = trimesh.creation.icosphere(subdivisions=2, radius=size[0] / 2)
        mesh.apply_translation(position)
    green = look.green_clutter and index % 2 == 0
    rgb = skin_green(rng) if green else rng.uniform(0.05, 0.9, size=3)
    return SceneObject(
        CLUTTER,
        np.asarray(mesh.vertices),
        np.asarray(mesh.faces),
        rgb,
        float(rng.uniform(0.02, 0.4)),
        float(rng.uniform(10, 200)),
        float(rng.uniform(0.1, 0.5)),
    )


def _room_object(centre: np.ndarray, look, rng: np.random.Generator) -> SceneObject:
    """The textured room around the part: a sphere seen from inside (faces turned)."""
    import trimesh

    room = trimesh.creation.icosphere(subdivisions=3, radius=ROOM_RADIUS_M)
    room.apply_translation(centre)
    return SceneObject(
        ROOM,
        np.asarray(room.vertices),
        np.asarray(room.faces)[:, ::-1],
        rng.uniform(0.3, 0.8, size=3),
        0.02,
        4.0,
        look.background_contrast,
    )


def build_scene(
    part, sheet: SkinSheet, look, rng: np.random.Generator, markers: int = 0
) -> TwinScene:
    """Compose the scene of ``part`` with ``sheet``, clutter drawn for ``look`` and up to
    ``markers`` fiducial markers on the shell beside the skin (``TwinScene.markers``)."""
    taxels = sheet.truth_positions
    centre, outward, long_axis = _skin_axes(sheet)
    objects = _part_objects(part, sheet)
    # the draws from ``rng`` keep their order (clutter, markers, room, noise): a seed's scene
    # is the same scene
    for index in range(look.clutter):
        objects.append(_clutter_object(index, look, rng, centre, outward))
    placed = []
    if markers:
        from skincal.synth.markers import place_markers

        occluders = [(o.vertices, o.faces) for o in objects if o.kind in (SKIN, CONTEXT)]
        placed = place_markers(part.shell, taxels, outward, markers, rng, occluders=occluders)
        for marker in placed:
            vertices, faces = marker.mesh()
            objects.append(SceneObject(MARKER, vertices, faces, np.ones(3), 0.05, marker=marker))
    objects.append(_room_object(centre, look, rng))
    # look at the part of the skin that faces that way
    seen = sheet.truth_normals @ outward > 0.6
    centre = taxels[seen].mean(axis=0) if seen.any() else centre
    scene = TwinScene(objects, sheet, centre, outward, long_axis, SolidNoise(rng))
    scene.markers = placed
    return scene.build()
