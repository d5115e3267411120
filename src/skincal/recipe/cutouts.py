"""The twin's training data: labelled cutouts of rendered scenes, and fresh frames with their
truth for mining and thresholds. The detector learns on ``TRAINING_PARTS``; its benchmarks use
``HELD_OUT_PARTS``."""

from __future__ import annotations

import csv
import io
import json
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from skincal.errors import SkincalError
from skincal.fileio import into_staged_folder
from skincal.synth.parts import load_part
from skincal.synth.twin import RenderSettings, Variant, render_capture

if TYPE_CHECKING:
    from skincal.detect.dataset import Cutouts


# The detector is trained on these parts and styles; its benchmark uses the others.
TRAINING_PARTS = ("demo", "right_leg_lower", "left_leg_upper", "torso", "right_foot")


HELD_OUT_PARTS = ("left_leg_lower", "right_leg_upper", "left_forearm", "right_forearm")


# the skin looks (``synth.skin_looks``) training scenes take in turn, each drawn widely; the
# shipped weights saw the twin's own only
TWIN_LOOK = ("twin",)


CUTOUT_KINDS = (
    "taxel",
    "near",
    "thermal",
    "pcb",
    "edge",
    "corner",
    "gap",
    "offset",
    "glare",
    "background",
)


NEAR_SIGMA_PX = 1.0  # soft label exp(-d^2 / 2 sigma^2) of a window d px off a taxel centre


def cutout(image: np.ndarray, u: float, v: float, size: int) -> np.ndarray | None:
    """A size x size patch centred at (u, v) (sub-pixel, bilinear); None past the border."""
    import cv2

    half = size / 2.0
    h, w = image.shape[:2]
    if u - half < 0 or v - half < 0 or u + half > w - 1 or v + half > h - 1:
        return None
    # centre of a size x size patch sits between pixels (size/2 - 0.5) and (size/2 + 0.5)
    return cv2.getRectSubPix(image, (size, size), (float(u), float(v)))


def _taxel_samples(visible: list, rng: np.random.Generator) -> list[tuple]:
    """Per visible taxel: a ``taxel`` sample within half a pixel of its centre, an ``offset``
    one 4-7 px off and a ``near`` one 1-3.5 px off with a soft label."""
    samples = []
    for t in visible:
        samples.append(("taxel", t["u"] + rng.uniform(-0.5, 0.5), t["v"] + rng.uniform(-0.5, 0.5)))
        angle = rng.uniform(0, 2 * np.pi)
        r = rng.uniform(4.0, 7.0)
        samples.append(("offset", t["u"] + r * np.cos(angle), t["v"] + r * np.sin(angle)))
        # near misses get a soft label, so that scores peak sharply at the centre
        angle = rng.uniform(0, 2 * np.pi)
        r = rng.uniform(1.0, 3.5)
        soft = float(np.exp(-(r**2) / (2 * NEAR_SIGMA_PX**2)))
        samples.append(("near", t["u"] + r * np.cos(angle), t["v"] + r * np.sin(angle), soft))
    return samples


def _thermal_samples(
    visible_thermal: list, max_incidence_deg: float, n_neg: int, rng: np.random.Generator
) -> list[tuple]:
    """Up to ``n_neg // 6`` (at least 1) ``thermal`` samples at thermal pads the camera sees
    (not those behind the part or under an occluder)."""
    uv = np.array(
        [[t["u"], t["v"]] for t in visible_thermal if t["incidence_deg"] <= max_incidence_deg]
    ).reshape(-1, 2)
    return [("thermal", u, v) for u, v in uv[rng.permutation(len(uv))[: max(1, n_neg // 6)]]]


def _negative_pools(view) -> dict[str, np.ndarray]:
    """(H, W) bool masks of the pixels each kind of negative sample is drawn from."""
    import cv2

    skin = view.skin_mask & (view.taxel_mask < 0)
    kernel = np.ones((5, 5), np.uint8)
    edge = skin & ~cv2.erode(view.skin_mask.astype(np.uint8), kernel).astype(bool)
    near_pad = cv2.dilate((view.taxel_mask >= 0).astype(np.uint8), np.ones((3, 3), np.uint8))
    # corners of modules: skin pixels with much shell around them, which look
    # like a lone pad to a small window
    skin_share = cv2.blur(view.skin_mask.astype(np.float32), (9, 9))
    corner = view.skin_mask & (skin_share < 0.55) & (view.taxel_mask < 0)
    around = cv2.dilate(view.skin_mask.astype(np.uint8), np.ones((17, 17), np.uint8))
    return {
        "pcb": skin & ~edge & ~near_pad.astype(bool),
        "edge": edge,
        "corner": corner,
        "gap": around.astype(bool) & ~view.skin_mask,
        "glare": view.saturated & view.skin_mask,
        "background": ~cv2.dilate(view.skin_mask.astype(np.uint8), kernel).astype(bool),
    }


NEGATIVE_SHARES = {
    "pcb": 0.25,
    "edge": 0.15,
    "corner": 0.15,
    "gap": 0.1,
    "glare": 0.1,
    "background": 0.25,
}


def _negative_samples(view, n_neg: int, rng: np.random.Generator) -> list[tuple]:
    """About ``n_neg`` negative samples, each kind its share of them, at distinct pixels."""
    samples = []
    for kind, pool in _negative_pools(view).items():
        ys, xs = np.nonzero(pool)
        if not len(xs):
            continue
        pick = rng.choice(
            len(xs), size=min(len(xs), int(n_neg * NEGATIVE_SHARES[kind]) + 1), replace=False
        )
        samples += [(kind, float(xs[i]), float(ys[i])) for i in pick]
    return samples


def _frame_samples(
    view, visible_thermal: list, rng, max_incidence_deg: float, negatives_per_positive: float
) -> list[tuple]:
    """(kind, u, v[, label]) samples of one rendered view: taxels and near misses, thermal
    pads, then negatives; ``rng`` is drawn from in that order."""
    visible = [t for t in view.visible if t["incidence_deg"] <= max_incidence_deg]
    samples = _taxel_samples(visible, rng)
    n_neg = int(len(visible) * negatives_per_positive) + 10
    samples += _thermal_samples(visible_thermal, max_incidence_deg, n_neg, rng)
    samples += _negative_samples(view, n_neg, rng)
    return samples


def _write_patches(
    samples: list[tuple], image: np.ndarray, size: int, scene_id: str, index: int, rows, out
) -> None:
    """Cut and write ``images/*.png`` of each sample inside the image; appends their rows."""
    import cv2

    for sample in samples:
        kind, u, v = sample[:3]
        label = sample[3] if len(sample) > 3 else float(kind == "taxel")
        patch = cutout(image, u, v, size)
        if patch is None:
            continue
        name = f"{scene_id}_{index:02d}_{len(rows):07d}.png"
        cv2.imwrite(str(out / "images" / name), patch[:, :, ::-1])
        rows.append(
            {
                "file": f"images/{name}",
                "label": f"{label:.3g}",
                "kind": kind,
                "scene": scene_id,
                "u": f"{u:.2f}",
                "v": f"{v:.2f}",
            }
        )


def _write_splits(
    rows: list[dict], scenes: list[str], validation_fraction: float, rng, out: Path
) -> dict:
    """Put whole scenes in the validation split; write ``labels.csv`` and ``splits.json``;
    returns the splits."""
    from skincal.fileio import atomic_write_text

    order = rng.permutation(len(scenes))
    n_val = max(1, int(round(validation_fraction * len(scenes)))) if len(scenes) > 1 else 0
    validation = {scenes[i] for i in order[:n_val]}
    for row in rows:
        row["split"] = "val" if row["scene"] in validation else "train"
    buffer = io.StringIO()
    writer = csv.DictWriter(
        buffer,
        fieldnames=["file", "label", "kind", "scene", "split", "u", "v"],
        lineterminator="\n",
    )
    writer.writeheader()
    writer.writerows(rows)
    atomic_write_text(out / "labels.csv", buffer.getvalue())
    splits = {"train": sorted(set(scenes) - validation), "val": sorted(validation)}
    atomic_write_text(out / "splits.json", json.dumps(splits, indent=1))
    return splits


@dataclass(frozen=True)
class CutoutScenes:
    """The scenes a cutout dataset is cut from: ``scenes_per_part`` of each of ``parts``,
    ``views`` views each at ``resolution`` (width, height) pixels, or at each of a list of them
    in turn; the scenes take ``styles`` (default: every style) and ``skin_looks``
    (``synth.skin_looks``; default the twin's own) in turn, each look drawn widely unless
    ``wide_looks`` is false."""

    parts: list[str]
    scenes_per_part: int = 2
    views: int = 2
    resolution: tuple[int, int] | list[tuple[int, int]] = (848, 480)
    styles: list[str] | None = None
    skin_looks: list[str] | None = None
    wide_looks: bool = True


@into_staged_folder  # the whole dataset, or the old one left as it was
def synth_cutouts(
    out: Path,
    scenes: CutoutScenes,
    size: int = 16,
    seed: int = 0,
    negatives_per_positive: float = 3.0,
    validation_fraction: float = 0.25,
    max_incidence_deg: float = 60.0,
) -> dict:
    """Render ``scenes`` and cut labelled patches of ``size`` pixels; ``labels.csv`` and
    ``splits.json`` name the scene of every patch, and no scene is in both splits. Returns
    counts."""
    from skincal.model.urdf import RobotDescription
    from skincal.synth.styles import STYLES

    parts, scenes_per_part, views = scenes.parts, scenes.scenes_per_part, scenes.views
    resolution, styles = scenes.resolution, scenes.styles
    skin_looks, wide_looks = scenes.skin_looks, scenes.wide_looks
    styles = styles or list(STYLES)
    rng = np.random.default_rng(seed)
    out = Path(out)
    (out / "images").mkdir()
    description = None
    rows, scene_ids = [], []
    for part_name in parts:
        if part_name != "demo" and description is None:
            description = RobotDescription.load()
        part = load_part(part_name, description)
        for k in range(scenes_per_part):
            scene_seed = int(rng.integers(1 << 31))
            style = styles[(len(scene_ids)) % len(styles)]
            skin_look = (skin_looks or ["twin"])[len(scene_ids) % len(skin_looks or ["twin"])]
            scene_id = f"{part_name}-{k:03d}"
            scene_ids.append(scene_id)
            variant = Variant(remount_mm=0.5, remount_deg=1.0, missing=int(rng.integers(0, 2)))
            sizes = resolution if isinstance(resolution, list) else [resolution]
            capture, truth, rendered = render_capture(
                part,
                RenderSettings(
                    views,
                    sizes[(len(scene_ids) - 1) % len(sizes)],
                    scene_seed,
                    style,
                    variant,
                    skin_look=skin_look,
                    wide_look=wide_looks,
                ),
            )
            for index, (frame, view) in enumerate(zip(capture.frames, rendered, strict=True)):
                visible_thermal = truth["frames"][index]["visible_thermal"]
                samples = _frame_samples(
                    view, visible_thermal, rng, max_incidence_deg, negatives_per_positive
                )
                _write_patches(samples, frame.color, size, scene_id, index, rows, out)
    splits = _write_splits(rows, scene_ids, validation_fraction, rng, out)
    counts = {kind: sum(r["kind"] == kind for r in rows) for kind in CUTOUT_KINDS}
    return {"patches": len(rows), "scenes": len(scene_ids), "kinds": counts, "splits": splits}


def check_skin_looks(looks) -> None:
    """Raise naming ``--skin-looks`` unless ``looks`` is a non-empty list of known looks."""
    from skincal.synth.skin_looks import SKIN_LOOKS

    unknown = [name for name in looks if name not in SKIN_LOOKS]
    if not looks or unknown:
        raise SkincalError(
            f"unknown skin look(s) {', '.join(unknown) or '(none given)'}; looks: "
            + ", ".join(SKIN_LOOKS),
            field="--skin-looks",
        )


def make_twin_cutouts(
    out: Path,
    seed: int = 0,
    parts=TRAINING_PARTS,
    scenes: int = 4,
    views: int = 2,
    skin_looks=TWIN_LOOK,
    wide_looks: bool = True,
) -> dict:
    from skincal.synth.styles import TRAINING_STYLES

    rendered = CutoutScenes(
        list(parts),
        scenes,
        views,
        [(1280, 720), (848, 480)],
        list(TRAINING_STYLES),
        list(skin_looks),
        wide_looks,
    )
    return synth_cutouts(out, rendered, 16, seed)


def training_frames(seed: int, scenes: int, parts=TRAINING_PARTS, skin_looks=TWIN_LOOK):
    """(frame, truth frame, fx) of freshly rendered training-part scenes, two views each,
    taking ``skin_looks`` in turn (drawn widely)."""
    from skincal.synth.parts import load_part
    from skincal.synth.styles import TRAINING_STYLES
    from skincal.synth.twin import RenderSettings, Variant, render_capture

    rng = np.random.default_rng(seed)
    for k in range(scenes):
        part = load_part(parts[k % len(parts)])
        style = TRAINING_STYLES[k % len(TRAINING_STYLES)]
        resolution = (1280, 720) if k % 3 else (848, 480)  # mostly the resolution used
        capture, truth, _ = render_capture(
            part,
            RenderSettings(
                2,
                resolution,
                int(rng.integers(1 << 31)),
                style,
                Variant(remount_mm=0.5, remount_deg=1.0),
                skin_look=skin_looks[k % len(skin_looks)],
                wide_look=True,
            ),
        )
        for frame, truth_frame in zip(capture.frames, truth["frames"], strict=True):
            yield frame, truth_frame, capture.intrinsics.fx


def threshold_frames(seed: int, scenes: int = 4, skin_looks=TWIN_LOOK) -> list:
    """(frame, truth frame, fx) of freshly rendered training-part frames, one per scene, for
    choosing score thresholds; the scenes take ``skin_looks`` in turn (drawn widely)."""
    from skincal.synth.parts import load_part
    from skincal.synth.styles import TRAINING_STYLES
    from skincal.synth.twin import RenderSettings, Variant, render_capture

    rng = np.random.default_rng(seed)
    frames = []
    for k in range(scenes):
        part = load_part(TRAINING_PARTS[1 + k % (len(TRAINING_PARTS) - 1)])
        capture, truth, _ = render_capture(
            part,
            RenderSettings(
                1,
                (1280, 720),
                int(rng.integers(1 << 31)),
                TRAINING_STYLES[k % len(TRAINING_STYLES)],
                Variant(remount_mm=0.5, remount_deg=1.0),
                skin_look=skin_looks[k % len(skin_looks)],
                wide_look=True,
            ),
        )
        frames.append((capture.frames[0], truth["frames"][0], capture.intrinsics.fx))
    return frames


def cutout_set(images: list, labels: list, kind: str, size: int, offsets=None) -> Cutouts:
    from skincal.detect.dataset import Cutouts

    n = len(images)
    offset = None if offsets is None else np.array(offsets, np.float32).reshape(n, 2)
    return Cutouts(
        np.array(images, dtype=np.uint8).reshape(n, size, size, 3),
        np.array(labels, np.float32).reshape(n),
        np.zeros(n, np.float32),
        np.full(n, kind),
        np.full(n, "bootstrap"),
        np.full(n, "train"),
        offset,
    )
