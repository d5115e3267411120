"""Pool the detector benchmark's 16-frame sets: one table per set and all of them together.

Reads the JSON files ``benchmarks/detector.py`` wrote (the benchmark's own frames and every
``--seed-base`` run), so nothing is rendered or detected again. One 16-frame set moves recall
and precision by up to about 1 %; the pooled rows are the better estimate of both.

    .venv/bin/python benchmarks/detector_pooled.py --out benchmarks/results/detector_pooled.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

RESULTS = Path(__file__).parent / "results"


def counts(accuracy: dict) -> tuple[int, int, int, int]:
    """(missed, visible taxels, false, detections) of one method's accuracy entry."""
    visible, detections = accuracy["visible_taxels"], accuracy["detections"]
    missed = round(visible * (1 - accuracy["recall"]))
    false = round(detections * (1 - accuracy["precision"]))
    return missed, visible, false, detections


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--out", default=str(RESULTS / "detector_pooled.json"))
    args = parser.parse_args()
    fresh = RESULTS.glob("detector_fresh_seeds_*.json")
    # by first seed, as numbers: 1 050 000 after 950 000
    files = [RESULTS / "detector.json", *sorted(fresh, key=lambda f: int(f.stem.rsplit("_", 1)[1]))]
    files = [f for f in files if f.is_file()]
    if not files:
        raise SystemExit(f"no detector benchmark results in {RESULTS}: run benchmarks/detector.py")
    rows, total = [], [0, 0, 0, 0]
    print("| set (first seed) | frames | recall | precision | missed / false |")
    print("|---|---|---|---|---|")
    for path in files:
        result = json.loads(path.read_text())
        missed, visible, false, detections = counts(result["accuracy"]["dense"])
        total = [t + c for t, c in zip(total, (missed, visible, false, detections), strict=True)]
        rows.append(
            {
                "file": path.name,
                "seed_base": result.get("seed_base"),
                "frames": result["frames"],
                "missed": missed,
                "visible_taxels": visible,
                "false": false,
                "detections": detections,
            }
        )
        print(
            f"| {result.get('seed_base')} | {result['frames']} | {1 - missed / visible:.4f} "
            f"| {1 - false / detections:.4f} | {missed} / {false} |"
        )
    missed, visible, false, detections = total
    pooled = {
        "sets": len(rows),
        "frames": sum(r["frames"] for r in rows),
        "recall": 1 - missed / visible,
        "precision": 1 - false / detections,
        "missed": missed,
        "visible_taxels": visible,
        "false": false,
        "detections": detections,
    }
    print(
        f"| all {pooled['sets']} sets | {pooled['frames']} | {pooled['recall']:.4f} "
        f"| {pooled['precision']:.4f} | {missed} / {false} |"
    )
    Path(args.out).write_text(json.dumps({"sets": rows, "pooled": pooled}, indent=2) + "\n")


if __name__ == "__main__":
    main()
