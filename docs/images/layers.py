"""Draw docs/images/layers.png: skincal's package layers, with an arrow for every import
between packages found in src/ (so the picture cannot drift from the code), and the data
flow of a calibration along the bottom.

Run: .venv/bin/python docs/images/layers.py
"""

import ast
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

SRC = Path(__file__).resolve().parents[2] / "src" / "skincal"
OUT = Path(__file__).with_suffix(".png")

# (x, y) of each package: higher layers higher up
POSITIONS = {
    "cli": (3.0, 5.0),
    "pipeline": (3.0, 4.0),
    "report": (5.8, 4.0),
    "result": (5.2, 3.0),
    "recipe": (0.4, 3.0),
    "anchor": (3.4, 3.0),
    "synth": (0.4, 2.0),
    "detect": (1.8, 2.0),
    "recon": (3.2, 2.0),
    "identify": (4.6, 2.0),
    "evaluate": (6.0, 2.0),
    "capture": (1.8, 1.0),
    "model": (4.6, 1.0),
    "geometry": (3.2, 0.0),
}
OWNS = {
    "cli": "the skincal command",
    "pipeline": "one function per job",
    "report": "figures, HTML",
    "recipe": "how weights are made",
    "result": "a calibration's result",
    "anchor": "into the link frame",
    "synth": "the digital twin",
    "detect": "taxels in images",
    "recon": "pixels to 3D, fusion",
    "identify": "modules and ids",
    "evaluate": "metrics, comparison",
    "capture": "RGB-D input",
    "model": "the robot's files",
    "geometry": "transforms, fits",
}
FLOW = ["capture", "detect", "recon", "identify", "anchor", "model", "report"]


def package_imports() -> set[tuple[str, str]]:
    """(importer, imported) for every import between two packages of POSITIONS."""
    edges = set()
    for package in POSITIONS:
        for path in (SRC / package).glob("**/*.py"):
            for node in ast.walk(ast.parse(path.read_text())):
                names = []
                if isinstance(node, ast.ImportFrom) and node.module:
                    names = [node.module]
                elif isinstance(node, ast.Import):
                    names = [a.name for a in node.names]
                for name in names:
                    parts = name.split(".")
                    inside = parts[0] == "skincal" and len(parts) > 1
                    if inside and parts[1] in POSITIONS and parts[1] != package:
                        edges.add((package, parts[1]))
    return edges


def main() -> None:
    fig, (top, bottom) = plt.subplots(
        2, 1, figsize=(10, 8.5), gridspec_kw={"height_ratios": [5, 1]}
    )
    for importer, imported in sorted(package_imports()):
        (x0, y0), (x1, y1) = POSITIONS[importer], POSITIONS[imported]
        top.annotate(
            "",
            xy=(x1, y1 + 0.22),
            xytext=(x0, y0 - 0.22),
            arrowprops={"arrowstyle": "->", "color": "0.6", "lw": 0.8},
        )
    for name, (x, y) in POSITIONS.items():
        top.text(
            x,
            y,
            f"{name}\n{OWNS[name]}",
            ha="center",
            va="center",
            fontsize=9,
            bbox={"boxstyle": "round", "fc": "#e8f0fa", "ec": "#4a6fa5"},
        )
    top.text(
        6.4,
        0.0,
        "every layer may use\nerrors, fileio, validate",
        ha="center",
        va="center",
        fontsize=8,
        color="0.35",
    )
    top.set_xlim(-0.6, 7.0)
    top.set_ylim(-0.6, 5.6)
    top.axis("off")
    top.set_title("Package layers: an arrow is an import (higher layers import lower ones)")
    for k, name in enumerate(FLOW):
        bottom.text(
            k,
            0,
            name,
            ha="center",
            va="center",
            fontsize=9,
            bbox={"boxstyle": "round", "fc": "#fdf1dc", "ec": "#b07a1f"},
        )
        if k:
            bottom.annotate(
                "", xy=(k - 0.42, 0), xytext=(k - 0.58, 0), arrowprops={"arrowstyle": "->"}
            )
    bottom.set_xlim(-0.6, len(FLOW) - 0.4)
    bottom.set_ylim(-0.5, 0.5)
    bottom.axis("off")
    bottom.set_title("Data flow of a calibration (skincal calibrate)")
    fig.tight_layout()
    fig.savefig(OUT, dpi=110)
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
