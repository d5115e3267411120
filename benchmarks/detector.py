"""Detector benchmark on twin frames from parts, styles and seeds never used in training.

    .venv/bin/python benchmarks/detector.py [--frames-per-part 4] [--seed-base 50000]
        [--out benchmarks/results/detector.json]

Accuracy (recall of visible taxels at incidence <= 60 degrees, precision against all visible
taxels, median centre error, matching within 3 px) of the shipped detector (dense pass,
verifier and the pads clipped by glare), of the same without the clipped pads, of its dense
pass alone and of the LoG baseline; speed per 1280x720 frame of both,
of the thesis-style sliding window (each candidate pixel's window through the same network, one
window at a time) and of the batched sliding window, all in this one run on this machine.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np
import torch

from skincal.detect.baseline import log_blobs
from skincal.detect.dense import sliding_window
from skincal.detect.detector import TaxelDetector
from skincal.evaluate.detection import evaluate_frame, match
from skincal.recipe.cutouts import HELD_OUT_PARTS
from skincal.synth.parts import load_part
from skincal.synth.twin import RenderSettings, Variant, render_capture

TEST_STYLES = ("mixed", "glare")
ONE_BY_ONE_SAMPLE = 3000  # windows timed one at a time; the full count is extrapolated
SLIDING_EVERY = 4  # the sliding windows are timed on every 4th frame: each part's first
# a pad counts as clipped to white with at least this share of its pixels saturated
CLIPPED_PAD_SHARE = 0.9


def clipped_share_by_id(taxel_mask: np.ndarray, saturated: np.ndarray) -> dict:
    """Taxel id -> share of its rendered pad's pixels that are saturated, for every pad in
    ``taxel_mask`` (H, W) int, -1 where no pad; one pass over the image."""
    pads = taxel_mask >= 0
    ids, index = np.unique(taxel_mask[pads], return_inverse=True)
    share = np.bincount(index, weights=saturated[pads]) / np.bincount(index)
    return dict(zip(ids.tolist(), share.tolist(), strict=True))


def saturated_near(view, u: float, v: float, px: int = 3) -> bool:
    """A saturated pixel of the rendered ``view`` within ``px`` of pixel (u, v): glare."""
    x, y = int(round(u)), int(round(v))
    return bool(view.saturated[max(0, y - px) : y + px + 1, max(0, x - px) : x + px + 1].any())


def false_detection_cause(
    u: float, v: float, view, visible_ids: set, nearest: dict | None, gap: float
) -> str:
    """Why a false detection at pixel (u, v) is there, first rule that holds: ``glare``
    (saturated within 3 px, as for missed taxels), ``hidden pad`` (a sliver of a pad whose
    centre the camera cannot see shows within 4 px: where a module dips under the link's
    shell, or at the frame's edge), ``grazing`` (the nearest visible taxel, ``nearest`` at
    ``gap`` px, lies within 6 px and is seen at more than 60 degrees), ``off centre`` (within
    5 px of a visible taxel) or ``other`` (clutter, bare skin)."""
    if saturated_near(view, u, v):
        return "glare"
    x, y = int(round(u)), int(round(v))
    near = view.taxel_mask[max(0, y - 4) : y + 5, max(0, x - 4) : x + 5]
    if set(np.unique(near[near >= 0]).tolist()) - visible_ids:
        return "hidden pad"
    if nearest is not None and gap < 6 and nearest["incidence_deg"] > 60:
        return "grazing"
    if nearest is not None and gap < 5:
        return "off centre"
    return "other"


FIGURE_TILES = 24
CLOSE_UP_PX = 20  # half-width of a close-up, pixels; drawn 4x


def close_up(color: np.ndarray, u: float, v: float, detections_uv: np.ndarray):
    """(160, 160, 3) RGB: 40 px around (u, v), 4x, the true centre in red, detections in
    green; None near the border."""
    import cv2

    x, y, h = int(u), int(v), CLOSE_UP_PX
    if x < h or y < h or x + h > color.shape[1] or y + h > color.shape[0]:
        return None
    tile = cv2.resize(
        color[y - h : y + h, x - h : x + h], None, fx=4, fy=4, interpolation=cv2.INTER_NEAREST
    ).copy()
    cv2.circle(tile, (int((u - x + h) * 4), int((v - y + h) * 4)), 6, (255, 0, 0), 1)
    for du, dv in detections_uv - [x - h, y - h]:
        if 0 <= du < 2 * h and 0 <= dv < 2 * h:
            cv2.circle(tile, (int(du * 4), int(dv * 4)), 10, (0, 255, 0), 1)
    return tile


SEED_BASE = 50_000  # the benchmark's frames; another base draws fresh ones, for confirmation


def frames(per_part: int, seed_base: int = SEED_BASE):
    for k, name in enumerate(HELD_OUT_PARTS):
        part = load_part(name)
        for j in range(per_part):
            style = TEST_STYLES[j % len(TEST_STYLES)]
            capture, truth, views = render_capture(
                part,
                RenderSettings(
                    1,
                    (1280, 720),
                    seed_base + 97 * k + j,
                    style,
                    Variant(remount_mm=0.5, remount_deg=1.0),
                ),
            )
            thermal = truth["frames"][0]["visible_thermal"]
            yield (
                name,
                style,
                capture.frames[0],
                truth["frames"][0],
                capture.intrinsics,
                views[0],
                thermal,
            )


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--frames-per-part", type=int, default=4)
    parser.add_argument("--out", default="benchmarks/results/detector.json")
    parser.add_argument(
        "--seed-base",
        type=int,
        default=SEED_BASE,
        help="first scene seed; another value renders fresh frames never looked at",
    )
    parser.add_argument(
        "--clipped-misses-figure",
        default=None,
        help="PNG of close-ups of missed taxels whose pads are clipped (docs/detector.md)",
    )
    args = parser.parse_args()
    torch.set_num_threads(os.cpu_count() or 1)
    detector = TaxelDetector.load()
    alone = TaxelDetector.load(use_verifier=False, clipped_pads=False)
    unfilled = TaxelDetector.load(clipped_pads=False, lattice_rules=False, peak_centring=False)
    warm = np.zeros((720, 1280, 3), np.uint8)
    warm[300:420, 500:700] = (40, 120, 60)
    detector.detect(warm)  # the first call pays torch's one-off start-up
    alone.detect(warm)
    unfilled.detect(warm)
    totals = {m: np.zeros(4) for m in ("dense", "unfilled", "alone", "log")}
    errors = {m: [] for m in totals}
    by_style = {}
    timing = {
        "dense": [],
        "dense_alone": [],
        "sliding_one_by_one": [],
        "sliding_batched": [],
        "windows": [],
    }
    glare_misses = []
    # matched good, good, matched any, thermal detections, good taken for taxels
    thermal_counts = np.zeros(5)
    miss_causes = {"glare": 0, "grazing": 0, "other": 0}
    # per style: [visible taxels whose pads are clipped, of them found]
    clipped = {}
    close_ups = []
    false_at = {"under 5 px": 0, "5-12 px": 0, "farther": 0}
    false_causes = {
        s: dict.fromkeys(("glare", "hidden pad", "grazing", "off centre", "other"), 0)
        for s in TEST_STYLES
    }
    for index, (_part, style, frame, seen, intrinsics, view, thermal) in enumerate(
        frames(args.frames_per_part, args.seed_base)
    ):
        start = time.perf_counter()
        everything = detector.detect(frame.color, frame.depth, intrinsics.fx)
        found = everything.of_kind("taxel")
        timing["dense"].append(time.perf_counter() - start)
        start = time.perf_counter()
        found_alone = alone.detect(frame.color, frame.depth, intrinsics.fx).of_kind("taxel")
        timing["dense_alone"].append(time.perf_counter() - start)
        baseline = log_blobs(frame.color, frame.depth)
        found_unfilled = unfilled.detect(frame.color, frame.depth, intrinsics.fx).of_kind("taxel")
        for method, result in (
            ("dense", found),
            ("unfilled", found_unfilled),
            ("alone", found_alone),
            ("log", baseline),
        ):
            tp_r, n_good, tp_p, n_found, err = evaluate_frame(result.uv, seen)
            totals[method] += [tp_r, n_good, tp_p, n_found]
            errors[method] += err
            if method == "dense":
                s = by_style.setdefault(style, np.zeros(4))
                s += [tp_r, n_good, tp_p, n_found]
        # thermal pads, counted as taxels are: found as thermal pads (recall up to 60 degrees,
        # precision against every one seen), or taken for taxels
        thermal_found = everything.of_kind("thermal")
        thermal_all = np.array([[t["u"], t["v"]] for t in thermal]).reshape(-1, 2)
        thermal_good = thermal_all[[t["incidence_deg"] <= 60 for t in thermal]]
        thermal_counts += [
            len(match(thermal_found.uv, thermal_good)),
            len(thermal_good),
            len(match(thermal_found.uv, thermal_all)),
            len(thermal_found),
            len(match(found.uv, thermal_good)),
        ]
        # why taxels were missed: under glare, seen at a grazing angle, or neither
        good = [v for v in seen["visible"] if v["incidence_deg"] <= 60]
        pairs = match(found.uv, np.array([[v["u"], v["v"]] for v in good]).reshape(-1, 2))
        missed = set(range(len(good))) - set(pairs[:, 1].astype(int).tolist())
        clipped_share = clipped_share_by_id(view.taxel_mask, view.saturated)
        for i, v in enumerate(good):
            if clipped_share.get(v["id"], 0.0) >= CLIPPED_PAD_SHARE:
                clipped.setdefault(style, np.zeros(2))
                clipped[style] += [1, i not in missed]
                if i in missed:
                    close_ups.append(close_up(frame.color, v["u"], v["v"], found.uv))
        for i in missed:
            glare = saturated_near(view, good[i]["u"], good[i]["v"])
            glare_misses.append(glare)
            miss_causes[
                "glare" if glare else "grazing" if good[i]["incidence_deg"] > 45 else "other"
            ] += 1
        # where false detections are: how far from the nearest visible taxel
        visible_uv = np.array([[v["u"], v["v"]] for v in seen["visible"]]).reshape(-1, 2)
        right = set(match(found.uv, visible_uv)[:, 0].astype(int).tolist())
        visible_ids = {t["id"] for t in seen["visible"]}
        for i in set(range(len(found))) - right:
            nearest, gap = None, 99.0
            if len(visible_uv):
                distances = np.linalg.norm(visible_uv - found.uv[i], axis=1)
                nearest, gap = seen["visible"][int(np.argmin(distances))], float(distances.min())
            false_at["under 5 px" if gap < 5 else "5-12 px" if gap < 12 else "farther"] += 1
            cause = false_detection_cause(*found.uv[i], view, visible_ids, nearest, gap)
            false_causes[style][cause] += 1
        if index % SLIDING_EVERY == 0:  # the sliding windows are slow: time them on a few frames
            mask = detector.gate_mask(frame.color, frame.depth)
            ys, xs = np.nonzero(mask[8:-7, 8:-7])
            positions = np.c_[xs, ys]
            timing["windows"].append(len(positions))
            sample = positions[
                np.random.default_rng(0).permutation(len(positions))[:ONE_BY_ONE_SAMPLE]
            ]
            start = time.perf_counter()
            sliding_window(detector.network, frame.color, sample, batch=1)
            per_window = (time.perf_counter() - start) / len(sample)
            timing["sliding_one_by_one"].append(per_window * len(positions))
            start = time.perf_counter()
            sliding_window(detector.network, frame.color, positions, batch=4096)
            timing["sliding_batched"].append(time.perf_counter() - start)
    results = {}
    for method in totals:
        tp_r, n_good, tp_p, n_found = totals[method]
        results[method] = {
            "recall": tp_r / max(1, n_good),
            "precision": tp_p / max(1, n_found),
            "median_error_px": float(np.median(errors[method])) if errors[method] else None,
            "visible_taxels": int(n_good),
            "detections": int(n_found),
        }
    styles = {
        s: {"recall": v[0] / max(1, v[1]), "precision": v[2] / max(1, v[3])}
        for s, v in by_style.items()
    }
    # a diagnosis, not the target: recall of the taxels whose pads show in the image at all
    for s, v in by_style.items():
        n_clipped, found_clipped = clipped.get(s, np.zeros(2))
        styles[s]["clipped_pads"] = int(n_clipped)
        styles[s]["recall_of_unclipped_pads"] = (v[0] - found_clipped) / max(1, v[1] - n_clipped)
    n_clipped, found_clipped = sum(clipped.values(), np.zeros(2))
    tp_r, n_good = totals["dense"][:2]
    results["dense"]["clipped_pads"] = int(n_clipped)
    results["dense"]["recall_of_unclipped_pads"] = (tp_r - found_clipped) / max(
        1, n_good - n_clipped
    )
    speed = {k: float(np.mean(v)) for k, v in timing.items() if v}
    # the speed-ups compare times on the frames the sliding windows were timed on: the gated
    # area, and so every method's time, varies from frame to frame by 2x and more
    speed["dense_timed"] = float(np.mean(timing["dense"][::SLIDING_EVERY]))
    speed["dense_alone_timed"] = float(np.mean(timing["dense_alone"][::SLIDING_EVERY]))
    speed["speedup_vs_one_by_one"] = speed["sliding_one_by_one"] / speed["dense_timed"]
    speed["speedup_vs_batched"] = speed["sliding_batched"] / speed["dense_timed"]
    speed["dense_alone_speedup_vs_one_by_one"] = (
        speed["sliding_one_by_one"] / speed["dense_alone_timed"]
    )
    summary = {
        "parts": HELD_OUT_PARTS,
        "styles": TEST_STYLES,
        "frames": len(timing["dense"]),
        "seed_base": args.seed_base,
        "cpu_count": os.cpu_count(),
        "accuracy": results,
        "by_style": styles,
        "speed_s": speed,
        "missed_under_glare": float(np.mean(glare_misses)) if glare_misses else 0.0,
        "missed_by_cause": miss_causes,
        "thermal_pads": {
            "visible": int(thermal_counts[1]),
            "recall": thermal_counts[0] / max(1, thermal_counts[1]),
            "precision": thermal_counts[2] / max(1, thermal_counts[3]),
            "taken_for_taxels": thermal_counts[4] / max(1, thermal_counts[1]),
        },
        "false_detections_by_distance_to_a_taxel": false_at,
        "false_detections_by_cause": false_causes,
        "network": detector.name,
        "verifier": detector.verifier is not None,
        "thresholds": {
            "candidates": detector.candidate_threshold,
            "taxel": detector.threshold,
            "dense_alone": alone.threshold,
        },
    }
    print(
        f"detector benchmark: {summary['frames']} held-out 1280x720 frames "
        f"({', '.join(HELD_OUT_PARTS)}; "
        f"styles {', '.join(TEST_STYLES)}), {os.cpu_count()} CPU cores\n"
    )
    print("| method | recall | precision | median centre error (px) |")
    print("|---|---|---|---|")
    for method, r in results.items():
        label = {
            "dense": f"{detector.name} dense + verifier + clipped pads + lattice (shipped)",
            "unfilled": f"{detector.name} dense + verifier, without steps 8 to 10",
            "alone": f"{detector.name} dense pass alone",
            "log": "LoG blobs (baseline)",
        }[method]
        error = "-" if r["median_error_px"] is None else f"{r['median_error_px']:.2f}"
        print(f"| {label} | {r['recall']:.4f} | {r['precision']:.4f} | {error} |")
    print(
        "\n| style | recall | precision | pads clipped to white | recall of the other pads |"
        "\n|---|---|---|---|---|"
    )
    for style, r in styles.items():
        print(
            f"| {style} | {r['recall']:.4f} | {r['precision']:.4f} | {r['clipped_pads']} "
            f"| {r['recall_of_unclipped_pads']:.4f} |"
        )
    r = results["dense"]
    print(
        f"| all | {r['recall']:.4f} | {r['precision']:.4f} | {r['clipped_pads']} "
        f"| {r['recall_of_unclipped_pads']:.4f} |"
    )
    print(
        f"(clipped: at least {CLIPPED_PAD_SHARE:.0%} of the pad's pixels saturated; recall "
        "counts them, as the target does)"
    )
    print("\n| per 1280x720 frame | seconds |\n|---|---|")
    print(
        "| shipped detector (gates + dense pass + peaks + verifier + clipped pads + lattice) | "
        f"{speed['dense']:.3f} |"
    )
    print(f"| dense pass alone (gates + network + peaks) | {speed['dense_alone']:.3f} |")
    print(
        f"| sliding window, one window at a time (thesis; {ONE_BY_ONE_SAMPLE} timed, "
        f"{int(speed['windows'])} windows extrapolated) | {speed['sliding_one_by_one']:.1f} |"
    )
    print(f"| sliding window, batched 4096 | {speed['sliding_batched']:.2f} |")
    print(
        f"\n(sliding windows timed on {len(timing['windows'])} of the frames, where the "
        f"shipped detector took {speed['dense_timed']:.3f} s and the dense pass alone "
        f"{speed['dense_alone_timed']:.3f} s; the speed-ups compare those)"
    )
    print(
        f"\nthe shipped detector is {speed['speedup_vs_one_by_one']:.0f}x faster than one-by-one "
        f"(the dense pass alone {speed['dense_alone_speedup_vs_one_by_one']:.0f}x), "
        f"{speed['speedup_vs_batched']:.1f}x faster than batched; "
        f"{100 * summary['missed_under_glare']:.0f}% of missed taxels sat under saturated glare"
    )
    print(
        "missed taxels: "
        + ", ".join(f"{k} {v}" for k, v in miss_causes.items())
        + " (glare: saturated within 3 px; grazing: incidence 45-60 degrees)"
    )
    pads = summary["thermal_pads"]
    print(
        f"thermal pads ({pads['visible']} seen): recall {pads['recall']:.3f}, precision "
        f"{pads['precision']:.3f}, taken for taxels {pads['taken_for_taxels']:.3f}"
    )
    print("false detections, distance to the nearest visible taxel: ", end="")
    print(", ".join(f"{k} {v}" for k, v in false_at.items()))
    for style, causes in false_causes.items():
        print(
            f"false detections under {style}: " + ", ".join(f"{k} {v}" for k, v in causes.items())
        )
    if args.clipped_misses_figure and close_ups:
        import cv2

        tiles = [t for t in close_ups if t is not None][:FIGURE_TILES]
        columns = 6
        rows = [np.hstack(tiles[i : i + columns]) for i in range(0, len(tiles), columns)]
        rows[-1] = np.pad(rows[-1], ((0, 0), (0, rows[0].shape[1] - rows[-1].shape[1]), (0, 0)))
        cv2.imwrite(args.clipped_misses_figure, np.vstack(rows)[:, :, ::-1])
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(summary, indent=1))


if __name__ == "__main__":
    main()
