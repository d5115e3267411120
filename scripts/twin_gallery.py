"""Render the example figures of docs/twin.md (seeded; needs the iCub reference files).

.venv/bin/python scripts/twin_gallery.py docs/images
"""

from __future__ import annotations

import sys
from pathlib import Path

import cv2
import numpy as np

from skincal.model.urdf import RobotDescription
from skincal.synth.parts import load_part
from skincal.synth.twin import RenderSettings, Variant, render_capture

GALLERY = [
    ("right_leg_lower", "default", 1),
    ("left_leg_upper", "clutter", 2),
    ("right_foot", "lab", 3),
    ("torso", "glare", 4),
    ("right_forearm", "dim", 5),
    ("demo", "default", 6),
]


def label(image: np.ndarray, text: str) -> np.ndarray:
    out = image.copy()
    cv2.rectangle(out, (0, 0), (out.shape[1], 26), (0, 0, 0), -1)
    cv2.putText(out, text, (8, 19), cv2.FONT_HERSHEY_SIMPLEX, 0.55, (255, 255, 255), 1, cv2.LINE_AA)
    return out


def depth_colour(depth: np.ndarray) -> np.ndarray:
    valid = depth > 0
    lo, hi = np.percentile(depth[valid], [2, 60]) if valid.any() else (0, 1)
    scaled = np.clip((depth - lo) / max(hi - lo, 1e-6), 0, 1)
    image = cv2.applyColorMap((scaled * 255).astype(np.uint8), cv2.COLORMAP_TURBO)
    image[~valid] = 0
    return image[:, :, ::-1]


def main(out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    robot = RobotDescription.load()
    tiles, closeups = [], []
    for name, style, seed in GALLERY:
        part = load_part(name, robot)
        capture, truth, views = render_capture(
            part,
            RenderSettings(1, (1280, 720), seed, style, Variant(remount_mm=0.5, remount_deg=1.0)),
        )
        frame = capture.frames[0]
        tiles.append(
            label(
                cv2.resize(frame.color, (640, 360), interpolation=cv2.INTER_AREA),
                f"{name} / style {style} / seed {seed}",
            )
        )
        if name in ("right_leg_lower", "torso"):
            visible = truth["frames"][0]["visible"]
            u = int(np.median([t["u"] for t in visible]))
            v = int(np.median([t["v"] for t in visible]))
            crop = frame.color[max(0, v - 90) : v + 90, max(0, u - 160) : u + 160]
            closeups.append(
                label(
                    cv2.resize(crop, (640, 360), interpolation=cv2.INTER_NEAREST),
                    f"{name}: 320x180 px crop at full resolution",
                )
            )
            depth = frame.depth[max(0, v - 90) : v + 90, max(0, u - 160) : u + 160]
            closeups.append(
                label(
                    cv2.resize(depth_colour(depth), (640, 360), interpolation=cv2.INTER_NEAREST),
                    f"{name}: depth of the same crop (black = no data)",
                )
            )
    grid = np.vstack([np.hstack(tiles[i : i + 2]) for i in range(0, len(tiles), 2)])
    cv2.imwrite(str(out / "twin_gallery.png"), grid[:, :, ::-1])
    closeup = np.vstack([np.hstack(closeups[i : i + 2]) for i in range(0, len(closeups), 2)])
    cv2.imwrite(str(out / "twin_closeups.png"), closeup[:, :, ::-1])


if __name__ == "__main__":
    main(Path(sys.argv[1] if len(sys.argv) > 1 else "docs/images"))
