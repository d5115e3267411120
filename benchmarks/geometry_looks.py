"""The geometry stage alone on the twin's skin looks: recall, precision and centre error.

The frames of ``detector_looks.py`` (the held-out parts in each skin look, style ``mixed``),
read by geometry (``skincal detect --method geometry``: the pad size from the depth), with its
modules completed and without (``pads only``), counting its taxels only. Quicker than
``detector_looks.py`` (no network, no adaptation), for side-by-side runs of the geometry
stage with another commit (the same command with ``PYTHONPATH`` on a ``git worktree``).

    .venv/bin/python benchmarks/geometry_looks.py --seed-base 3600000 --frames-per-look 4
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]


def main() -> None:
    # the same frames as benchmarks/detector_looks.py (this folder is on the path when run)
    from detector_looks import held_out_frame

    from skincal.detect.pattern_detector import pattern_detections
    from skincal.evaluate.detection import evaluate_frame
    from skincal.pipeline.detect_jobs import pad_pattern_of
    from skincal.synth.skin_looks import SKIN_LOOKS

    parser = argparse.ArgumentParser()
    parser.add_argument("--seed-base", type=int, default=3_600_000)
    parser.add_argument("--frames-per-look", type=int, default=4)
    parser.add_argument(
        "--out", default=str(REPO / "benchmarks" / "results" / "geometry_looks.json")
    )
    parser.add_argument(
        "--oblique-figure",
        metavar="PNG",
        help="draw the first copper frame's pads, as the ellipses geometry looked for, and exit",
    )
    parser.add_argument(
        "--outline-figure",
        metavar="PNG",
        help="draw the boards found by their outline in the first gold frame, and exit",
    )
    args = parser.parse_args()
    pattern = pad_pattern_of(None)
    if args.outline_figure:
        _, _, frame, seen, fx = held_out_frame("gold", SKIN_LOOKS.index("gold"), 0, args.seed_base)
        outline_figure(frame, seen, fx, pattern, Path(args.outline_figure))
        return
    if args.oblique_figure:
        _, _, frame, seen, fx = held_out_frame(
            "copper", SKIN_LOOKS.index("copper"), 0, args.seed_base
        )
        oblique_figure(frame, seen, fx, pattern, Path(args.oblique_figure))
        return
    methods = {"geometry": pattern, "geometry, pads only": replace(pattern, module_pads=None)}
    rows = []
    for index, look in enumerate(SKIN_LOOKS):
        totals = {m: {"counts": np.zeros(4), "errors": [], "seconds": 0.0} for m in methods}
        for j in range(args.frames_per_look):
            _, _, frame, seen, fx = held_out_frame(look, index, j, args.seed_base)
            for method, pads in methods.items():
                start = time.perf_counter()
                found = pattern_detections(frame.color, frame.depth, fx, pads).of_kind("taxel")
                totals[method]["seconds"] += time.perf_counter() - start
                matched, good, matched_any, detections, errors = evaluate_frame(found.uv, seen)
                totals[method]["counts"] += (matched, good, matched_any, detections)
                totals[method]["errors"] += list(errors)
        for method, t in totals.items():
            matched, good, matched_any, detections = t["counts"]
            rows.append(
                {
                    "skin_look": look,
                    "method": method,
                    "recall": matched / max(good, 1),
                    "precision": matched_any / max(detections, 1),
                    "median_error_px": float(np.median(t["errors"])) if t["errors"] else None,
                    "seconds_per_frame": t["seconds"] / args.frames_per_look,
                }
            )
    print_rows(rows)
    Path(args.out).write_text(
        json.dumps({"seed_base": args.seed_base, "rows": rows}, indent=1) + "\n"
    )


def print_rows(rows: list[dict]) -> None:
    """A markdown table of ``rows`` (skin_look, method, recall, precision, median_error_px or
    None, seconds_per_frame)."""
    print("| skin look | method | recall | precision | median error px | s per frame |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        error = "-" if r["median_error_px"] is None else f"{r['median_error_px']:.2f}"
        print(
            f"| {r['skin_look']} | {r['method']} | {100 * r['recall']:.1f} % | "
            f"{100 * r['precision']:.1f} % | {error} | {r['seconds_per_frame']:.2f} |"
        )


def oblique_figure(frame, seen: dict, fx: float, pattern, out: Path) -> None:
    """A crop of ``frame`` with each pad geometry found drawn as the ellipse it looked for
    there (green; a circle of the typical size where the depth has a hole), the visible pads
    it missed (red dots), enlarged 3 times."""
    import cv2
    from scipy.spatial import cKDTree

    from skincal.detect.filters import depth_gate
    from skincal.detect.foreshortening import ellipse_points, shape_at, shape_from_depth
    from skincal.detect.pattern_detector import pattern_detections

    found = pattern_detections(frame.color, frame.depth, fx, pattern).of_kind("taxel").uv
    skin = depth_gate(frame.depth)
    radius = fx * pattern.radius_m / np.where(skin, frame.depth, np.inf)
    squash = shape_from_depth(frame.depth, fx, skin, float(np.median(radius[skin])))
    truth = np.array([[p["u"], p["v"]] for p in seen["visible"]]).reshape(-1, 2)
    missed = truth[cKDTree(found).query(truth)[0] > 3] if len(found) else truth
    zoom = 3
    image = cv2.resize(
        frame.color[:, :, ::-1], None, fx=zoom, fy=zoom, interpolation=cv2.INTER_CUBIC
    )
    circle = np.stack(
        [np.cos(np.linspace(0, 2 * np.pi, 40)), np.sin(np.linspace(0, 2 * np.pi, 40))], 1
    )
    typical = float(np.median(radius[skin]))
    for uv, q in zip(found, shape_at(squash, found), strict=True):
        r = radius[int(round(uv[1])), int(round(uv[0]))]
        if not r:  # a hole in the depth (shiny pads): the identity there, the typical size
            r = typical
        outline = (uv + r * ellipse_points(q[None], circle)[0] + 0.5) * zoom
        cv2.polylines(image, [outline.astype(np.int32)], True, (0, 220, 0), 1, cv2.LINE_AA)
    for u, v in missed:
        cv2.circle(image, (int((u + 0.5) * zoom), int((v + 0.5) * zoom)), 3, (0, 0, 255), -1)
    top, left = (np.maximum(truth.min(axis=0)[::-1] - 20, 0) * zoom).astype(int)
    bottom, right = ((truth.max(axis=0)[::-1] + 20) * zoom).astype(int)
    cv2.imwrite(str(out), image[top:bottom, left:right])
    print(f"{out}: {len(found)} pads found, {len(missed)} of {len(truth)} visible missed")


def outline_figure(frame, seen: dict, fx: float, pattern, out: Path) -> None:
    """A crop of ``frame``, as it is (left) and with the boards found by their outline (cyan),
    the taxels geometry gives (green circles) and the visible taxels it missed (red dots),
    enlarged 2 times."""
    import cv2
    from scipy.spatial import cKDTree

    from skincal.detect.filters import depth_gate
    from skincal.detect.foreshortening import shape_from_depth
    from skincal.detect.module_outline import outlined_modules
    from skincal.detect.pattern_detector import pattern_detections

    found = pattern_detections(frame.color, frame.depth, fx, pattern).of_kind("taxel").uv
    skin = depth_gate(frame.depth)
    pitch = np.where(skin, fx * pattern.pitch_m / np.where(skin, frame.depth, 1.0), 0.0)
    squash = shape_from_depth(
        frame.depth, fx, skin, float(np.median(pitch[skin])) * pattern.radius_pitches
    )
    boards = outlined_modules(frame.color, pattern.module_outline, pitch, skin, squash)
    truth = np.array([[p["u"], p["v"]] for p in seen["visible"] if p["incidence_deg"] <= 60])
    missed = truth[cKDTree(found).query(truth)[0] > 3] if len(found) else truth
    zoom = 2
    plain = cv2.resize(
        frame.color[:, :, ::-1], None, fx=zoom, fy=zoom, interpolation=cv2.INTER_CUBIC
    )
    image = plain.copy()
    for corners in boards.placed(pattern.module_outline):
        cv2.polylines(
            image, [((corners + 0.5) * zoom).astype(np.int32)], True, (255, 255, 0), 1, cv2.LINE_AA
        )
    for u, v in found:
        cv2.circle(
            image, (int((u + 0.5) * zoom), int((v + 0.5) * zoom)), 5, (0, 220, 0), 1, cv2.LINE_AA
        )
    for u, v in missed:
        cv2.circle(image, (int((u + 0.5) * zoom), int((v + 0.5) * zoom)), 3, (0, 0, 255), -1)
    top, left = (np.maximum(truth.min(axis=0)[::-1] - 20, 0) * zoom).astype(int)
    bottom, right = ((truth.max(axis=0)[::-1] + 20) * zoom).astype(int)
    crop = np.s_[top:bottom, left:right]
    cv2.imwrite(str(out), np.hstack([plain[crop], image[crop]]))
    print(f"{out}: {len(boards)} boards, {len(found)} taxels, {len(missed)} of {len(truth)} missed")


if __name__ == "__main__":
    main()
