"""Detectors on real photos of iCub skin with hand-checked pad labels, side by side.

The photos are ../shared/data/photos (public iCub documentation photos, BSD-3); the labels
are tests/data/photos/NAME.csv (u,v of every pad centre, checked by eye). Each detector is run
as the command runs it: the shipped network (``skincal detect``, as it is and with the pad size
given, ``--pad-px``, which resamples the photo to the network's pitch), any other network
given (``--weights NAME=PATH``, with ``--pad-px``), and the geometry stage
(``skincal detect --method geometry``) with the pad size given (``--pad-px``, from the
photos' README) and searched (no hint); with the pad size given, also without its modules
completed (``pads only``, ``detect.module_fit``). A detection matches a labelled pad within
a third of the labels' pitch (the median distance between neighbouring labels).

    .venv/bin/python benchmarks/real_photos.py --out benchmarks/results/real_photos.json

``--shrunk 14,11`` adds each photo shrunk (area averaging) to those pad diameters, by
geometry with the size given: the same skin as a farther camera sees it.
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
from scipy.spatial import cKDTree

REPO = Path(__file__).resolve().parents[1]
PHOTOS = REPO.parent / "shared" / "data" / "photos"
LABELS = REPO / "tests" / "data" / "photos"
# a pad's diameter in pixels, as the photos' README gives it (the user's --pad-px hint)
PAD_PX = {
    "palm_board": 45.0,
    "upperarm_lateral": 20.0,
    "forearm_calibration_4": 12.0,
    "forearm_calibration_3": 14.0,
    "upperarm_triceps": 11.0,
}
# photos kept out of all building and tuning of the detectors: a test only
HELD_OUT = ("forearm_calibration_4", "upperarm_triceps")


def ignored(uv: np.ndarray, name: str) -> np.ndarray:
    """(N,) bool: points inside the photo's boxes of unlabelled skin (``NAME.ignore.csv``,
    x0,y0,x1,y1: skin too foreshortened or dark to label), counted neither right nor wrong."""
    path = LABELS / f"{name}.ignore.csv"
    out = np.zeros(len(uv), bool)
    if path.is_file():
        for x0, y0, x1, y1 in np.loadtxt(path, delimiter=",", skiprows=1).reshape(-1, 4):
            out |= (uv[:, 0] >= x0) & (uv[:, 0] < x1) & (uv[:, 1] >= y0) & (uv[:, 1] < y1)
    return out


def scores(found: np.ndarray, labels: np.ndarray) -> dict:
    pitch = float(np.median(cKDTree(labels).query(labels, k=2)[0][:, 1]))
    if not len(found):
        return {"recall": 0.0, "precision": 0.0, "detections": 0, "pads": len(labels)}
    to_found, _ = cKDTree(found).query(labels)
    to_label, _ = cKDTree(labels).query(found)
    return {
        "recall": float((to_found < pitch / 3).mean()),
        "precision": float((to_label < pitch / 3).mean()),
        "detections": int(len(found)),
        "pads": int(len(labels)),
        "median_error_px": float(np.median(to_found[to_found < pitch / 3]))
        if (to_found < pitch / 3).any()
        else None,
    }


def adapted_on(color: np.ndarray, seeds) -> np.ndarray:
    """The network adapted to ``color`` on the ``seeds`` detections (``detect --adapt``)."""
    from skincal.pipeline.detect_jobs import adapted_detections, pad_pattern_of

    frames = [("photo", color, None, None)]
    return adapted_detections(frames, [seeds], None, pad_pattern_of())[0].of_kind("taxel").uv


def main() -> None:
    # the same test tools as benchmarks/detector_looks.py (this folder is on the path when run)
    from detector_looks import other_networks

    from skincal.detect.detector import TaxelDetector
    from skincal.detect.pattern_detector import pattern_detections
    from skincal.pipeline.detect_jobs import pad_pattern_of

    parser = argparse.ArgumentParser()
    parser.add_argument("--out", default=str(REPO / "benchmarks" / "results" / "real_photos.json"))
    parser.add_argument(
        "--weights",
        action="append",
        default=[],
        metavar="NAME=PATH",
        help="another network to run with --pad-px (repeat for more)",
    )
    parser.add_argument(
        "--shrunk",
        default="",
        metavar="PX,PX",
        help="also each photo shrunk to these pad diameters in pixels (smaller than its own), "
        "by geometry with the size given",
    )
    parser.add_argument(
        "--tuning",
        action="store_true",
        help="only the photos not held out (for building and tuning; held-out ones are a test)",
    )
    args = parser.parse_args()
    network = TaxelDetector.load()
    pattern = pad_pattern_of(None)
    # the geometry stage before modules were completed (``detect.module_fit``): side by side
    pads_only = replace(pattern, module_pads=None)
    others = other_networks(args.weights)
    rows = []
    for label_file in sorted(LABELS.glob("*.csv")):
        name = label_file.stem
        if name.endswith(".ignore") or (args.tuning and name in HELD_OUT):
            continue
        labels = np.loadtxt(label_file, delimiter=",", skiprows=1).reshape(-1, 2)
        color = cv2.imread(str(PHOTOS / f"{name}.png"))[:, :, ::-1].copy()
        methods = {
            "network (shipped weights)": lambda c: network.detect(c).of_kind("taxel").uv,
            f"network (shipped weights), --pad-px {PAD_PX[name]:g}": lambda c, pad=PAD_PX[name]: (
                network.detect(c, pitch_px=pad / 2 / pattern.radius_pitches).of_kind("taxel").uv
            ),
            **{
                f"network ({label}), --pad-px {PAD_PX[name]:g}": lambda c, d=d, pad=PAD_PX[name]: (
                    d.detect(c, pitch_px=pad / 2 / pattern.radius_pitches).of_kind("taxel").uv
                )
                for label, d in others.items()
            },
            f"geometry, pads only, --pad-px {PAD_PX[name]:g}": lambda c, pad=PAD_PX[name]: (
                pattern_detections(c, None, None, pads_only, pad).of_kind("taxel").uv
            ),
            f"geometry, --pad-px {PAD_PX[name]:g}": lambda c, pad=PAD_PX[name]: (
                pattern_detections(c, None, None, pattern, pad).of_kind("taxel").uv
            ),
            "geometry, size searched": lambda c: (
                pattern_detections(c, None, None, pattern).of_kind("taxel").uv
            ),
            f"geometry --pad-px {PAD_PX[name]:g}, --adapt": lambda c, pad=PAD_PX[name]: adapted_on(
                c, pattern_detections(c, None, None, pattern, pad)
            ),
        }
        for method, run in methods.items():
            start = time.perf_counter()
            found = run(color)
            seconds = time.perf_counter() - start
            found = found[~ignored(found, name)]
            rows.append(
                {
                    "photo": name,
                    "held_out": name in HELD_OUT,
                    "method": method,
                    "seconds": seconds,
                    **scores(found, labels[~ignored(labels, name)]),
                }
            )
        for pad in [float(p) for p in args.shrunk.split(",") if p]:
            if pad >= PAD_PX[name]:
                continue
            # the photo as a camera farther away, or of fewer pixels, would take it
            scale = pad / PAD_PX[name]
            small = cv2.resize(color, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
            start = time.perf_counter()
            found = pattern_detections(small, None, None, pattern, pad).of_kind("taxel").uv
            seconds = time.perf_counter() - start
            found = (found + 0.5) / scale - 0.5
            found = found[~ignored(found, name)]
            rows.append(
                {
                    "photo": name,
                    "held_out": name in HELD_OUT,
                    "method": f"geometry, shrunk to {pad:g} px pads, --pad-px {pad:g}",
                    "seconds": seconds,
                    **scores(found, labels[~ignored(labels, name)]),
                }
            )
    print(
        "| photo | held out | method | pads | detections | recall | precision | median error px "
        "| s |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        error = "-" if r.get("median_error_px") is None else f"{r['median_error_px']:.2f}"
        print(
            f"| {r['photo']} | {'yes' if r['held_out'] else 'no'} | {r['method']} | "
            f"{r['pads']} | {r['detections']} | "
            f"{100 * r['recall']:.1f} % | {100 * r['precision']:.1f} % | {error} | "
            f"{r['seconds']:.2f} |"
        )
    Path(args.out).write_text(json.dumps({"rows": rows}, indent=1) + "\n")


if __name__ == "__main__":
    main()
