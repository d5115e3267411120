"""The network fine-tuned on a calibration of the user's own capture, on their next captures.

For each skin look: a 3-view twin capture of the right lower leg (style ``mixed``) is
calibrated (``skincal calibrate --prior urdf``, as a user runs it: ``--method geometry``
for a look the network does not read, ``FIRST_CALIBRATION``), the shipped network is
fine-tuned on that calibration (``skincal train CAPTURE --from-calibration RESULT.txt``), and
both networks detect taxels on fresh captures of the same part and look from other seeds
(their looks drawn anew: another batch of the same kind of skin). Recall of visible taxels at
incidence <= 60 degrees, precision against all visible taxels, within 3 px, as
``benchmarks/detector.py`` counts. Times are the whole commands' wall time.

    .venv/bin/python benchmarks/from_calibration.py [--looks twin,plain,copper,gold,dark]
        [--seed-base 1400000] [--fresh 2] [--out benchmarks/results/from_calibration.json]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
ICUB = Path(os.environ.get("SKINCAL_ICUB_DATA", REPO.parent / "shared" / "data" / "icub"))
SKINCAL = str(Path(sys.executable).with_name("skincal"))
PART, LINK = "right_leg_lower", "r_lower_leg"
# how a user calibrates each look first: the network where it reads the look, else geometry
FIRST_CALIBRATION = {"twin": [], "plain": [], "copper": ["--method", "geometry"]}
GEOMETRY = ["--method", "geometry"]


def run(args: list[str]) -> tuple[int, str, float]:
    start = time.perf_counter()
    done = subprocess.run([SKINCAL, *map(str, args)], capture_output=True, text=True)
    return done.returncode, done.stdout + done.stderr, time.perf_counter() - start


def render(folder: Path, seed: int, look: str) -> None:
    code, text, _ = run(
        ["synth", "capture", "--part", PART, "--views", "3", "--seed", seed, "--style", "mixed"]
        + ["--skin-look", look, "--remount-mm", "0.5", "--remount-deg", "1", "--out", folder]
    )
    if code:
        raise SystemExit(text)


def scores(weights: Path | None, folders: list[Path]) -> dict:
    from skincal.capture.folder import read_capture
    from skincal.detect.detector import TaxelDetector
    from skincal.evaluate.detection import evaluate_frame

    detector = TaxelDetector.load(weights)
    totals = np.zeros(4)
    for folder in folders:
        capture = read_capture(folder)
        truth = json.loads((folder / "truth.json").read_text())
        for frame, seen in zip(capture.frames, truth["frames"], strict=True):
            found = detector.detect(frame.color, frame.depth, capture.intrinsics.fx)
            totals += evaluate_frame(found.of_kind("taxel").uv, seen)[:4]
    return {
        "recall": totals[0] / max(totals[1], 1),
        "precision": totals[2] / max(totals[3], 1),
        "visible_taxels": int(totals[1]),
    }


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--looks", default="twin,plain,copper,gold,dark")
    parser.add_argument("--seed-base", type=int, default=1_400_000)
    parser.add_argument("--fresh", type=int, default=2, help="fresh captures per look")
    parser.add_argument(
        "--out", default=str(REPO / "benchmarks" / "results" / "from_calibration.json")
    )
    args = parser.parse_args()
    ini = ICUB / "skinGui" / f"{PART}.ini"
    rows = []
    with tempfile.TemporaryDirectory(prefix="skincal-own-") as scratch:
        for li, look in enumerate(args.looks.split(",")):
            base = args.seed_base + 100 * li
            own = Path(scratch) / f"{look}-own"
            render(own, base, look)
            fresh = [Path(scratch) / f"{look}-fresh{k}" for k in range(args.fresh)]
            for k, folder in enumerate(fresh):
                render(folder, base + 1 + k, look)
            result = own.with_suffix(".txt")
            how = FIRST_CALIBRATION.get(look, GEOMETRY)
            code, text, calibrate_s = run(
                ["calibrate", own, "--ini", ini, "--link", LINK, "--prior", "urdf", *how]
                + ["--out", result]
            )
            row = {
                "skin_look": look,
                "seed": base,
                "calibrate_args": how,
                "calibrate_s": calibrate_s,
            }
            if code:
                row["error"] = text.strip().splitlines()[-1]
                rows.append(row)
                print(json.dumps(row), flush=True)
                continue
            weights = own.with_suffix(".pt")
            code, text, train_s = run(
                ["train", own, "--from-calibration", result, "--ini", ini, "--out", weights]
            )
            if code:
                raise SystemExit(text)
            row.update(
                {
                    "train_s": train_s,
                    "shipped": scores(None, fresh),
                    "own": scores(weights, fresh),
                    "own_on_its_capture": scores(weights, [own]),
                    "shipped_on_its_capture": scores(None, [own]),
                }
            )
            rows.append(row)
            print(json.dumps(row), flush=True)
    Path(args.out).write_text(
        json.dumps({"seed_base": args.seed_base, "rows": rows}, indent=1) + "\n"
    )
    print("\n| skin look | network | recall | precision | its own capture: recall / precision |")
    print("|---|---|---|---|---|")
    for r in rows:
        if "error" in r:
            print(f"| {r['skin_look']} | calibration stops: {r['error']} | | | |")
            continue
        for name, key in (("shipped", "shipped"), ("fine-tuned on the calibration", "own")):
            mine = r[f"{key}_on_its_capture"] if key == "own" else r["shipped_on_its_capture"]
            print(
                f"| {r['skin_look']} | {name} | {100 * r[key]['recall']:.1f} % | "
                f"{100 * r[key]['precision']:.1f} % | {100 * mine['recall']:.1f} % / "
                f"{100 * mine['precision']:.1f} % |"
            )
        print(
            f"| {r['skin_look']} | (times) | calibrate {' '.join(r['calibrate_args'])} "
            f"{r['calibrate_s']:.0f} s | train {r['train_s']:.0f} s | |"
        )


if __name__ == "__main__":
    main()
