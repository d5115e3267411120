"""Render docs/images/twin_skin_looks.png: one close-up of the same part per skin look.

.venv/bin/python scripts/skin_looks_gallery.py docs/images
"""

from __future__ import annotations

import sys
from pathlib import Path

import cv2
import numpy as np

from skincal.synth.parts import load_part
from skincal.synth.skin_looks import SKIN_LOOKS
from skincal.synth.twin import RenderSettings, Variant, render_capture


def main(out: Path) -> None:
    part = load_part("left_leg_lower")
    tiles = []
    for look in SKIN_LOOKS:
        capture, _, views = render_capture(
            part, RenderSettings(1, (1280, 720), 800_001, "lab", Variant(), skin_look=look)
        )
        ys, xs = np.nonzero(views[0].skin_mask)
        cy, cx = int(np.median(ys)), int(np.median(xs))
        tile = capture.frames[0].color[cy - 80 : cy + 80, cx - 100 : cx + 100]
        tile = cv2.resize(tile[:, :, ::-1], None, fx=1.5, fy=1.5, interpolation=cv2.INTER_CUBIC)
        cv2.rectangle(tile, (0, 0), (tile.shape[1], 24), (0, 0, 0), -1)
        cv2.putText(tile, look, (8, 17), cv2.FONT_HERSHEY_SIMPLEX, 0.55, (255, 255, 255), 1)
        tiles.append(tile)
    cv2.imwrite(str(out / "twin_skin_looks.png"), np.concatenate(tiles, axis=1))


if __name__ == "__main__":
    main(Path(sys.argv[1] if len(sys.argv) > 1 else "docs/images"))
