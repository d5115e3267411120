"""Twin rendering speed: seconds per 1280x720 view (scene built once per capture).

    .venv/bin/python benchmarks/twin_render.py [--out benchmarks/results/twin_render.json]

Prints a markdown table and writes JSON. Needs the iCub reference files for the leg parts.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np

from skincal.synth.parts import load_part
from skincal.synth.twin import RenderSettings, render_capture

PARTS = ("demo", "right_leg_lower", "left_leg_upper", "torso")


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--out", default="benchmarks/results/twin_render.json")
    parser.add_argument("--views", type=int, default=4)
    args = parser.parse_args()
    rows = []
    for name in PARTS:
        part = load_part(name)
        render_capture(part, RenderSettings(1, (320, 240), seed=0))  # warm up imports and caches
        start = time.perf_counter()
        _, truth, _ = render_capture(part, RenderSettings(1, (1280, 720), seed=1))
        one = time.perf_counter() - start
        start = time.perf_counter()
        _, truth, _ = render_capture(part, RenderSettings(args.views, (1280, 720), seed=1))
        many = time.perf_counter() - start
        per_view = (many - one) / (args.views - 1)
        rows.append(
            {
                "part": name,
                "taxels": len(truth["taxels"]),
                "first_view_s": round(one, 3),
                "per_extra_view_s": round(per_view, 3),
                "visible_per_view": int(np.mean([len(f["visible"]) for f in truth["frames"]])),
            }
        )
    print(f"twin render, 1280x720, {os.cpu_count()} CPU cores\n")
    print("| part | taxels | first view (s, incl. scene) | each further view (s) | visible/view |")
    print("|---|---|---|---|---|")
    for r in rows:
        print(
            f"| {r['part']} | {r['taxels']} | {r['first_view_s']:.2f} | "
            f"{r['per_extra_view_s']:.2f} | {r['visible_per_view']} |"
        )
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(
        json.dumps({"resolution": "1280x720", "cpu_count": os.cpu_count(), "rows": rows}, indent=1)
    )


if __name__ == "__main__":
    main()
