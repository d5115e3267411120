"""A whole twin capture: variants of the part, the scene, the views, and the ground truth."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from skincal.capture.types import CameraIntrinsics, Capture, Frame
from skincal.errors import SkincalError
from skincal.model.builders import model_from_module_poses
from skincal.synth.render import render_view, visible_taxels
from skincal.synth.scene import build_scene
from skincal.synth.skin_looks import draw_skin_look, look_rng
from skincal.synth.skin_sheet import build_skin_sheet
from skincal.synth.styles import STYLES, draw_look
from skincal.synth.views import arc_views

HFOV_DEG = 69.0  # RealSense D435 colour camera
RESOLUTIONS = ((1280, 720), (848, 480), (640, 480))


@dataclass(frozen=True)
class Variant:
    """How this robot's skin differs from the reference: per-module in-plane remounting
    (shift rms ``remount_mm``, rotation rms ``remount_deg``), ``missing`` modules taken off,
    ``dead`` modules mounted but silent (kept in the truth, flagged)."""

    remount_mm: float = 0.0
    remount_deg: float = 0.0
    missing: int = 0
    dead: int = 0
    skin_thickness_mm: float = 0.6  # the PCB above the shell; 0: painted on its facets

    def __post_init__(self):
        if not (np.isfinite(self.skin_thickness_mm) and 0 <= self.skin_thickness_mm <= 5):
            raise SkincalError(
                f"must be 0-5 mm, got {self.skin_thickness_mm}", field="--skin-thickness-mm"
            )


@dataclass(frozen=True)
class RenderSettings:
    """How a twin capture is rendered: ``views`` views on an arc around the part, each
    ``resolution`` (width, height) pixels through the D435's colour camera (``HFOV_DEG``); the
    part mounted as ``variant`` says, the scene in ``style`` (``synth.styles``) with ``markers``
    ArUco markers on the shell beside the skin (truth ``markers``); the skin's own look
    ``skin_look`` (``synth.skin_looks``: the twin's, or one of real skin's that the detector
    never trained on), drawn far more widely with ``wide_look`` (for training). ``seed`` draws
    the part, the scene and the views (one generator, in that order) and the skin's look."""

    views: int = 3
    resolution: tuple[int, int] = (1280, 720)
    seed: int = 0
    style: str = "default"
    variant: Variant = Variant()
    markers: int = 0
    skin_look: str = "twin"
    wide_look: bool = False


def parse_resolution(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise SkincalError(f"expected WIDTHxHEIGHT, got '{text}'", field="--resolution") from None
    if w < 64 or h < 48 or w > 4096 or h > 4096:
        raise SkincalError(f"{w}x{h} is out of range", field="--resolution")
    return w, h


def apply_variant(model, layout, variant: Variant, rng: np.random.Generator):
    """The part as mounted on this robot; returns (model, dead module ids, missing ids)."""
    modules = [int(m) for m in model.modules]
    order = rng.permutation(modules)
    missing = set(int(m) for m in order[: variant.missing])
    dead = set(int(m) for m in order[variant.missing : variant.missing + variant.dead])
    poses = {}
    for m in modules:
        if m in missing:
            continue
        T = model.placements[m].T_frame_module.copy()
        if variant.remount_mm or variant.remount_deg:
            a = np.radians(rng.normal(scale=variant.remount_deg))
            shift = rng.normal(scale=variant.remount_mm * 1e-3, size=2)
            c, s = np.cos(a), np.sin(a)
            R = T[:3, :3] @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
            T[:3, 3] = T[:3, 3] + T[:3, :2] @ shift
            T[:3, :3] = R
        poses[m] = T
    if not poses:
        raise SkincalError("every module is missing: nothing to render", field="--missing")
    mounted = model_from_module_poses(layout, poses, model.frame, "twin truth")
    return mounted, sorted(dead), sorted(missing)


def _check_render_arguments(n_views: int, style: str) -> None:
    if n_views < 1:
        raise SkincalError("must be at least 1", field="--views")
    if style not in STYLES:
        raise SkincalError(f"unknown style '{style}'; styles: {', '.join(STYLES)}", field="--style")


def _board_albedos(skin, seed: int, model) -> dict | None:
    """Module id -> board albedo of a skin look (None: the twin's own look), drawn from a
    generator of its own so the scene's draws do not depend on the look."""
    if skin is None:
        return None
    board_rng = look_rng(seed + 1)
    return {int(m): skin.board_albedo(board_rng) for m in model.modules}


def _render_frames(scene, sheet, model, poses, intrinsics, look, rng, progress):
    """Render every pose of ``poses``: (frames, truth per frame, views)."""
    taxels = ~model.thermal
    ids = model.taxel_ids[taxels]
    positions = sheet.truth_positions[taxels]
    normals = sheet.truth_normals[taxels]
    thermal = ~taxels
    frames, truth_frames, views = [], [], []
    for index, T_link_cam in enumerate(poses):
        if progress is not None:
            progress("render views", index, len(poses))
        view = render_view(
            scene, np.asarray(T_link_cam, float), intrinsics, look, rng, positions, normals, ids
        )
        frames.append(Frame(view.color, view.depth, f"{index:06d}", view.T_link_cam))
        seen_thermal = visible_taxels(
            scene,
            view.T_link_cam,
            intrinsics,
            sheet.truth_positions[thermal],
            sheet.truth_normals[thermal],
            model.taxel_ids[thermal],
        )
        truth_frames.append(
            {
                "T_link_cam": view.T_link_cam.tolist(),
                "visible": view.visible,
                "visible_thermal": seen_thermal,
            }
        )
        views.append(view)
    return frames, truth_frames, views


@dataclass(frozen=True)
class _Mounting:
    """A variant as ``apply_variant`` drew it for one capture: the ``variant`` asked for, the
    ids of the modules it left ``dead`` (mounted, silent) and ``missing`` (taken off), sorted."""

    variant: Variant
    dead: list[int]
    missing: list[int]


def _truth(
    part, model, sheet, scene, look, mounting: _Mounting, truth_frames, settings: dict
) -> dict:
    """The ``truth.json`` contract of a capture; ``settings``: its seed, style, skin_look and
    wide_look, in that order (the file's key order)."""
    variant, dead, missing = mounting.variant, mounting.dead, mounting.missing
    taxels = ~model.thermal
    ids = model.taxel_ids[taxels]
    positions = sheet.truth_positions[taxels]
    normals = sheet.truth_normals[taxels]
    return {
        "link": part.link,
        "part": part.name,
        **settings,
        "look": {k: v for k, v in look.__dict__.items()},
        "variant": variant.__dict__,
        "dead_modules": dead,
        "missing_modules": missing,
        "taxels": [
            {
                "id": int(i),
                "module": int(i) // 12,
                "p_link": p.tolist(),
                "n_link": n.tolist(),
                "dead": int(i) // 12 in dead,
            }
            for i, p, n in zip(ids, positions, normals, strict=True)
        ],
        "thermal_pads": [
            {"id": int(i), "p_link": p.tolist()}
            for i, p in zip(model.taxel_ids[~taxels], sheet.truth_positions[~taxels], strict=True)
        ],
        "frames": truth_frames,
        "markers": [
            {"id": m.marker_id, "p_link": m.centre.tolist(), "size_m": m.size_m}
            for m in scene.markers
        ],
    }


def render_capture(part, settings: RenderSettings = RenderSettings(), poses=None, progress=None):
    """Render ``part`` as ``settings`` say; returns (Capture with T_link_cam per frame, truth
    dict, views).

    ``poses``: the views' T_link_cam (4 x 4, link frame from camera frame), in place of
    ``settings.views`` on an arc; ``progress(description, done, total)`` is told of each view
    rendered.

    ``truth`` follows the contract of ``truth.json``; ``views`` keep each frame's masks.
    """
    n_views, seed, style, variant = settings.views, settings.seed, settings.style, settings.variant
    _check_render_arguments(n_views, style)
    # one generator for the part, scene and views, drawn from in this order
    rng = np.random.default_rng(seed)
    model, dead, missing = apply_variant(part.model, part.layout, variant, rng)
    look = draw_look(style, rng)
    skin = draw_skin_look(settings.skin_look, look_rng(seed), settings.wide_look)
    boards = _board_albedos(skin, seed, model)
    sheet = build_skin_sheet(
        model, part.layout, part.shell, rng, boards, variant.skin_thickness_mm * 1e-3
    )
    scene = build_scene(part, sheet, look, rng, settings.markers)
    scene.skin_look = skin
    intrinsics = CameraIntrinsics.from_fov(settings.resolution[0], settings.resolution[1], HFOV_DEG)
    if poses is None:
        poses = arc_views(
            scene.centre, scene.outward, scene.long_axis, n_views, rng, STYLES[style].distance_m
        )
    frames, truth_frames, views = _render_frames(
        scene, sheet, model, poses, intrinsics, look, rng, progress
    )
    chosen = {
        "seed": seed,
        "style": style,
        "skin_look": settings.skin_look,
        "wide_look": settings.wide_look,
    }
    mounting = _Mounting(variant, dead, missing)
    truth = _truth(part, model, sheet, scene, look, mounting, truth_frames, chosen)
    return Capture(intrinsics, frames, f"twin:{part.name}"), truth, views
