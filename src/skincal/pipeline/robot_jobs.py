"""``skincal robot``: every skin part of a robot at once."""

from __future__ import annotations

import re
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from skincal.errors import ModelError, SkincalError
from skincal.model.lint import LintReport

MANAGER = "skinManAll.ini"


@dataclass
class PartLint:
    """One part of the robot's skin as lint saw it: ``report`` (None when ``error`` says why
    the part could not be linted), the files used, and the seconds it took."""

    positions: Path
    layout: Path | None
    link: str
    report: LintReport | None
    error: str | None
    seconds: float

    @property
    def part(self) -> str:
        return self.positions.stem


def default_files() -> Path:
    """The iCub reference files (``model.urdf.find_icub_data``), for ``--files``'s default."""
    from skincal.model.urdf import find_icub_data

    found = find_icub_data()
    if found is None:
        raise ModelError(
            "no iCub files found: give --files DIR (the skinGui conf folder) or set "
            "SKINCAL_ICUB_DATA",
            field="--files",
        )
    return found


def layout_of(positions_path: Path, skin_gui: Path, module_ids: np.ndarray) -> Path | None:
    """The skinGui layout of a positions file. The layout of the same name when it has no
    triangle modules to compare (a hand's palm and fingertips); else, of the layouts of the
    same part (their name starts like the file's, a version suffix dropped), the one whose
    modules are most like the file's (Jaccard over module ids, at least one half; the same
    name first on a tie: ``left_arm.txt`` is ``left_arm_V2_7.ini``'s); else the layout of the
    same name; else None."""
    from skincal.model.layout import read_layout

    same = skin_gui / f"{positions_path.stem}.ini"
    if same.is_file() and not read_layout(same).modules:
        return same
    base = re.sub(r"_(V\d.*|mesh|nomesh)$", "", positions_path.stem)
    ids = {int(m) for m in module_ids}
    scored = []
    for candidate in skin_gui.glob(f"{base}*.ini"):
        theirs = {int(m) for m in read_layout(candidate).module_ids}
        score = len(ids & theirs) / max(len(ids | theirs), 1)
        scored.append((-score, candidate != same, len(candidate.name), candidate.name, candidate))
    best = min(scored, default=None)
    if best is not None and -best[0] >= 0.5:
        return best[-1]
    return same if same.is_file() else None


def robot_lint_job(
    files: Path,
    robot: str | None = None,
    urdf: Path | None = None,
    manager: str = MANAGER,
    use_mesh: bool = True,
) -> tuple[list[PartLint], LintReport]:
    """Lint every part that ``files/<manager>`` lists: its positions file, its layout
    (``layout_of``) and the URDF skin frames of the link the file names. A part that cannot be
    read is reported with its error, and the others go on. Returns the parts and the findings
    of the manager's list itself."""
    from skincal.model.positions import read_positions
    from skincal.model.skin_manager import read_skin_manager
    from skincal.pipeline.model_jobs import lint_files

    files = Path(files)
    if not files.is_dir():
        raise ModelError("the robot's files folder does not exist", path=files, field="--files")
    config = read_skin_manager(files / manager)
    overall = LintReport()
    overall.findings.extend(config.findings)
    parts = []
    for entry in config.positions_files:
        start = time.perf_counter()
        positions = files / entry
        layout, link, report, error = None, "", None, None
        try:
            pf = read_positions(positions)
            link = pf.name
            layout = layout_of(positions, files / "skinGui", pf.module_ids)
            report = lint_files(layout, positions, robot, urdf, link, use_mesh=use_mesh)
        except SkincalError as exc:
            error = str(exc)
        parts.append(PartLint(positions, layout, link, report, error, time.perf_counter() - start))
    return parts, overall
