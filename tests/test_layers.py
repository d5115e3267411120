"""The package layers of design.md: a lower layer never imports a higher one."""

import ast
import subprocess
import sys
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src" / "skincal"

# package -> skincal packages it may import (design.md, "Pipeline and layers")
ALLOWED = {
    "geometry": set(),
    "model": {"geometry"},
    "capture": {"geometry"},
    "synth": {"model", "capture", "geometry"},
    "detect": {"capture", "geometry"},
    "recon": {"capture", "geometry"},
    "identify": {"model", "geometry"},
    "anchor": {"model", "recon", "geometry"},
    "evaluate": {"model", "geometry"},
    # the training recipe: above the stages it trains and renders with, below the pipeline
    "recipe": {"synth", "detect", "model", "capture", "geometry", "evaluate"},
    "result": {"anchor", "identify", "model", "recon", "geometry"},
    "report": {"model", "result", "geometry"},
    "cli": {"pipeline"},
}
SHARED = {"errors", "fileio", "validate", "data"}  # lowest-level modules every layer may use


def imported_packages(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("skincal."):
            names.add(node.module.split(".")[1])
        elif isinstance(node, ast.Import):
            names |= {a.name.split(".")[1] for a in node.names if a.name.startswith("skincal.")}
    return names


def test_lower_layers_never_import_higher_ones():
    problems = []
    for package, allowed in ALLOWED.items():
        for path in (SRC / package).glob("**/*.py") if (SRC / package).exists() else []:
            bad = imported_packages(path) - allowed - SHARED - {package}
            if bad:
                problems.append(f"{path.relative_to(SRC)} imports {sorted(bad)}")
    assert not problems, problems


def test_stage_tests_never_import_the_pipeline():
    """A stage is tested through its own API: the jobs and the CLI have tests of their own
    (tests/pipeline, tests/cli)."""
    tests = Path(__file__).resolve().parent
    problems = []
    for package in ALLOWED:
        if package == "cli":
            continue
        for path in (tests / package).glob("**/*.py") if (tests / package).exists() else []:
            bad = imported_packages(path) & {"pipeline"}
            if bad:
                problems.append(f"{path.relative_to(tests)} imports {sorted(bad)}")
    assert not problems, problems


def test_model_imports_without_heavy_dependencies():
    code = (
        "import sys, skincal.model, skincal.model.lint;"
        "heavy = [m for m in ('torch', 'open3d', 'plotly', 'pyrealsense2', 'yourdfpy', 'trimesh')"
        " if m in sys.modules]; print(heavy)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
