"""Every file reader of skincal fed mutated inputs: a raw Python exception or a hang is a bug.

Each reader starts from a valid file (the real iCub references where ../shared/data/icub is
present, else the embedded demo part) and reads mutated copies of it: byte flips, truncation,
deleted or duplicated lines, numbers swapped for nan, inf, huge, empty or malformed ones,
UTF-16, non-UTF-8 bytes, a BOM, CRLF, deep nesting, very long fields and, for JSON, values of
the wrong type. A ``SkincalError`` is the wanted answer to bad input; any other exception is
counted as raw, by the site that raised it; a read over 5 s is a hang.

    .venv/bin/python benchmarks/fuzz_readers.py --inputs 100000 \
        --out benchmarks/results/fuzz_readers.json
"""

from __future__ import annotations

import argparse
import collections
import json
import random
import re
import signal
import sys
import tempfile
import time
import traceback
from pathlib import Path

import cv2
import numpy as np

cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_SILENT)  # every bad image would log

REPO = Path(__file__).resolve().parents[1]
ICUB = REPO.parent / "shared" / "data" / "icub"
HANG_S = 5

NUMBER = re.compile(rb"-?\d+(\.\d+)?(e-?\d+)?")
ODD_NUMBERS = [
    b"nan",
    b"NaN",
    b"inf",
    b"-inf",
    b"Infinity",
    b"1e400",
    b"-1e400",
    b"99999999999999999999",
    b"1e20",
    b"",
    b"-0",
    b"--1",
    b"\xc2\xb2",
    b"0x10",
    b"1_0",
    b"1e-400",
    b"+",
    b".",
    b"-",
    b"0",
    b"-1",
    b"3.5",
    b"1e308",
]
JSON_VALUES = [
    5,
    -1,
    0,
    0.0,
    "640px",
    "",
    None,
    True,
    [],
    {},
    [1, 2],
    [[1, 2], [3]],
    {"a": 1},
    float("nan"),
    float("inf"),
    1e308,
    10**30,
    [None] * 9,
    ["1"] * 16,
    [[0.0] * 4] * 3,
]


# ---- valid seeds --------------------------------------------------------------------------


def seed_layout() -> bytes:
    path = ICUB / "skinGui" / "right_leg_lower.ini"
    if path.is_file():
        return path.read_bytes()
    from skincal.model.demo import demo_layout_path

    return demo_layout_path().read_bytes()


def seed_positions() -> bytes:
    path = ICUB / "positions" / "right_leg_lower.txt"
    if path.is_file():
        return path.read_bytes()
    from skincal.model.builders import flat_model_from_layout
    from skincal.model.demo import demo_layout
    from skincal.model.positions import positions_text

    return positions_text(flat_model_from_layout(demo_layout()).to_positions_file()).encode()


def seed_points(id_column: str) -> bytes:
    rng = np.random.default_rng(0)
    rows = [f"{id_column},x,y,z"] + [
        f"{i},{x:.6f},{y:.6f},{z:.6f}" for i, (x, y, z) in enumerate(rng.uniform(-0.1, 0.1, (8, 3)))
    ]
    return ("\n".join(rows) + "\n").encode()


def seed_intrinsics() -> bytes:
    return json.dumps(
        {
            "width": 16,
            "height": 12,
            "intrinsic_matrix": [20.0, 0, 0, 0, 20.0, 0, 8.0, 6.0, 1],
            "depth_scale": 1000.0,
        }
    ).encode()


def seed_poses() -> bytes:
    T = np.eye(4)
    T[:3, 3] = (0.01, 0.02, 0.3)
    return json.dumps({"T_link_cam": [T.tolist(), T.tolist()]}).encode()


def seed_truth() -> bytes:
    taxels = [{"id": i, "p_link": [0.01 * i, 0.0, 0.02]} for i in range(6)]
    frames = [{"visible": [{"id": i, "incidence_deg": 10.0 * i} for i in range(6)]}]
    return json.dumps({"link": "demo_link", "taxels": taxels, "frames": frames}).encode()


def seed_color() -> bytes:
    image = np.random.default_rng(1).integers(0, 255, (12, 16, 3), dtype=np.uint8)
    return cv2.imencode(".png", image)[1].tobytes()


def seed_depth() -> bytes:
    image = np.full((12, 16), 300, np.uint16)
    return cv2.imencode(".png", image)[1].tobytes()


def seed_detections() -> bytes:
    return b"u,v,score,kind\n3.5,4.0,0.9,taxel\n10.0,7.25,0.5,thermal\n"


def seed_views() -> bytes:
    T = np.eye(4).tolist()
    return json.dumps(
        {"link": "l", "frames": ["000000", "000001"], "T_link_cam": [T, None]}
    ).encode()


def seed_weights() -> bytes:
    from skincal.detect.detector import default_weights_path

    return default_weights_path().read_bytes()


def seed_urdf() -> bytes:
    from skincal.model.urdf import RobotDescription

    return Path(RobotDescription.load(robot="iCubGazeboV2_7").urdf_path).read_bytes()


def seed_cutout_labels() -> bytes:
    return (
        b"file,label,kind,scene,split\n"
        b"images/a.png,1,taxel,s0,train\nimages/a.png,0.3,other,s0,val\n"
    )


def seed_clicks() -> bytes:
    return b"image,u,v,label\nphoto.png,8.0,6.0,1\nphoto.png,3.5,2.0,0\n"


# ---- mutations ----------------------------------------------------------------------------


def flip_bytes(data: bytes, rng: random.Random) -> bytes:
    out = bytearray(data)
    for _ in range(rng.randint(1, 8)):
        if out:
            out[rng.randrange(len(out))] = rng.randrange(256)
    return bytes(out)


def truncate(data: bytes, rng: random.Random) -> bytes:
    return data[: rng.randrange(len(data) + 1)]


def edit_lines(data: bytes, rng: random.Random) -> bytes:
    lines = data.split(b"\n")
    index = rng.randrange(len(lines))
    if rng.random() < 0.5:
        del lines[index]
    else:
        lines.insert(index, lines[index])
    return b"\n".join(lines)


def odd_number(data: bytes, rng: random.Random) -> bytes:
    numbers = list(NUMBER.finditer(data))
    if not numbers:
        return data
    for match in rng.sample(numbers, min(len(numbers), rng.randint(1, 3))):
        data = data[: match.start()] + rng.choice(ODD_NUMBERS) + data[match.end() :]
        break  # offsets of the other matches moved
    return data


def encoding(data: bytes, rng: random.Random) -> bytes:
    text = data.decode("utf-8", "replace")
    choice = rng.randrange(5)
    if choice == 0:
        return text.encode("utf-16")
    if choice == 1:
        return b"\xef\xbb\xbf" + data
    if choice == 2:
        return data.replace(b"\n", b"\r\n")
    if choice == 3:
        at = rng.randrange(len(data) + 1)
        return data[:at] + b"\xff\xfe\x80" + data[at:]
    return text.encode("latin-1", "replace")


def deep_nesting(data: bytes, rng: random.Random) -> bytes:
    at = rng.randrange(len(data) + 1)
    depth = rng.choice([50, 1000, 100_000])
    return data[:at] + rng.choice([b"[", b'{"a":', b"("]) * depth + data[at:]


def long_field(data: bytes, rng: random.Random) -> bytes:
    at = rng.randrange(len(data) + 1)
    return (
        data[:at] + rng.choice([b"1", b"a", b" ", b"9."]) * rng.choice([1000, 200_000]) + data[at:]
    )


def json_value(data: bytes, rng: random.Random) -> bytes:
    try:
        document = json.loads(data)
    except (ValueError, RecursionError):
        return flip_bytes(data, rng)
    if rng.random() < 0.1:
        return json.dumps(rng.choice(JSON_VALUES)).encode()
    slots = []

    def walk(node):
        if isinstance(node, dict):
            for key in node:
                slots.append((node, key))
                walk(node[key])
        elif isinstance(node, list):
            for key in range(len(node)):
                slots.append((node, key))
                walk(node[key])

    walk(document)
    if slots:
        node, key = rng.choice(slots)
        if isinstance(node, dict) and rng.random() < 0.2:
            del node[key]
        else:
            node[key] = rng.choice(JSON_VALUES)
    return json.dumps(document).encode()


TEXT_MUTATIONS = [flip_bytes, truncate, edit_lines, odd_number, encoding, deep_nesting, long_field]
JSON_MUTATIONS = TEXT_MUTATIONS + [json_value] * 4
IMAGE_MUTATIONS = [flip_bytes, truncate, long_field]


def mutate(data: bytes, mutations, rng: random.Random) -> bytes:
    for _ in range(rng.choice([1, 1, 1, 2, 3])):
        data = rng.choice(mutations)(data, rng)
    return data


# ---- the readers, as the commands call them ----------------------------------------------


def capture_folder(root: Path, intrinsics=None, poses=None, color=None, depth=None) -> Path:
    (root / "color").mkdir(parents=True, exist_ok=True)
    (root / "depth").mkdir(exist_ok=True)
    (root / "intrinsic.json").write_bytes(intrinsics or seed_intrinsics())
    for index in range(2):
        (root / "color" / f"{index:06d}.png").write_bytes(
            color if (color is not None and index == 1) else seed_color()
        )
        (root / "depth" / f"{index:06d}.png").write_bytes(
            depth if (depth is not None and index == 1) else seed_depth()
        )
    if poses is not None:
        (root / "poses.json").write_bytes(poses)
    return root


def read_layout_and_lint(path: Path):
    from skincal.model.layout import read_layout
    from skincal.model.lint import lint

    lint(layout=read_layout(path))


def read_positions_and_lint(path: Path):
    from skincal.model.lint import lint
    from skincal.model.positions import read_positions
    from skincal.pipeline.compare_jobs import read_taxels

    read_taxels(path)
    lint(positions=read_positions(path))


def read_markers(path: Path):
    from skincal.anchor.markers import read_markers

    read_markers(path)


def read_reference(path: Path):
    from skincal.pipeline.compare_jobs import read_taxels

    read_taxels(path)


def read_truth(path: Path):
    from skincal.pipeline.compare_jobs import read_taxels, visible_ids

    read_taxels(path)
    visible_ids(path)


def read_capture_with(**files):
    def read(path: Path):
        from skincal.capture.folder import read_capture

        read_capture(
            capture_folder(path.parent / "capture", **{k: path.read_bytes() for k in files})
        )

    return read


def read_weights(path: Path):
    from skincal.detect.detector import TaxelDetector

    TaxelDetector.load(path)


def read_urdf_and_lint(path: Path):
    from skincal.pipeline.model_jobs import lint_files

    ini = ICUB / "skinGui" / "right_leg_lower.ini"
    lint_files(ini=ini if ini.is_file() else None, urdf=path, link="r_lower_leg", use_mesh=False)


def read_cutout_labels(path: Path):
    from skincal.detect.dataset import load_cutouts

    (path.parent / "images").mkdir(exist_ok=True)
    cv2.imwrite(str(path.parent / "images" / "a.png"), np.zeros((16, 16, 3), np.uint8))
    load_cutouts(path.parent, path)


def read_clicks(path: Path):
    from skincal.detect.labelling import apply_clicks

    photo = path.parent / "photo.png"
    cv2.imwrite(str(photo), np.zeros((12, 16, 3), np.uint8))
    apply_clicks([photo], path, path.parent / "labelled")


def read_detections(path: Path):
    from skincal.detect.detections_file import read_detections

    read_detections(path, 16, 12)


def read_views(path: Path):
    from skincal.capture.folder import read_capture
    from skincal.pipeline.relabel import read_views

    read_views(path, read_capture(capture_folder(path.parent / "views_capture")))


# name: (valid seed, file name, mutations, reader)
TARGETS = {
    "markers CSV (anchor.markers.read_markers)": (
        lambda: seed_points("marker_id"),
        "markers.csv",
        TEXT_MUTATIONS,
        read_markers,
    ),
    "reference CSV (compare)": (
        lambda: seed_points("taxel_id"),
        "reference.csv",
        TEXT_MUTATIONS,
        read_reference,
    ),
    "intrinsic.json (capture.folder)": (
        seed_intrinsics,
        "intrinsic.json",
        JSON_MUTATIONS,
        read_capture_with(intrinsics=1),
    ),
    "poses.json (capture.folder)": (
        seed_poses,
        "poses.json",
        JSON_MUTATIONS,
        read_capture_with(poses=1),
    ),
    "positions file (+ lint)": (
        seed_positions,
        "part.txt",
        TEXT_MUTATIONS,
        read_positions_and_lint,
    ),
    ".ini layout (+ lint)": (seed_layout, "part.ini", TEXT_MUTATIONS, read_layout_and_lint),
    "truth.json as a reference": (seed_truth, "truth.json", JSON_MUTATIONS, read_truth),
    "colour PNG": (seed_color, "color.png", IMAGE_MUTATIONS, read_capture_with(color=1)),
    "depth PNG": (seed_depth, "depth.png", IMAGE_MUTATIONS, read_capture_with(depth=1)),
    "detections CSV (calibrate --detections)": (
        seed_detections,
        "000000.csv",
        TEXT_MUTATIONS,
        read_detections,
    ),
    "views.json (train --from-calibration)": (
        seed_views,
        "part.views.json",
        JSON_MUTATIONS,
        read_views,
    ),
    "detector weights .pt (--weights)": (seed_weights, "w.pt", IMAGE_MUTATIONS, read_weights),
    "URDF (lint --urdf)": (seed_urdf, "model.urdf", TEXT_MUTATIONS, read_urdf_and_lint),
    "cutout labels.csv (train --cutouts)": (
        seed_cutout_labels,
        "labels.csv",
        TEXT_MUTATIONS,
        read_cutout_labels,
    ),
    "label clicks CSV (label --clicks)": (seed_clicks, "clicks.csv", TEXT_MUTATIONS, read_clicks),
}
# the share of the inputs each reader gets (the probe split, plus the newer readers)
WEIGHTS = {name: 1.0 for name in TARGETS}
WEIGHTS["positions file (+ lint)"] = 1.5
WEIGHTS[".ini layout (+ lint)"] = 2.0
WEIGHTS["colour PNG"] = 0.75
WEIGHTS["depth PNG"] = 0.75
WEIGHTS["detector weights .pt (--weights)"] = 0.25  # each read loads a network
WEIGHTS["URDF (lint --urdf)"] = 0.1  # each read parses 170 kB of XML


class Hang(Exception):
    pass


def _alarm(*_):
    raise Hang


def raw_site(exc: BaseException) -> str:
    """``file:line function ExceptionType`` of the innermost skincal frame that raised."""
    frames = [f for f in traceback.extract_tb(exc.__traceback__) if "/skincal/" in f.filename]
    where = frames[-1] if frames else traceback.extract_tb(exc.__traceback__)[-1]
    short = where.filename.split("/src/")[-1]
    return f"{short}:{where.lineno} {where.name} {type(exc).__name__}"


def fuzz(name: str, n: int, seed: int, work: Path) -> dict:
    from skincal.errors import SkincalError

    make_seed, file_name, mutations, reader = TARGETS[name]
    valid = make_seed()
    rng = random.Random(f"{seed}:{name}")
    raw = collections.Counter()
    examples: dict[str, str] = {}
    hangs = 0
    clean = 0
    slowest = 0.0
    slowest_input = b""
    signal.signal(signal.SIGALRM, _alarm)
    for index in range(n):
        data = mutate(valid, mutations, rng)
        folder = Path(tempfile.mkdtemp(dir=work))
        path = folder / file_name
        path.write_bytes(data)
        start = time.perf_counter()
        signal.alarm(HANG_S)
        try:
            reader(path)
        except SkincalError:
            clean += 1
        except Hang:
            hangs += 1
        except RecursionError as exc:  # counted like any other raw exception
            raw[raw_site(exc)] += 1
            examples.setdefault(raw_site(exc), repr(data[:120]))
        except Exception as exc:  # noqa: BLE001 - the fuzzer's whole point is to catch them
            raw[raw_site(exc)] += 1
            examples.setdefault(raw_site(exc), repr(data[:120]))
        finally:
            signal.alarm(0)
        if time.perf_counter() - start > slowest:
            slowest = time.perf_counter() - start
            slowest_input = data
        for child in sorted(folder.rglob("*"), reverse=True):
            child.rmdir() if child.is_dir() else child.unlink()
        folder.rmdir()
        if index % 2000 == 1999:
            print(f"  {name}: {index + 1}/{n}", file=sys.stderr, flush=True)
    return {
        "reader": name,
        "inputs": n,
        "refused": clean,
        "accepted": n - clean - hangs - sum(raw.values()),
        "raw_exceptions": sum(raw.values()),
        "hangs": hangs,
        "slowest_s": round(slowest, 3),
        "sites": dict(raw.most_common()),
        "examples": examples,
        "slowest_input": repr(slowest_input[:200]),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--inputs", type=int, default=100_000, help="inputs over all readers")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--only", help="readers whose name contains this")
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    names = [n for n in TARGETS if not args.only or args.only in n]
    total = sum(WEIGHTS[n] for n in names)
    rows = []
    start = time.perf_counter()
    with tempfile.TemporaryDirectory() as work:
        for name in names:
            rows.append(
                fuzz(name, round(args.inputs * WEIGHTS[name] / total), args.seed, Path(work))
            )
    wall = time.perf_counter() - start
    print("| reader | inputs | refused | accepted | raw exceptions | hangs > 5 s | slowest s |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        print(
            f"| {r['reader']} | {r['inputs']} | {r['refused']} | {r['accepted']} | "
            f"{r['raw_exceptions']} | {r['hangs']} | {r['slowest_s']} |"
        )
    sites = collections.Counter()
    for r in rows:
        sites.update(r["sites"])
    print(
        f"\n{sum(r['inputs'] for r in rows)} inputs in {wall:.0f} s; "
        f"{sum(sites.values())} raw exceptions from {len(sites)} sites"
    )
    for site, count in sites.most_common():
        print(f"  {count:6d}  {site}")
    if args.out:
        args.out.write_text(
            json.dumps({"seed": args.seed, "wall_s": round(wall, 1), "rows": rows}, indent=1)
        )


if __name__ == "__main__":
    main()
