"""Calibrations of skin looks the shipped network never trained on, whole commands, side by side.

For each part and skin look (``synth.skin_looks``) a 3-view twin capture (style ``mixed``)
is calibrated with ``--prior urdf`` six ways (``--methods`` picks some): the shipped network
in one pass (``--no-adapt``) and as ``calibrate`` runs it by default (a second, relabelled
pass when the first misses 5 % of the pads the views show), ``--method geometry
--no-adapt``, ``--method geometry --adapt`` (seeds, then the relabelled pass), and the
shipped any-look network (``--weights any-look``) in one pass and by default; each result is
compared with the twin's truth
(``skincal compare --json``). The commands are run as a user runs them (their wall time
includes starting Python).

    .venv/bin/python benchmarks/calibrate_looks.py [--seed-base 960000] [--parts P,...]
        [--looks L,...] [--methods 'M;...']
        [--out benchmarks/results/calibrate_looks.json]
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

from skincal.synth.parts import PARTS as TWIN_PARTS

REPO = Path(__file__).resolve().parents[1]
ICUB = Path(os.environ.get("SKINCAL_ICUB_DATA", REPO.parent / "shared" / "data" / "icub"))
SKINCAL = str(Path(sys.executable).with_name("skincal"))
# parts whose module frames the URDF carries (the prior)
# each is calibrated with the layout the twin drew it from (right_forearm: the V2 layout;
# right_forearm.ini is the older V1 one, with other module turns)
PARTS = {"right_leg_lower": "r_lower_leg", "right_forearm": "r_forearm"}
LOOKS = ("twin", "plain", "gold", "copper", "dark")
METHODS = {
    "network, one pass": ["--no-adapt"],
    "network": [],
    "geometry, one pass": ["--method", "geometry", "--no-adapt"],
    "geometry + adapt": ["--method", "geometry", "--adapt"],
    "any-look network, one pass": ["--weights", "any-look", "--no-adapt"],
    "any-look network": ["--weights", "any-look"],
}


def run(args: list[str]) -> tuple[int, str, float]:
    start = time.perf_counter()
    done = subprocess.run([SKINCAL, *args], capture_output=True, text=True)
    return done.returncode, done.stdout + done.stderr, time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--seed-base", type=int, default=960_000)
    parser.add_argument(
        "--out", default=str(REPO / "benchmarks" / "results" / "calibrate_looks.json")
    )
    parser.add_argument("--table", action="store_true", help="print --out's table, run nothing")
    parser.add_argument("--parts", default=",".join(PARTS))
    parser.add_argument("--looks", default=",".join(LOOKS))
    parser.add_argument(
        "--methods", default=";".join(METHODS), help="METHODS to run, separated by ';'"
    )
    args = parser.parse_args()
    methods = {name: METHODS[name] for name in args.methods.split(";")}
    parts = {name: PARTS[name] for name in args.parts.split(",")}
    looks = args.looks.split(",")
    if args.table:
        print_table(json.loads(Path(args.out).read_text())["rows"])
        return
    rows = []
    with tempfile.TemporaryDirectory(prefix="skincal-looks-") as scratch:
        for part, link in parts.items():
            for look in looks:
                seed = args.seed_base + 10 * list(PARTS).index(part) + LOOKS.index(look)
                capture = Path(scratch) / f"{part}-{look}"
                code, text, _ = run(
                    [
                        "synth",
                        "capture",
                        "--part",
                        part,
                        "--views",
                        "3",
                        "--seed",
                        str(seed),
                        "--style",
                        "mixed",
                        "--skin-look",
                        look,
                        "--out",
                        str(capture),
                    ]
                )
                if code:
                    raise SystemExit(text)
                for method, extra in methods.items():
                    out = capture.with_name(f"{capture.name}-{method.replace(' ', '')}.txt")
                    code, text, seconds = run(
                        [
                            "calibrate",
                            str(capture),
                            "--ini",
                            str(ICUB / "skinGui" / TWIN_PARTS[part].ini),
                            "--link",
                            link,
                            "--prior",
                            "urdf",
                            *extra,
                            "--out",
                            str(out),
                        ]
                    )
                    row = {
                        "part": part,
                        "skin_look": look,
                        "seed": seed,
                        "method": method,
                        "wall_s": seconds,
                        "exit": code,
                    }
                    second = [line for line in text.splitlines() if "relabelled pass" in line]
                    row["second_pass"] = second[0].split("relabelled pass", 1)[1] if second else ""
                    if code == 0:
                        _, report, _ = run(
                            [
                                "compare",
                                str(out),
                                str(capture / "truth.json"),
                                "--ids-from",
                                str(capture / "truth.json"),
                                "--json",
                            ]
                        )
                        row.update(json.loads(report))
                    else:
                        row["error"] = text.strip().splitlines()[-1] if text.strip() else ""
                    rows.append(row)
                    print(
                        json.dumps(
                            {
                                k: row.get(k)
                                for k in ("part", "skin_look", "method", "exit", "wall_s")
                            }
                        ),
                        flush=True,
                    )
    Path(args.out).write_text(
        json.dumps({"seed_base": args.seed_base, "rows": rows}, indent=1) + "\n"
    )
    print_table(rows)


def reason(error: str) -> str:
    """The message of a one-line error, without its 'error: PATH:' prefix."""
    return error.split(": ", 2)[-1] if error.count(": ") >= 2 else error


def second_pass(line: str) -> str:
    """``(why): A -> B measured taxels, ...; kept`` as ``kept, A -> B measured``."""
    if not line:
        return "-"
    if "gave nothing" in line:
        text = line.split("gave nothing: ", 1)[-1]
        return "stopped: " + (text.split(": ", 1)[-1] if text.startswith("/") else text)
    counts = line.split("): ", 1)[-1].split(" measured")[0]
    return f"{'not kept' if line.endswith('first pass kept') else 'kept'}, {counts} measured"


def print_table(rows: list[dict]) -> None:
    print("\n| part | skin look | method | coverage | wrong ids | mean mm | second pass | wall s |")
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        again = second_pass(r.get("second_pass", ""))
        if r["exit"]:
            print(
                f"| {r['part']} | {r['skin_look']} | {r['method']} | stops: "
                f"{reason(r['error'])} | | | {again} | {r['wall_s']:.1f} |"
            )
            continue
        print(
            f"| {r['part']} | {r['skin_look']} | {r['method']} | {100 * r['coverage']:.1f} % | "
            f"{r['wrong_ids']} | {r['absolute']['mean_mm']:.2f} | {again} | {r['wall_s']:.1f} |"
        )


if __name__ == "__main__":
    main()
