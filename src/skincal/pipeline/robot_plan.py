"""The plan of ``skincal robot calibrate``: one TOML file naming, per skin part, its capture, its
layout, its link, its prior and its anchor.

```toml
robot = "iCubGazeboV2_7"        # or urdf = "robot.urdf"; neither: the default iCub

[parts.right_leg_lower]
capture = "captures/right_leg_lower"   # a capture folder or a recording (.bag, .db3)
ini = "skinGui/right_leg_lower.ini"
link = "r_lower_leg"
prior = "urdf"                  # optional: "urdf" or an older positions file
anchor = "auto"                 # optional: auto, prior, markers, mesh, poses, origin
reference = "positions/right_leg_lower.txt"  # optional: checked against (file or truth.json)
```

Relative paths are read from the plan's folder. Optional per part: ``method``, ``weights``,
``markers``, ``origin_module``, ``skin_thickness_mm``, ``detections``. Reading collects every
problem of the file and raises them together, each naming its part and field.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, fields
from pathlib import Path

from skincal.errors import SkincalError

PART_NAME = re.compile(r"^[A-Za-z0-9_.-]+$")
PATH_KEYS = ("capture", "ini", "weights", "markers", "detections", "reference")
TEXT_KEYS = ("link", "anchor", "method")


@dataclass(frozen=True)
class PartPlan:
    """One part of a robot plan, its paths resolved against the plan's folder. ``prior``:
    ``"urdf"`` or a path as text; ``reference``: what the part's result is checked against."""

    name: str
    capture: Path
    ini: Path
    link: str
    prior: str | None = None
    anchor: str = "auto"
    method: str = "network"
    weights: Path | None = None
    markers: Path | None = None
    detections: Path | None = None
    origin_module: int | None = None
    skin_thickness_mm: float | None = None
    reference: Path | None = None

    def inputs(self) -> list[Path]:
        """The files and folders whose content the result depends on (for resuming)."""
        prior = Path(self.prior) if self.prior and self.prior != "urdf" else None
        paths = (self.capture, self.ini, prior, self.weights, self.markers, self.detections)
        return [p for p in paths if p is not None]

    def to_json(self) -> dict:
        out = {}
        for f in fields(self):
            value = getattr(self, f.name)
            out[f.name] = str(value) if isinstance(value, Path) else value
        return out


@dataclass(frozen=True)
class RobotPlan:
    """A whole robot's plan: the robot description and its parts, in the file's order."""

    path: Path
    robot: str | None
    urdf: Path | None
    parts: tuple[PartPlan, ...]


def read_plan(path: str | Path) -> RobotPlan:
    """Read and check ``path`` (TOML, module docstring). Every problem is collected and
    raised as one ``SkincalError`` naming the file, with one line per part and field."""
    import tomllib

    path = Path(path)
    if not path.is_file():
        raise SkincalError("no such plan file", path=path)
    try:
        document = tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise SkincalError(f"not a TOML file: {exc}", path=path) from None
    base = path.parent
    problems: list[str] = []
    robot = document.get("robot")
    urdf = document.get("urdf")
    if robot is not None and not isinstance(robot, str):
        problems.append("field 'robot': expected a robot name")
    if urdf is not None and not isinstance(urdf, str):
        problems.append("field 'urdf': expected a path")
    if robot is not None and urdf is not None:
        problems.append("field 'urdf': give robot or urdf, not both")
    unknown = sorted(set(document) - {"robot", "urdf", "parts"})
    if unknown:
        problems.append(f"unknown field(s) {', '.join(unknown)} (robot, urdf, parts)")
    entries = document.get("parts")
    if not isinstance(entries, dict) or not entries:
        problems.append("field 'parts': no [parts.NAME] table")
        entries = {}
    parts = []
    for name, entry in entries.items():
        part = _part_plan(name, entry, base, problems)
        if part is not None:
            parts.append(part)
    if problems:
        raise SkincalError(
            f"{len(problems)} problem(s) in the plan:\n  " + "\n  ".join(problems), path=path
        )
    return RobotPlan(path, robot, None if urdf is None else _resolved(base, urdf), tuple(parts))


def _resolved(base: Path, text: str) -> Path:
    p = Path(text).expanduser()
    return p if p.is_absolute() else base / p


def _part_plan(name: str, entry, base: Path, problems: list[str]) -> PartPlan | None:
    """One ``[parts.NAME]`` table checked; its problems appended to ``problems``."""
    from skincal.anchor.plan import ANCHOR_CHOICES

    where = f"parts.{name}"
    if not PART_NAME.match(name):
        problems.append(f"field '{where}': a part name is letters, digits, '_', '.', '-'")
        return None
    if not isinstance(entry, dict):
        problems.append(f"field '{where}': expected a table")
        return None
    known = {f.name for f in fields(PartPlan)} - {"name"}
    for key in sorted(set(entry) - known):
        problems.append(f"field '{where}.{key}': unknown (known: {', '.join(sorted(known))})")
    values: dict = {"name": name}
    for key in ("capture", "ini", "link"):
        if key not in entry:
            problems.append(f"field '{where}.{key}': missing")
    for key in PATH_KEYS + TEXT_KEYS + ("prior",):
        if key in entry and not isinstance(entry[key], str):
            problems.append(f"field '{where}.{key}': expected text")
        elif key in entry:
            values[key] = _resolved(base, entry[key]) if key in PATH_KEYS else entry[key]
    prior = values.get("prior")
    if prior is not None and prior != "urdf":
        values["prior"] = str(_resolved(base, prior))
    for key in ("capture", "ini", "weights", "markers", "detections", "reference"):
        if key in values and not values[key].exists():
            problems.append(f"field '{where}.{key}': no such file or folder: {values[key]}")
    if prior not in (None, "urdf") and not Path(values["prior"]).is_file():
        problems.append(f"field '{where}.prior': no such file: {values['prior']}")
    if values.get("anchor", "auto") not in ANCHOR_CHOICES:
        problems.append(f"field '{where}.anchor': one of {', '.join(ANCHOR_CHOICES)}")
    origin = entry.get("origin_module")
    if origin is not None:
        if isinstance(origin, bool) or not isinstance(origin, int):
            problems.append(f"field '{where}.origin_module': expected a module id")
        else:
            values["origin_module"] = origin
    thickness = entry.get("skin_thickness_mm")
    if thickness is not None:
        if isinstance(thickness, bool) or not isinstance(thickness, int | float):
            problems.append(f"field '{where}.skin_thickness_mm': expected a number")
        elif not 0 <= thickness <= 20:
            problems.append(f"field '{where}.skin_thickness_mm': expected 0-20 mm")
        else:
            values["skin_thickness_mm"] = float(thickness)
    if any(key not in values for key in ("capture", "ini", "link")):
        return None
    return PartPlan(**values)


def plan_text(robot: str | None, urdf: Path | None, parts: list[PartPlan], base: Path) -> str:
    """The TOML text of a plan (``read_plan`` reads it back), paths written relative to
    ``base`` where they lie under it."""

    def quoted(value) -> str:
        if isinstance(value, Path):
            if value.resolve().is_relative_to(Path(base).resolve()):
                value = value.resolve().relative_to(Path(base).resolve())
            value = value.as_posix()
        # a JSON string is a TOML basic string
        return json.dumps(value) if isinstance(value, str) else repr(value)

    lines = []
    if robot is not None:
        lines.append(f"robot = {quoted(robot)}")
    if urdf is not None:
        lines.append(f"urdf = {quoted(urdf)}")
    defaults = {f.name: f.default for f in fields(PartPlan)}
    for part in parts:
        lines += ["", f"[parts.{part.name}]"]
        for f in fields(PartPlan):
            value = getattr(part, f.name)
            if f.name == "prior" and value not in (None, "urdf"):
                value = Path(value)
            if f.name == "name" or value is None or value == defaults[f.name]:
                continue
            lines.append(f"{f.name} = {quoted(value)}")
    return "\n".join(lines) + "\n"
