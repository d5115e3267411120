"""Detectors on skin looks the shipped network never trained on, side by side, in one run.

Twin frames of the held-out parts (``recipe.cutouts.HELD_OUT_PARTS``) rendered in each
skin look of ``synth.skin_looks`` (the twin's own, on which the network was trained, and
``plain``, ``gold``, ``copper``, ``dark``, which it never saw), lighting style ``mixed``.
Methods: the shipped network (dense pass, verifier and the glare steps); the geometry stage
(``detect.pattern``, pad size from depth), with its modules completed and without
(``pads only``: no module layout given); the shipped network adapted to each frame on the
geometry stage's pads (``detect.adapt``); any other network given (``--weights NAME=PATH``,
e.g. ``any-look=any-look`` for the shipped any-look weights). Recall of visible taxels at
incidence <= 60 degrees, precision against all visible taxels, within 3 px, as
``benchmarks/detector.py`` counts.

    .venv/bin/python benchmarks/detector_looks.py [--frames-per-look 4] [--seed-base 900000]
        [--weights NAME=PATH] [--out benchmarks/results/detector_looks.json]
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from skincal.detect.adapt import AdaptFrame, adapt_network, adapted_detector, detect_adapted
from skincal.detect.detector import TaxelDetector
from skincal.detect.pattern_detector import pattern_detections
from skincal.evaluate.detection import evaluate_frame
from skincal.pipeline.detect_jobs import pad_pattern_of
from skincal.recipe.cutouts import HELD_OUT_PARTS
from skincal.synth.parts import load_part
from skincal.synth.skin_looks import SKIN_LOOKS
from skincal.synth.twin import RenderSettings, Variant, render_capture

RESULTS = Path(__file__).parent / "results"


def held_out_frame(look: str, look_index: int, j: int, seed_base: int):
    """The ``j``-th test frame of skin look ``look`` (the ``look_index``-th): a held-out part
    in style ``mixed``, 1280x720, remounted; (part name, seed, frame, truth frame, fx)."""
    name = HELD_OUT_PARTS[j % len(HELD_OUT_PARTS)]
    seed = seed_base + 101 * look_index + j
    capture, truth, _ = render_capture(
        load_part(name),
        RenderSettings(1, (1280, 720), seed, "mixed", Variant(0.5, 1.0), skin_look=look),
    )
    return name, seed, capture.frames[0], truth["frames"][0], capture.intrinsics.fx


def other_networks(items: list[str]) -> dict:
    """``--weights NAME=PATH`` items (PATH a file or a shipped name) -> {NAME: detector}."""
    out = {}
    for item in items:
        label, _, path = item.partition("=")
        out[label] = TaxelDetector.load(path)
    return out


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--frames-per-look", type=int, default=4)
    parser.add_argument("--seed-base", type=int, default=900_000)
    parser.add_argument("--out", default=str(RESULTS / "detector_looks.json"))
    parser.add_argument(
        "--weights",
        action="append",
        default=[],
        metavar="NAME=PATH",
        help="another network to run on the same frames (a file or a shipped name; repeat)",
    )
    args = parser.parse_args()
    network = TaxelDetector.load()
    others = {f"network ({label})": d for label, d in other_networks(args.weights).items()}
    base = TaxelDetector.load(use_verifier=False)
    pattern = pad_pattern_of(None)
    # the geometry stage before modules were completed (``detect.module_fit``): side by side
    pads_only = replace(pattern, module_pads=None)
    totals: dict = {}
    rows = []
    for li, look in enumerate(SKIN_LOOKS):
        for j in range(args.frames_per_look):
            name, seed, frame, seen, fx = held_out_frame(look, li, j, args.seed_base)
            found = {}
            start = time.perf_counter()
            found["network"] = network.detect(frame.color, frame.depth, fx).of_kind("taxel").uv
            seconds = {"network": time.perf_counter() - start}
            for label, other in others.items():
                start = time.perf_counter()
                found[label] = other.detect(frame.color, frame.depth, fx).of_kind("taxel").uv
                seconds[label] = time.perf_counter() - start
            start = time.perf_counter()
            pads = pattern_detections(frame.color, frame.depth, fx, pads_only)
            seconds["geometry, pads only"] = time.perf_counter() - start
            found["geometry, pads only"] = pads.of_kind("taxel").uv
            start = time.perf_counter()
            pads = pattern_detections(frame.color, frame.depth, fx, pattern)
            seconds["geometry"] = time.perf_counter() - start
            found["geometry"] = pads.of_kind("taxel").uv
            start = time.perf_counter()
            seeds = AdaptFrame.from_seeds(frame.color, found["geometry"], pattern.radius_pitches)
            if seeds is not None:
                adapted, _ = adapt_network(base.network, [seeds], seed=seed)
                detector = adapted_detector(adapted)
                found["geometry + adapt"] = detect_adapted(detector, seeds, pattern.module_pads).uv
            else:
                found["geometry + adapt"] = np.zeros((0, 2))
            seconds["geometry + adapt"] = time.perf_counter() - start + seconds["geometry"]
            for method, uv in found.items():
                good_found, good, any_found, detections, errors = evaluate_frame(uv, seen)
                t = totals.setdefault((look, method), [0, 0, 0, 0, [], []])
                t[0] += good_found
                t[1] += good
                t[2] += any_found
                t[3] += detections
                t[4] += errors
                t[5].append(seconds[method])
            print(
                f"{look:7s} {name:16s} " + "  ".join(f"{m}: {len(uv)}" for m, uv in found.items()),
                flush=True,
            )
    print("\n| skin look | method | recall | precision | median error px | s per frame |")
    print("|---|---|---|---|---|---|")
    for (look, method), (gf, g, af, n, errors, secs) in totals.items():
        recall = gf / max(g, 1)
        precision = af / max(n, 1)
        error = float(np.median(errors)) if errors else float("nan")
        rows.append(
            {
                "skin_look": look,
                "method": method,
                "recall": recall,
                "precision": precision,
                "visible_taxels": g,
                "detections": n,
                "median_error_px": error,
                "seconds_per_frame": float(np.mean(secs)),
            }
        )
        print(
            f"| {look} | {method} | {100 * recall:.1f} % | {100 * precision:.1f} % | "
            f"{error:.2f} | {np.mean(secs):.2f} |"
        )
    Path(args.out).write_text(
        json.dumps({"seed_base": args.seed_base, "rows": rows}, indent=1) + "\n"
    )


if __name__ == "__main__":
    main()
