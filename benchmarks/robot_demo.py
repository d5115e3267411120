"""The whole-robot demo as a user runs it: ``skincal robot demo`` in a fresh process, its wall
time (start-up, rendering, calibration over processes and the report included), then every
part's numbers against the twin's truth from its ``summary.json``.

    .venv/bin/python benchmarks/robot_demo.py --out benchmarks/results/robot_demo.json
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SKINCAL = Path(sys.executable).parent / "skincal"


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--out", default=str(REPO / "benchmarks" / "results" / "robot_demo.json"))
    parser.add_argument("--jobs", type=int, default=None, help="processes (default: one per core)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        command = [str(SKINCAL), "robot", "demo", "--out", folder]
        if args.jobs:
            command += ["--jobs", str(args.jobs)]
        start = time.perf_counter()
        done = subprocess.run(command, capture_output=True, text=True)
        wall = time.perf_counter() - start
        summary = json.loads((Path(folder) / "calibration" / "summary.json").read_text())
        report = Path(folder) / "calibration" / "report" / "index.html"
        report_mb = report.stat().st_size / 1e6 if report.is_file() else None
    rows = []
    for part in summary["parts"]:
        c = part.get("comparison") or {}
        rows.append(
            {
                "part": part["name"],
                "status": part["status"],
                "anchor": part["numbers"].get("anchor"),
                "taxels": part["numbers"].get("taxels"),
                "coverage": c.get("coverage"),
                "absolute_mean_mm": (c.get("absolute") or {}).get("mean_mm"),
                "shape_mean_mm": (c.get("shape") or {}).get("mean_mm"),
                "wrong_ids": c.get("wrong_ids"),
                "wrong_id_fraction": c.get("wrong_id_fraction"),
                "seconds": part["seconds"],
                "stage_seconds": part["numbers"].get("timings_s"),
                "findings": part["numbers"].get("findings"),
                "error": part.get("error"),
            }
        )
    print(f"skincal robot demo: exit {done.returncode}, {wall:.1f} s wall, report {report_mb} MB")
    print(
        "| part | status | anchor | taxels | coverage | abs mean mm | shape mean mm "
        "| wrong ids | s |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        if r["status"] == "failed":
            print(f"| {r['part']} | failed: {r['error']} | | | | | | | {r['seconds']:.1f} |")
            continue
        print(
            f"| {r['part']} | {r['status']} | {r['anchor']} | {r['taxels']} | "
            f"{100 * r['coverage']:.1f} % | {r['absolute_mean_mm']:.2f} | "
            f"{r['shape_mean_mm']:.2f} | {r['wrong_ids']} ({100 * r['wrong_id_fraction']:.1f} %) | "
            f"{r['seconds']:.1f} |"
        )
    Path(args.out).write_text(
        json.dumps(
            {
                "command": ["skincal", "robot", "demo", "--out", "DIR"] + command[5:],
                "exit_code": done.returncode,
                "wall_s": wall,
                "report_mb": report_mb,
                "parts": rows,
            },
            indent=1,
        )
        + "\n"
    )


if __name__ == "__main__":
    main()
