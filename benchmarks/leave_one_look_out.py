"""Leave one look out: a network trained on every skin look but one, tested on the one left out.

For each skin look L of ``synth.skin_looks``, CNN4 is trained from the twin on the training
parts in every other look, each drawn widely (any hue, pad radius +-25 %, rims, traces,
stains, white balance, defocus, motion blur, JPEG; ``skin_looks`` ``wide=True``), with no
colour gate (``--gate any``: only depth confines the dense pass), as
``skincal train --twin --skin-looks ... --gate any`` does. It is then tested on frames of the
held-out parts in look L, drawn as real skin of that look is (not widely), lighting style
``mixed``, side by side in one run with the shipped network, the geometry stage, and the
left-out network adapted to each frame on its own detections (``--method network --adapt``
with these weights). Recall of visible taxels at incidence <= 60 degrees, precision against
all visible taxels, within 3 px, as ``benchmarks/detector.py`` counts.

    .venv/bin/python benchmarks/leave_one_look_out.py [--looks twin,plain,gold,copper,dark]
        [--frames-per-look 4] [--seed-base 1300000] [--twin-scenes 3] [--epochs 6]
        [--weights-dir work/lolo] [--threads N] [--out benchmarks/results/leave_one_look_out.json]

Trained weights are kept in ``--weights-dir`` and reused when there (``--retrain`` to train
again).
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

# the same test frames as benchmarks/detector_looks.py (this folder is on the path when run)
from detector_looks import held_out_frame

from skincal.detect.adapt import AdaptFrame, adapt_network, adapted_detector, detect_adapted
from skincal.detect.detector import TaxelDetector
from skincal.detect.pattern_detector import pattern_detections
from skincal.detect.training import TrainConfig
from skincal.evaluate.detection import evaluate_frame
from skincal.pipeline.detect_jobs import pad_pattern_of
from skincal.recipe.cutouts import make_twin_cutouts
from skincal.recipe.weights import Recipe, train_weights
from skincal.synth.skin_looks import SKIN_LOOKS

RESULTS = Path(__file__).parent / "results"


def train_without(look: str, args, path: Path) -> dict:
    """Train the network that never saw ``look``; returns the training summary and time."""
    looks = tuple(name for name in SKIN_LOOKS if name != look)
    start = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="skincal-lolo-") as scratch:
        cutouts = Path(scratch) / "cutouts"
        make_twin_cutouts(cutouts, args.train_seed, scenes=args.twin_scenes, skin_looks=looks)
        config = TrainConfig(
            network="cnn4",
            epochs=args.epochs,
            optimizer="adam",
            schedule="cosine",
            seed=args.train_seed,
            colour_maps=args.colour_maps,
        )
        recipe = Recipe(
            bootstrap_rounds=1,
            bootstrap_scenes=args.bootstrap_scenes,
            bootstrap_epochs=2,
            gate_name="any",
            skin_looks=looks,
        )
        summary = train_weights([cutouts], path, config, recipe)
    summary["train_seconds"] = time.perf_counter() - start
    summary["trained_on"] = list(looks)
    return summary


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--looks", default=",".join(SKIN_LOOKS))
    parser.add_argument("--frames-per-look", type=int, default=4)
    parser.add_argument("--seed-base", type=int, default=1_300_000)
    parser.add_argument("--train-seed", type=int, default=0)
    parser.add_argument("--twin-scenes", type=int, default=3)
    parser.add_argument("--bootstrap-scenes", type=int, default=6)
    parser.add_argument("--epochs", type=int, default=6)
    parser.add_argument("--weights-dir", default="work/lolo")
    parser.add_argument("--retrain", action="store_true")
    parser.add_argument(
        "--colour-maps",
        type=float,
        default=0.0,
        help="share of training windows recoloured at random (TrainConfig.colour_maps)",
    )
    parser.add_argument("--threads", type=int, default=0, help="torch threads (0: its default)")
    parser.add_argument("--out", default=str(RESULTS / "leave_one_look_out.json"))
    args = parser.parse_args()
    if args.threads:
        import torch

        torch.set_num_threads(args.threads)
    shipped = TaxelDetector.load()
    pattern = pad_pattern_of(None)
    weights_dir = Path(args.weights_dir)
    weights_dir.mkdir(parents=True, exist_ok=True)
    rows, training = [], {}
    for li, look in enumerate(args.looks.split(",")):
        path = weights_dir / f"without_{look}.pt"
        if args.retrain or not path.is_file():
            training[look] = train_without(look, args, path)
            print(f"trained without {look}: {training[look]['train_seconds']:.0f} s", flush=True)
        left_out = TaxelDetector.load(path)
        left_out_base = TaxelDetector.load(path, use_verifier=False)
        totals: dict = {}
        for j in range(args.frames_per_look):
            name, seed, frame, seen, fx = held_out_frame(look, li, j, args.seed_base)
            found, seconds = {}, {}
            for method, detector in (("shipped network", shipped), ("left-out network", left_out)):
                start = time.perf_counter()
                found[method] = detector.detect(frame.color, frame.depth, fx).of_kind("taxel").uv
                seconds[method] = time.perf_counter() - start
            start = time.perf_counter()
            found["geometry"] = (
                pattern_detections(frame.color, frame.depth, fx, pattern).of_kind("taxel").uv
            )
            seconds["geometry"] = time.perf_counter() - start
            start = time.perf_counter()
            seeds = AdaptFrame.from_seeds(
                frame.color, found["left-out network"], pattern.radius_pitches
            )
            if seeds is not None:
                adapted, _ = adapt_network(left_out_base.network, [seeds], seed=seed)
                found["left-out network + adapt"] = detect_adapted(
                    adapted_detector(adapted), seeds, pattern.module_pads
                ).uv
            else:
                found["left-out network + adapt"] = np.zeros((0, 2))
            seconds["left-out network + adapt"] = (
                time.perf_counter() - start + seconds["left-out network"]
            )
            for method, uv in found.items():
                good_found, good, any_found, detections, errors = evaluate_frame(uv, seen)
                t = totals.setdefault(method, [0, 0, 0, 0, [], []])
                for k, value in enumerate((good_found, good, any_found, detections)):
                    t[k] += value
                t[4] += errors
                t[5].append(seconds[method])
            print(
                f"{look:7s} {name:16s} " + "  ".join(f"{m}: {len(uv)}" for m, uv in found.items()),
                flush=True,
            )
        for method, (gf, g, af, n, errors, secs) in totals.items():
            rows.append(
                {
                    "held_out_look": look,
                    "method": method,
                    "recall": gf / max(g, 1),
                    "precision": af / max(n, 1),
                    "visible_taxels": g,
                    "detections": n,
                    "median_error_px": float(np.median(errors)) if errors else float("nan"),
                    "seconds_per_frame": float(np.mean(secs)),
                }
            )
    print("\n| look left out | method | recall | precision | median error px | s per frame |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        print(
            f"| {r['held_out_look']} | {r['method']} | {100 * r['recall']:.1f} % | "
            f"{100 * r['precision']:.1f} % | {r['median_error_px']:.2f} | "
            f"{r['seconds_per_frame']:.2f} |"
        )
    Path(args.out).write_text(
        json.dumps(
            {
                "seed_base": args.seed_base,
                "train_seed": args.train_seed,
                "twin_scenes": args.twin_scenes,
                "epochs": args.epochs,
                "colour_maps": args.colour_maps,
                "training": training,
                "rows": rows,
            },
            indent=1,
            default=str,
        )
        + "\n"
    )


if __name__ == "__main__":
    main()
