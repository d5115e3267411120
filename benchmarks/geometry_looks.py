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
    args = parser.parse_args()
    pattern = pad_pattern_of(None)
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
    print("| skin look | method | recall | precision | median error px | s per frame |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        error = "-" if r["median_error_px"] is None else f"{r['median_error_px']:.2f}"
        print(
            f"| {r['skin_look']} | {r['method']} | {100 * r['recall']:.1f} % | "
            f"{100 * r['precision']:.1f} % | {error} | {r['seconds_per_frame']:.2f} |"
        )
    Path(args.out).write_text(
        json.dumps({"seed_base": args.seed_base, "rows": rows}, indent=1) + "\n"
    )


if __name__ == "__main__":
    main()
