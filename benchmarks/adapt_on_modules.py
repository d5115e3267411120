"""Adapted detections kept only on the places of modules placed over the seeds, or not.

``skincal detect --method geometry --adapt`` fine-tunes the network on geometry's pads
(seeds) and keeps its detections that lie on the skin the seeds show; since this comparison
it also keeps only those on the places of the modules placed over the seeds
(``detect.module_fit.on_module_places``), with depth too (before, only in frames without
depth). Both, side by side in one run on the frames of ``detector_looks.py`` (held-out parts,
style ``mixed``, with depth), counted as that script counts.

    .venv/bin/python benchmarks/adapt_on_modules.py --seed-base 4900000 --frames-per-look 4
        [--looks twin,dark,copper] [--out benchmarks/results/adapt_on_modules.json]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

RESULTS = Path(__file__).parent / "results"


def main() -> None:
    # the same frames and table as detector_looks.py and geometry_looks.py (this folder is
    # on the path when run)
    from detector_looks import held_out_frame
    from geometry_looks import print_rows

    from skincal.detect.adapt import AdaptFrame, adapt_network, adapted_detector, detect_adapted
    from skincal.detect.detector import TaxelDetector
    from skincal.detect.pattern_detector import pattern_detections
    from skincal.evaluate.detection import evaluate_frame
    from skincal.pipeline.detect_jobs import pad_pattern_of
    from skincal.synth.skin_looks import SKIN_LOOKS

    parser = argparse.ArgumentParser()
    parser.add_argument("--seed-base", type=int, default=4_900_000)
    parser.add_argument("--frames-per-look", type=int, default=4)
    parser.add_argument("--looks", default="twin,dark,copper")
    parser.add_argument("--out", default=str(RESULTS / "adapt_on_modules.json"))
    args = parser.parse_args()
    pattern = pad_pattern_of(None)
    base = TaxelDetector.load(use_verifier=False)
    methods = ("geometry", "geometry + adapt, off modules too", "geometry + adapt, on modules")
    rows = []
    for look in args.looks.split(","):
        totals = {m: [0, 0, 0, 0, [], []] for m in methods}
        for j in range(args.frames_per_look):
            name, seed, frame, seen, fx = held_out_frame(
                look, SKIN_LOOKS.index(look), j, args.seed_base
            )
            start = time.perf_counter()
            found = {"geometry": pattern_detections(frame.color, frame.depth, fx, pattern)}
            found["geometry"] = found["geometry"].of_kind("taxel").uv
            seconds = {"geometry": time.perf_counter() - start}
            seeds = AdaptFrame.from_seeds(frame.color, found["geometry"], pattern.radius_pitches)
            start = time.perf_counter()
            detector = None
            if seeds is not None:
                detector = adapted_detector(adapt_network(base.network, [seeds], seed=seed)[0])
            tuned = time.perf_counter() - start
            for method, modules in zip(methods[1:], (None, pattern.module_pads), strict=True):
                start = time.perf_counter()
                uv = np.zeros((0, 2))
                if detector is not None:
                    uv = detect_adapted(detector, seeds, modules).uv
                found[method] = uv
                seconds[method] = seconds["geometry"] + tuned + time.perf_counter() - start
            for method, uv in found.items():
                good_found, good, any_found, detections, errors = evaluate_frame(uv, seen)
                t = totals[method]
                for k, value in enumerate((good_found, good, any_found, detections)):
                    t[k] += value
                t[4] += errors
                t[5].append(seconds[method])
            print(f"{look:7s} {name:16s} " + "  ".join(f"{m}: {len(u)}" for m, u in found.items()))
        for method, (gf, g, af, n, errors, secs) in totals.items():
            rows.append(
                {
                    "skin_look": look,
                    "method": method,
                    "recall": gf / max(g, 1),
                    "precision": af / max(n, 1),
                    "median_error_px": float(np.median(errors)) if errors else None,
                    "seconds_per_frame": float(np.mean(secs)),
                }
            )
    print()
    print_rows(rows)
    Path(args.out).write_text(json.dumps({"seed_base": args.seed_base, "rows": rows}, indent=1))


if __name__ == "__main__":
    main()
