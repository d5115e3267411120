"""skinGui ``.ini`` layouts: the 2D arrangement of a skin part's modules, as iCubSkinGui reads it.

File shape: header lines ``key value...`` (``cardid``, ``robotPart``, ``width``, ...), then a
``[SENSORS]`` section with one row per sensor:
``type id X Y orientation gain [mirror [layoutNum]]``.
X, Y are GUI units (about 1 mm); orientation in degrees, counter-clockwise. Rows of a type with
known geometry (``triangle_10pad``, ``triangle``) become modules; other types (fingertips, palms,
``quad16``, ``cer_*``) are kept and reported. A duplicated id: the first row wins, as in the
robot's GUI, and a finding says so.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from skincal.errors import LayoutError
from skincal.model.findings import Finding, Severity
from skincal.model.module_geometry import MODULE_GEOMETRIES, ModuleGeometry

SENSOR_FIELDS = ("type", "id", "X", "Y", "orientation", "gain", "mirror", "layoutNum")
_MIN_FIELDS = 6
# skinGui coordinates, angles and gains are in the hundreds; larger values are corrupt files
MAX_GUI_VALUE = 1e6


@dataclass(frozen=True)
class LayoutSensor:
    """One ``[SENSORS]`` row. ``line`` is its 1-based line number in the file."""

    sensor_type: str
    module_id: int
    x: float
    y: float
    orientation_deg: float
    gain: float
    mirror: bool
    layout_num: int | None
    line: int

    @property
    def geometry(self) -> ModuleGeometry | None:
        """The module geometry of this sensor type, or None when skincal does not know it."""
        return MODULE_GEOMETRIES.get(self.sensor_type)

    @property
    def xy(self) -> np.ndarray:
        return np.array([self.x, self.y])

    def pads_gui(self) -> np.ndarray:
        """(12, 2) pad centres in layout coordinates (GUI units); needs a known geometry."""
        if self.geometry is None:
            raise LayoutError(f"sensor type '{self.sensor_type}' has no known pad geometry")
        return self.geometry.placed_gui(self.x, self.y, self.orientation_deg, self.mirror)


@dataclass(frozen=True)
class SkinLayout:
    """A parsed ``.ini``: header, sensors (first row per id wins), and what the reader noticed."""

    path: Path
    header: dict[str, tuple[str, ...]]
    sensors: tuple[LayoutSensor, ...]
    duplicates: tuple[LayoutSensor, ...] = ()
    findings: tuple[Finding, ...] = field(default_factory=tuple)

    @property
    def name(self) -> str:
        part = self.header.get("robotPart")
        return part[0] if part else self.path.stem

    @property
    def modules(self) -> tuple[LayoutSensor, ...]:
        """Sensors with a known module geometry, in file order."""
        return tuple(s for s in self.sensors if s.geometry is not None)

    @property
    def other_sensors(self) -> tuple[LayoutSensor, ...]:
        """Sensors whose type has no module geometry in skincal (kept, not placed)."""
        return tuple(s for s in self.sensors if s.geometry is None)

    @property
    def module_ids(self) -> np.ndarray:
        return np.array([s.module_id for s in self.modules], dtype=int)

    def module(self, module_id: int) -> LayoutSensor:
        for sensor in self.modules:
            if sensor.module_id == module_id:
                return sensor
        raise KeyError(module_id)

    def by_id(self) -> dict[int, LayoutSensor]:
        return {s.module_id: s for s in self.modules}

    def centres_gui(self) -> np.ndarray:
        """(M, 2) module reference points in GUI units, in the order of ``modules``."""
        return np.array([s.xy for s in self.modules]).reshape(-1, 2)


def _is_comment(token: str) -> bool:
    return token.startswith("#") or token.startswith("//") or token.startswith(";")


def _number(text: str, kind, path: Path, line: int, name: str):
    from skincal.validate import parse_number

    return parse_number(
        text,
        path=path,
        field=name,
        line=line,
        error=LayoutError,
        integer=kind is int,
        minimum=-MAX_GUI_VALUE,
        maximum=MAX_GUI_VALUE,
    )


def parse_sensor_row(tokens: list[str], path: Path, line: int) -> LayoutSensor:
    """One ``[SENSORS]`` row from its whitespace-split tokens."""
    if len(tokens) < _MIN_FIELDS:
        missing = SENSOR_FIELDS[len(tokens)]
        raise LayoutError(
            f"sensor row has {len(tokens)} fields, needs at least {_MIN_FIELDS} "
            f"({' '.join(SENSOR_FIELDS[:_MIN_FIELDS])})",
            path=path,
            line=line,
            field=missing,
        )
    if len(tokens) > len(SENSOR_FIELDS):
        raise LayoutError(
            f"sensor row has {len(tokens)} fields, at most {len(SENSOR_FIELDS)} are defined",
            path=path,
            line=line,
        )
    sensor_type = tokens[0]
    module_id = _number(tokens[1], int, path, line, "id")
    if module_id < 0:
        raise LayoutError(f"id must be >= 0, got {module_id}", path=path, line=line, field="id")
    x = _number(tokens[2], float, path, line, "X")
    y = _number(tokens[3], float, path, line, "Y")
    orientation = _number(tokens[4], float, path, line, "orientation")
    gain = _number(tokens[5], float, path, line, "gain")
    mirror = False
    if len(tokens) > 6:
        mirror_value = _number(tokens[6], int, path, line, "mirror")
        if mirror_value not in (0, 1):
            raise LayoutError(
                f"mirror must be 0 or 1, got {mirror_value}", path=path, line=line, field="mirror"
            )
        mirror = bool(mirror_value)
    layout_num = _number(tokens[7], int, path, line, "layoutNum") if len(tokens) > 7 else None
    return LayoutSensor(sensor_type, module_id, x, y, orientation, gain, mirror, layout_num, line)


def read_layout(path: str | Path) -> SkinLayout:
    """Parse a skinGui ``.ini``; raises ``LayoutError`` naming file, line and field."""
    from skincal.validate import read_text

    path = Path(path)
    text = read_text(path, error=LayoutError)

    header: dict[str, tuple[str, ...]] = {}
    sensors: list[LayoutSensor] = []
    duplicates: list[LayoutSensor] = []
    findings: list[Finding] = []
    seen: dict[int, LayoutSensor] = {}
    section = None
    found_sensors = False
    for number, raw in enumerate(text.splitlines(), start=1):
        tokens = raw.split()
        if not tokens or _is_comment(tokens[0]):
            continue
        if tokens[0].startswith("["):
            section = tokens[0].strip("[]")
            found_sensors = found_sensors or section == "SENSORS"
            continue
        if section is None:
            header[tokens[0]] = tuple(tokens[1:])
        elif section == "SENSORS":
            sensor = parse_sensor_row(tokens, path, number)
            first = seen.get(sensor.module_id)
            if first is not None:
                duplicates.append(sensor)
                findings.append(
                    Finding(
                        Severity.ERROR,
                        "duplicate-id",
                        f"module id {sensor.module_id} appears on lines {first.line} and "
                        f"{sensor.line}; the first row wins (as in iCubSkinGui)",
                        (sensor.module_id,),
                        str(path),
                    )
                )
                continue
            seen[sensor.module_id] = sensor
            sensors.append(sensor)
    if not found_sensors:
        raise LayoutError(
            "no [SENSORS] section: not a skinGui layout", path=path, field="[SENSORS]"
        )
    if not sensors:
        raise LayoutError("the [SENSORS] section has no sensor rows", path=path, field="[SENSORS]")
    unknown = sorted({s.sensor_type for s in sensors if s.geometry is None})
    for sensor_type in unknown:
        ids = tuple(s.module_id for s in sensors if s.sensor_type == sensor_type)
        findings.append(
            Finding(
                Severity.INFO,
                "unsupported-sensor-type",
                f"{len(ids)} sensor(s) of type '{sensor_type}' kept but not placed: "
                "skincal has no pad geometry for this type",
                ids,
                str(path),
            )
        )
    return SkinLayout(path, header, tuple(sensors), tuple(duplicates), tuple(findings))
