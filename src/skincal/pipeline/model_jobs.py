"""Jobs on skin models: build one from the robot's files, export it, lint the files."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from skincal.errors import ModelError
from skincal.model.builders import (
    flat_model_from_layout,
    model_from_module_frames,
    model_from_positions,
    urdf_module_frames,
    with_thermal_pads,
)
from skincal.model.layout import SkinLayout, read_layout
from skincal.model.lint import LintReport, lint
from skincal.model.mirror import mirror_model, sagittal_mirror
from skincal.model.module_geometry import PADS_PER_MODULE
from skincal.model.positions import read_positions, write_positions
from skincal.model.sidecar import write_sidecar
from skincal.model.skin_model import SkinModel
from skincal.model.urdf import DEFAULT_FRAME_PATTERN, RobotDescription
from skincal.report.model_plot import plot_model

__all__ = ["ModelRequest", "build_model", "export_model", "lint_files", "plot_model"]

TAXELS_PER_BOARD = 16 * PADS_PER_MODULE  # an MTB board reads 16 modules


@dataclass(frozen=True)
class ModelRequest:
    """What the user asked for; unset sources are not used."""

    ini: Path
    robot: str | None = None
    urdf: Path | None = None
    frame_pattern: str = DEFAULT_FRAME_PATTERN  # the names of the URDF's module frames
    link: str | None = None
    positions: Path | None = None
    mirror_from: str | None = None
    mirror_ini: Path | None = None
    use_mesh: bool = True
    repair: bool = False  # URDF frames swapped against the layout: exchanged, else refused

    @property
    def needs_robot(self) -> bool:
        return self.mirror_from is not None or (self.link is not None and self.positions is None)


def load_robot(robot: str | None, urdf: Path | None) -> RobotDescription:
    return RobotDescription.load(robot=robot, urdf=urdf)


def _link_mesh(robot: RobotDescription | None, link: str | None):
    if robot is None or link is None:
        return None
    return robot.link_mesh(link)


def build_model(request: ModelRequest) -> tuple[SkinModel, SkinLayout]:
    """The model the request describes: from a positions file, mirrored from the other side,
    from URDF module frames, or flat from the layout alone (in that order of precedence)."""
    layout = read_layout(request.ini)
    robot = (
        load_robot(request.robot, request.urdf)
        if (request.needs_robot or (request.link and request.use_mesh))
        else None
    )
    if request.positions is not None:
        pf = read_positions(request.positions, request.link)
        link = request.link or pf.name
        mesh = _link_mesh(robot, link) if request.use_mesh and robot else None
        # the file's thermal pads are zero rows: put them back, as the other models have them
        return with_thermal_pads(model_from_positions(pf, layout, mesh), layout), layout
    if request.mirror_from is not None:
        if request.mirror_ini is None or request.link is None:
            raise ModelError(
                "--mirror-from needs --mirror-ini (the other side's layout) and --link",
                field="--mirror-ini",
            )
        source_layout = read_layout(request.mirror_ini)
        source = _urdf_model(source_layout, robot, request.mirror_from, request)
        robot.check_link(request.link)
        M = sagittal_mirror(robot, request.mirror_from, request.link)
        mirrored = mirror_model(source, source_layout, layout, M, request.link)
        return mirrored.with_findings(source.findings), layout
    if request.link is not None:
        return _urdf_model(layout, robot, request.link, request), layout
    return flat_model_from_layout(layout), layout


def _urdf_model(layout: SkinLayout, robot, link: str, request: ModelRequest) -> SkinModel:
    """The model of the URDF's module frames on ``link``, checked against ``layout``
    (``model.frame_repair``): a swap or cycle of modules is refused, or exchanged back with
    ``request.repair`` and said in the model's findings."""
    from skincal.model.findings import Finding, Severity
    from skincal.model.frame_repair import checked_frames

    name = f"the URDF skin frames of {robot.name} on {link}"
    frames = urdf_module_frames(robot, link, request.frame_pattern)
    frames, cycles = checked_frames(layout, frames, name, request.repair)
    model = model_from_module_frames(layout, frames, link, source=f"urdf:{robot.name}")
    return model.with_findings(
        Finding(
            Severity.WARNING,
            "repaired-frames",
            f"{name}: the frames of a {c.describe()} exchanged to agree with the layout (--repair)",
            c.modules,
            name,
        )
        for c in cycles
    )


def default_rows(model: SkinModel, layout: SkinLayout) -> int:
    """Rows of the positions file: one block of 192 per board named in ``cardid``, enough for
    every module id."""
    needed = (int(model.module_ids.max()) + 1) * PADS_PER_MODULE
    boards = len(layout.header.get("cardid", ()))
    rows = max(boards * TAXELS_PER_BOARD, needed)
    return -(-rows // TAXELS_PER_BOARD) * TAXELS_PER_BOARD


def export_model(
    model: SkinModel,
    layout: SkinLayout,
    out: Path,
    rows: int | None = None,
    protect: tuple[Path, ...] = (),
) -> tuple[Path, Path]:
    """Write the positions file and its sidecar; never overwrites an input in ``protect``."""
    out = Path(out)
    for guarded in protect:
        if guarded is not None and out.exists() and out.resolve() == Path(guarded).resolve():
            raise ModelError("refusing to overwrite an input file", path=out, field="--out")
    # Thermal pads stay in the model: they give taxel2Repr its -2 entries (their rows are zero).
    from skincal.fileio import published_together

    positions = model.to_positions_file(rows or default_rows(model, layout))
    with published_together(out.parent):  # a positions file and its sidecar: both or neither
        text_path = write_positions(positions, out, protect=protect)
        side = write_sidecar(model, out, protect=protect)
    return text_path, side


def lint_files(
    ini: Path | None = None,
    positions: Path | None = None,
    robot: str | None = None,
    urdf: Path | None = None,
    link: str | None = None,
    frame_pattern: str = DEFAULT_FRAME_PATTERN,
    use_mesh: bool = True,
) -> LintReport:
    """Lint any combination of layout, positions file and URDF frames (on ``link``)."""
    if ini is None and positions is None and link is None:
        raise ModelError("nothing to lint: give --ini, --positions and/or --link", field="--ini")
    layout = read_layout(ini) if ini is not None else None
    pf = read_positions(positions) if positions is not None else None
    frames = None
    mesh = None
    description = None
    if robot is not None or urdf is not None or link is not None:
        description = load_robot(robot, urdf)
        link = link or (pf.name if pf is not None else None)
        if link is None:
            raise ModelError(
                "--robot/--urdf needs --link (or a positions file naming it)", field="--link"
            )
        named = description.skin_frames(link, frame_pattern)
        frames = {m: T for m, (_, T) in named.items()} or None
        if pf is not None and pf.name != link:
            raise ModelError(
                f"the positions file is in frame '{pf.name}', not in '{link}'",
                path=positions,
                field="name",
            )
        if use_mesh:
            mesh = description.link_mesh(link)
    return lint(
        layout,
        pf,
        frames=frames,
        mesh=mesh,
        frames_name=f"URDF frames ({description.name})" if description else "URDF frames",
    )
