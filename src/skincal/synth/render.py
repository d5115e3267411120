"""Rendering one view of a twin scene: ray casting (Open3D, CPU), shading, sensors, truth.

Shading is Lambert plus Blinn-Phong specular from a ring light at the camera and an optional
side light (with shadows), plus ambient; the skin's albedo comes from the flat pad-offset
coordinates interpolated over the draped sheet: PCB green, taxel pads with a dark rim, smaller
copper thermal pads, traces, module edges, and the shell showing through the gaps.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from skincal.capture.types import CameraIntrinsics
from skincal.synth.scene import MARKER, SHELL, SKIN, TwinScene
from skincal.synth.sensor import color_sensor, depth_sensor

# pads as the camera sees them relative to the PCB around them (8-bit), then linearised:
# taxel pads a lighter, yellower green; thermal pads copper
TAXEL_PAD_LIFT = 1.45
TAXEL_PAD_TINT = np.array([1.25, 1.0, 0.8])
THERMAL_PAD_RGB = np.array([0.30, 0.16, 0.07])
RIM_M = 0.35e-3
TRACE_HALF_WIDTH_M = 0.15e-3
# traces between pads (pad-offset frame), as on the module's top copper layer
TRACE_PAIRS = ((0, 1), (2, 3), (4, 5), (7, 8), (9, 11), (3, 11), (6, 7), (10, 9))
OCCLUSION_TOLERANCE_M = 1.5e-3
# skin painted on the shell (thinner than this) lies in the shell's facets, and its draped
# triangles dip under them by their sag: within this much along the ray the skin is seen
SKIN_ON_SHELL_M = 0.3e-3


@dataclass
class View:
    """``color`` (H, W, 3) uint8; ``depth`` (H, W) float32 m (0 = none); ``taxel_mask`` (H, W)
    int32 taxel id or -1; ``skin_mask`` and ``saturated`` (H, W) bool; ``visible``
    [{id, u, v, incidence_deg}]; ``T_link_cam`` (4, 4)."""

    color: np.ndarray
    depth: np.ndarray
    taxel_mask: np.ndarray
    skin_mask: np.ndarray
    saturated: np.ndarray
    visible: list
    T_link_cam: np.ndarray


def _cast(scene: TwinScene, origins: np.ndarray, directions: np.ndarray) -> dict:
    import open3d as o3d

    rays = np.concatenate([origins, directions], axis=-1).astype(np.float32)
    answer = scene.raycaster.cast_rays(o3d.core.Tensor(rays))
    return {k: v.numpy() for k, v in answer.items()}


def _cast_skin_first(scene: TwinScene, origins: np.ndarray, directions: np.ndarray) -> dict:
    """``_cast``, but on skin painted on the shell (``sheet.thickness_m`` under
    ``SKIN_ON_SHELL_M``) a ray that hits the shell less than ``SKIN_ON_SHELL_M`` in front of
    the skin hits the skin: without it the painted skin shows the shell's colour in patches
    (coplanar triangles, float32 ties). A thicker sheet is drawn as it lies."""
    import open3d as o3d

    hit = _cast(scene, origins, directions)
    if scene.sheet.thickness_m >= SKIN_ON_SHELL_M or not len(scene.skin_geometry_ids):
        return hit
    shell_ids = [gid for gid, obj in enumerate(scene.objects) if obj.kind == SHELL]
    on_shell = np.flatnonzero(np.isin(hit["geometry_ids"].astype(np.int64), shell_ids))
    if not len(on_shell):
        return hit
    rays = np.concatenate([origins[on_shell], directions[on_shell]], axis=-1).astype(np.float32)
    skin = {k: v.numpy() for k, v in scene.skin_raycaster.cast_rays(o3d.core.Tensor(rays)).items()}
    under = np.isfinite(skin["t_hit"]) & (skin["t_hit"] - hit["t_hit"][on_shell] < SKIN_ON_SHELL_M)
    rows = on_shell[under]
    for key, values in skin.items():
        if key == "geometry_ids":
            hit[key][rows] = scene.skin_geometry_ids[values[under]].astype(hit[key].dtype)
        else:
            hit[key][rows] = values[under]
    return hit


def _segment_distance(q: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance of points q (N, 2) to segments a-b (N, K, 2) -> (N, K)."""
    ab = b - a
    t = np.clip(
        np.einsum("nkd,nkd->nk", q[:, None] - a, ab)
        / np.maximum(np.einsum("nkd,nkd->nk", ab, ab), 1e-12),
        0,
        1,
    )
    return np.linalg.norm(q[:, None] - (a + t[..., None] * ab), axis=-1)


def _on_trace(q: np.ndarray, pads: np.ndarray) -> np.ndarray:
    """(N,) bool: the points ``q`` (N, 2) on a trace between their module's pads (N, 12, 2)."""
    a = pads[:, [i for i, _ in TRACE_PAIRS]]
    b = pads[:, [j for _, j in TRACE_PAIRS]]
    return _segment_distance(q, a, b).min(axis=1) < TRACE_HALF_WIDTH_M


def _skin_albedo(
    scene: TwinScene, face: np.ndarray, bary: np.ndarray, footprint_m: np.ndarray | None = None
):
    """Albedo (N, 3), specular weight (N,), taxel pad id (N,) (-1 elsewhere) of skin hits.

    ``footprint_m`` (N,) metres: the width of each hit's pixel on the sheet; a skin look
    (``scene.skin_look``) averages its albedo over it (``skin_look_albedo``)."""
    sheet = scene.sheet
    tri = sheet.faces[face]
    w = np.c_[1 - bary[:, 0] - bary[:, 1], bary[:, 0], bary[:, 1]]
    q = np.einsum("nk,nkd->nd", w, sheet.uv[tri])
    module = sheet.face_module[face]
    if scene.skin_look is not None:
        return skin_look_albedo(scene, q, module, footprint_m)
    # the twin's own look is sampled at the pixel centre, as the shipped networks and the
    # twin's benchmark series saw it; its rims (0.35 mm) are a pixel wide or more
    pads = scene.pad_table[module]
    distance = np.linalg.norm(pads - q[:, None], axis=-1)
    nearest = np.argmin(distance, axis=1)
    d = distance[np.arange(len(q)), nearest]
    radius = scene.radius_table[module, nearest]
    thermal = scene.thermal_table[module, nearest]
    pcb = scene.rgb_table[module]
    albedo = pcb.copy()
    specular = np.zeros(len(q))
    on_trace = _on_trace(q, pads)
    albedo[on_trace] = pcb[on_trace] * 1.25
    on_pad = d < radius
    taxel_pad = on_pad & ~thermal
    thermal_pad = on_pad & thermal
    albedo[taxel_pad] = np.clip(pcb[taxel_pad] * TAXEL_PAD_LIFT * TAXEL_PAD_TINT, 0, 1)
    albedo[thermal_pad] = THERMAL_PAD_RGB
    rim = (d >= radius - RIM_M) & (d < radius + 0.15e-3)
    albedo[rim] = pcb[rim] * 0.5
    specular[on_pad] = 1.0
    pad_id = np.where(taxel_pad & (d < radius - RIM_M), module * 12 + nearest, -1)
    return albedo, specular, pad_id


# Sub-pixel offsets (pixel units) a skin look's albedo is averaged over: a rotated 2x2 grid,
# which resolves near-horizontal and near-vertical edges with four levels as well as a 4x4
# grid does
SUPERSAMPLE_OFFSETS = np.array([[0.125, 0.375], [0.375, -0.125], [-0.125, -0.375], [-0.375, 0.125]])


def skin_look_albedo(scene: TwinScene, q: np.ndarray, module: np.ndarray, footprint_m):
    """``_skin_albedo`` for a ``synth.skin_looks.SkinLook`` other than the twin's own, at sheet
    points ``q`` (N, 2) metres of modules ``module`` (N,).

    A camera pixel integrates the light over its area; a look's rings (0.12-0.5 mm) and traces
    are thinner than a 1280x720 pixel (0.3-0.5 mm on the skin), so sampling them at the pixel
    centre only draws them or not at random. So the albedo and the specular weight are
    averaged over ``SUPERSAMPLE_OFFSETS`` of a square of side ``footprint_m`` (N,) metres
    around each point (isotropic: the stretch of an oblique view is not modelled); the pad id
    is the centre's. ``footprint_m`` None: the centre only."""
    albedo, specular, pad_id = _look_albedo_at(scene, q, module)
    if footprint_m is None:
        return albedo, specular, pad_id
    albedo, specular = np.zeros_like(albedo), np.zeros_like(specular)
    for offset in SUPERSAMPLE_OFFSETS:
        a, spec, _ = _look_albedo_at(scene, q + footprint_m[:, None] * offset, module)
        albedo += a / len(SUPERSAMPLE_OFFSETS)
        specular += spec / len(SUPERSAMPLE_OFFSETS)
    return albedo, specular, pad_id


def _look_albedo_at(scene: TwinScene, q: np.ndarray, module: np.ndarray):
    """Albedo (N, 3), specular weight (N,) and taxel pad id (N,) of the skin look at the
    sheet points ``q`` (N, 2) metres of modules ``module`` (N,); ``scene.noise``
    (``textures.SolidNoise``) places its stains."""
    from skincal.synth.styles import linear_albedo

    look = scene.skin_look
    pads = scene.pad_table[module]
    distance = np.linalg.norm(pads - q[:, None], axis=-1)
    nearest = np.argmin(distance, axis=1)
    d = distance[np.arange(len(q)), nearest]
    radius = scene.radius_table[module, nearest] * look.radius_scale
    thermal = scene.thermal_table[module, nearest]
    pcb = scene.rgb_table[module]
    albedo = pcb.copy()
    specular = np.zeros(len(q))
    if look.traces:
        on_trace = _on_trace(q, pads)
        albedo[on_trace] = pcb[on_trace] * 1.25
    on_pad = d < radius
    if look.pads == "lighter":
        albedo[on_pad] = np.clip(pcb[on_pad] * look.pad_gain, 0, 1)
    elif look.pads == "darker":
        albedo[on_pad] = pcb[on_pad] * look.pad_gain
    elif look.pads == "solid":
        albedo[on_pad] = linear_albedo(look.pad_rgb8)
    # outlined: a thin dark ring on the board's own colour, the inside as the board
    ring = on_pad & (d >= radius - look.ring_m) if look.pads == "outlined" else on_pad & False
    albedo[ring] = pcb[ring] * look.ring_gain
    if look.rim:
        rim = (d >= radius - RIM_M) & (d < radius + 0.15e-3)
        albedo[rim] = pcb[rim] * 0.5
    if look.stain_cover > 0:
        albedo = _stained(albedo, q, look, scene.noise)
    # a gold board is metal all over; elsewhere the pads are the glossy part
    specular[:] = 0.6 if look.pads == "outlined" else 0.0
    specular[on_pad & ~ring] = 1.0
    inside = radius - max(RIM_M, look.ring_m)
    pad_id = np.where(on_pad & ~thermal & (d < inside), module * 12 + nearest, -1)
    return albedo, specular, pad_id


# stains: blobs of about this size, opaque up to this much
STAIN_WAVES_PER_M = 50.0
STAIN_OPACITY = 0.35


def _stained(albedo: np.ndarray, q: np.ndarray, look, noise) -> np.ndarray:
    """``albedo`` (N, 3) under glue stains covering about ``look.stain_cover`` of the sheet,
    at sheet points ``q`` (N, 2) metres."""
    from scipy.stats import norm

    from skincal.synth.styles import linear_albedo

    field = noise(np.c_[q, np.zeros(len(q))], STAIN_WAVES_PER_M)
    # the noise is about normal around 0.5 with a spread of 0.15
    threshold = 0.5 + 0.15 * norm.ppf(1.0 - look.stain_cover)
    opacity = STAIN_OPACITY * np.clip((field - threshold) / 0.03, 0.0, 1.0)
    stain = linear_albedo(look.stain_rgb8)
    return albedo * (1 - opacity[:, None]) + stain * opacity[:, None]


def _camera_quirks(radiance: np.ndarray, look, skin_look):
    """Radiance (H, W, 3) and the style's ``Look`` with a wide skin look's white balance,
    defocus and motion blur applied (before the sensor, as optics would) and its JPEG
    quality; unchanged for other looks."""
    import cv2

    if skin_look is None:
        return radiance, look
    from dataclasses import replace

    radiance = radiance * skin_look.white_balance
    if skin_look.defocus_px > 0:
        radiance = cv2.GaussianBlur(radiance.astype(np.float32), (0, 0), skin_look.defocus_px)
    if skin_look.motion_px > 0:
        n = int(np.ceil(skin_look.motion_px)) * 2 + 1
        kernel = np.zeros((n, n), np.float32)
        angle = np.radians(skin_look.motion_deg)
        for t in np.linspace(-0.5, 0.5, 4 * n):
            u = n // 2 + t * skin_look.motion_px * np.cos(angle)
            v = n // 2 + t * skin_look.motion_px * np.sin(angle)
            kernel[int(round(v)), int(round(u))] += 1.0
        radiance = cv2.filter2D(radiance.astype(np.float32), -1, kernel / kernel.sum())
    if skin_look.jpeg_quality is not None:
        look = replace(look, jpeg_quality=skin_look.jpeg_quality)
    return radiance, look


_BITMAPS: dict = {}


def _bitmap(marker) -> np.ndarray:
    key = (marker.marker_id, 240)
    if key not in _BITMAPS:
        _BITMAPS[key] = marker.bitmap(240)
    return _BITMAPS[key]


@dataclass
class _Hits:
    """What the camera's rays hit, one entry per pixel (P = H W): ``rays_cam`` (P, 3) camera
    frame (z = 1), ``directions`` (P, 3) link frame, ``t`` (P,) ray parameter (inf: nothing),
    ``found`` (P,) bool, ``geometry`` (P,) object index (-1: none), ``points`` (P, 3) metres
    and ``normals`` (P, 3) facing the camera, link frame, ``footprint_m`` (P,) a pixel's width
    there, and the raycaster's ``raw`` answer."""

    rays_cam: np.ndarray
    directions: np.ndarray
    t: np.ndarray
    found: np.ndarray
    geometry: np.ndarray
    points: np.ndarray
    normals: np.ndarray
    footprint_m: np.ndarray
    raw: dict


def _cast_camera_rays(scene: TwinScene, T_link_cam: np.ndarray, intrinsics) -> _Hits:
    """Cast one ray per pixel of the camera at ``T_link_cam`` into the scene."""
    rays_cam = intrinsics.pixel_rays().reshape(-1, 3)
    R, origin = T_link_cam[:3, :3], T_link_cam[:3, 3]
    directions = rays_cam @ R.T
    origins = np.broadcast_to(origin, directions.shape)
    hit = _cast_skin_first(scene, origins, directions)
    t = hit["t_hit"]
    found = np.isfinite(t)
    geometry = np.where(found, hit["geometry_ids"].astype(np.int64), -1)
    points = origins + directions * np.where(found, t, 0)[:, None]
    normals = hit["primitive_normals"].astype(float)
    facing = np.einsum("ij,ij->i", normals, directions) > 0
    normals[facing] *= -1.0  # shade the side the camera sees
    # a pixel's width on a surface facing the camera at the hit's depth
    footprint_m = np.where(found, t * rays_cam[:, 2], 0.0) / intrinsics.fx
    return _Hits(rays_cam, directions, t, found, geometry, points, normals, footprint_m, hit)


def _materials(scene: TwinScene, hits: _Hits, look):
    """Per pixel: albedo (P, 3), specular (P,), shininess (P,) and taxel id (P,) int32 (-1:
    not on a pad) of the object each ray hit."""
    n = len(hits.t)
    albedo = np.zeros((n, 3))
    specular = np.zeros(n)
    shininess = np.full(n, 10.0)
    taxel_mask = np.full(n, -1, dtype=np.int32)
    for gid, obj in enumerate(scene.objects):
        sel = hits.geometry == gid
        if not sel.any():
            continue
        if obj.kind == SKIN:
            a, spec, pad_id = _skin_albedo(
                scene,
                hits.raw["primitive_ids"][sel],
                hits.raw["primitive_uvs"][sel].astype(float),
                hits.footprint_m[sel],
            )
            albedo[sel] = a
            specular[sel] = look.specular + spec * (look.pad_specular - look.specular)
            shininess[sel] = look.shininess
            taxel_mask[sel] = pad_id
        elif obj.kind == MARKER:
            grey = obj.marker.albedo_at(hits.points[sel], _bitmap(obj.marker))
            albedo[sel] = grey[:, None] * np.ones(3)
            specular[sel] = obj.specular
            shininess[sel] = 20.0
        else:
            texture = scene.noise.fractal(hits.points[sel], obj.texture_frequency)
            albedo[sel] = (
                obj.rgb * (1 - obj.texture_contrast + 2 * obj.texture_contrast * texture)[:, None]
            )
            specular[sel] = obj.specular
            shininess[sel] = 20.0
    return albedo, specular, shininess, taxel_mask


def _shade(scene: TwinScene, hits: _Hits, T_link_cam, look, albedo, specular, shininess):
    """Radiance (P, 3): ambient, plus Lambert and Blinn-Phong from the ring light at the camera
    and the style's side light (with shadows); 0 where the ray hit nothing."""
    R, origin = T_link_cam[:3, :3], T_link_cam[:3, 3]
    points, normals = hits.points, hits.normals
    view_dir = -hits.directions
    radiance = albedo * look.ambient
    lights = [(origin + R @ np.array([0.0, -0.03, 0.0]), look.ring_light, False)]
    if look.side_light > 0.01:
        side = origin + R @ np.array([0.35, -0.25, 0.1])
        lights.append((side, look.side_light, True))
    for position, intensity, shadows in lights:
        to_light = position - points
        distance = np.linalg.norm(to_light, axis=1)
        l_dir = to_light / np.maximum(distance, 1e-9)[:, None]
        falloff = intensity * (0.4 / np.maximum(distance, 0.05)) ** 2
        lit = np.ones(len(hits.t), bool)
        if shadows:
            start = points + normals * 1e-4
            shadow = _cast(scene, start, l_dir)
            lit = ~(shadow["t_hit"] < distance - 1e-3)
        diffuse = np.clip(np.einsum("ij,ij->i", normals, l_dir), 0, None)
        half = l_dir + view_dir
        half /= np.maximum(np.linalg.norm(half, axis=1), 1e-9)[:, None]
        spec = specular * np.clip(np.einsum("ij,ij->i", normals, half), 0, None) ** shininess
        radiance += (lit * falloff)[:, None] * (albedo * diffuse[:, None] + spec[:, None])
    radiance[~hits.found] = 0.0
    return radiance


def _skin_pixels(scene: TwinScene, geometry: np.ndarray) -> np.ndarray:
    """(P,) bool: the pixels whose ray hit a skin object."""
    skin = np.zeros(len(geometry), bool)
    for gid, obj in enumerate(scene.objects):
        if obj.kind == SKIN:
            skin |= geometry == gid
    return skin


def render_view(
    scene: TwinScene,
    T_link_cam: np.ndarray,
    intrinsics: CameraIntrinsics,
    look,
    rng: np.random.Generator,
    truth_positions: np.ndarray,
    truth_normals: np.ndarray,
    truth_ids: np.ndarray,
) -> View:
    """Render one view and the truth it shows."""
    h, w = intrinsics.height, intrinsics.width
    hits = _cast_camera_rays(scene, T_link_cam, intrinsics)
    albedo, specular, shininess, taxel_mask = _materials(scene, hits, look)
    radiance = _shade(scene, hits, T_link_cam, look, albedo, specular, shininess)
    radiance = radiance.reshape(h, w, 3)
    radiance, look = _camera_quirks(radiance, look, scene.skin_look)
    # the sensors draw from ``rng``: colour first, then depth
    color = color_sensor(radiance, look, rng)
    saturated = (radiance * look.exposure).max(axis=2) >= 1.0
    z = np.where(hits.found, hits.t * hits.rays_cam[:, 2], np.inf).reshape(h, w)
    view_dir = -hits.directions
    incidence = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", hits.normals, view_dir), -1, 1)))
    depth = depth_sensor(z, incidence.reshape(h, w), saturated, intrinsics.fx, rng)
    visible = visible_taxels(
        scene, T_link_cam, intrinsics, truth_positions, truth_normals, truth_ids
    )
    skin = _skin_pixels(scene, hits.geometry)
    return View(
        color, depth, taxel_mask.reshape(h, w), skin.reshape(h, w), saturated, visible, T_link_cam
    )


def visible_taxels(scene, T_link_cam, intrinsics, positions, normals, ids) -> list:
    """Taxels in the image, facing the camera and not occluded, with pixel and incidence.

    The ray to a taxel must end on the skin: where the draped sheet dips under the shell (a
    module's edge on a concave part), the shell hides the pad even within the occlusion
    tolerance."""
    R, origin = T_link_cam[:3, :3], T_link_cam[:3, 3]
    points_cam = (positions - origin) @ R
    to_camera = origin - positions
    distance = np.linalg.norm(to_camera, axis=1)
    cosine = np.einsum("ij,ij->i", normals, to_camera) / distance
    ahead = points_cam[:, 2] > 0.05
    uv = np.full((len(positions), 2), -1.0)
    uv[ahead] = intrinsics.project(points_cam[ahead])
    inside = (
        ahead
        & (uv[:, 0] >= 0)
        & (uv[:, 0] <= intrinsics.width - 1)
        & (uv[:, 1] >= 0)
        & (uv[:, 1] <= intrinsics.height - 1)
    )
    candidates = np.flatnonzero(inside & (cosine > 0))
    if not len(candidates):
        return []
    directions = -to_camera[candidates] / distance[candidates, None]
    hit = _cast_skin_first(scene, np.broadcast_to(origin, directions.shape), directions)
    skin_ids = [gid for gid, obj in enumerate(scene.objects) if obj.kind == SKIN]
    clear = (hit["t_hit"] >= distance[candidates] - OCCLUSION_TOLERANCE_M) & np.isin(
        hit["geometry_ids"].astype(np.int64), skin_ids
    )
    out = []
    for index in candidates[clear]:
        out.append(
            {
                "id": int(ids[index]),
                "u": float(uv[index, 0]),
                "v": float(uv[index, 1]),
                "incidence_deg": float(np.degrees(np.arccos(np.clip(cosine[index], -1, 1)))),
            }
        )
    return out
