"""Parts the twin can render: a skin model, the shell it lies on, and what is around it.

Named parts: the four leg parts and ``right_foot`` (CAD-based positions files on their links'
meshes), the forearms (the URDF's module frames ``l/r_forearm_skin_N`` on the forearm links'
meshes), ``torso`` (an older file not on its link's mesh: rendered on a surface built through
its modules), and ``demo`` (the project's own layout on a cylinder, needing nothing from
../shared). Any other part: a positions file or URDF frames plus its
``.ini`` on a link.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from skincal.errors import SkincalError
from skincal.model.builders import model_from_urdf, rigid_model_from_positions
from skincal.model.demo import DEMO_FRAME, DEMO_RADIUS_M, demo_layout, demo_module_frames
from skincal.model.layout import SkinLayout, read_layout
from skincal.model.positions import read_positions
from skincal.model.skin_model import SkinModel
from skincal.model.urdf import RobotDescription, adjacent_links, find_icub_data

ON_MESH_TOLERANCE_M = 15e-3  # median distance of a positions file's taxels to the link mesh
INSIDE_M = 2e-3  # taxels deeper than this inside the mesh sit under a cover: render on a hull


@dataclass(frozen=True)
class PartSpec:
    name: str
    ini: str | None
    positions: str | None  # None: the module frames of the URDF's link
    link: str
    surface: str  # "link-mesh", "hull" or "cylinder"


PARTS: dict[str, PartSpec] = {
    p.name: p
    for p in (
        PartSpec(
            "right_leg_lower",
            "right_leg_lower.ini",
            "right_leg_lower.txt",
            "r_lower_leg",
            "link-mesh",
        ),
        PartSpec(
            "left_leg_lower", "left_leg_lower.ini", "left_leg_lower.txt", "l_lower_leg", "link-mesh"
        ),
        PartSpec(
            "right_leg_upper",
            "right_leg_upper.ini",
            "right_leg_upper.txt",
            "r_upper_leg",
            "link-mesh",
        ),
        PartSpec(
            "left_leg_upper", "left_leg_upper.ini", "left_leg_upper.txt", "l_upper_leg", "link-mesh"
        ),
        PartSpec("right_foot", "right_foot.ini", "right_foot.txt", "r_foot", "link-mesh"),
        PartSpec("torso", "torso.ini", "torso.txt", "chest", "hull"),
        # Not the *_forearm_V2.txt files: 12 of their 24 modules are collapsed onto one point
        # and 10 are mirrored (skincal lint), and a surface built through those rows bulges
        # out over the modules. The URDF's frames put every module on the forearm's CAD mesh.
        PartSpec("right_forearm", "right_forearm_V2.ini", None, "r_forearm", "link-mesh"),
        PartSpec("left_forearm", "left_forearm_V2.ini", None, "l_forearm", "link-mesh"),
        # The upper arm: left_arm.txt (the V2.7 layout's modules) lies on the link's CAD mesh;
        # right_arm.txt and both *_arm_mesh.txt lie 28-39 mm off their link's mesh (lint).
        PartSpec("left_upper_arm", "left_arm_V2_7.ini", "left_arm.txt", "l_upper_arm", "link-mesh"),
        PartSpec("demo", None, None, DEMO_FRAME, "cylinder"),
    )
}


@dataclass
class TwinPart:
    """``model``: the truth (rigid modules, link frame); ``shell``: trimesh the skin lies on;
    ``context``: [(trimesh, rgb)] neighbouring links, in the link frame."""

    name: str
    link: str
    layout: SkinLayout
    model: SkinModel
    shell: object
    shell_rgb: np.ndarray
    context: list = field(default_factory=list)


def _hull_shell(model: SkinModel):
    """A closed surface under the modules: the hull of the taxels pushed 1.5 mm and 30 mm
    inward along their normals."""
    import trimesh

    points = np.vstack(
        [model.positions - 1.5e-3 * model.normals, model.positions - 30e-3 * model.normals]
    )
    return trimesh.convex.convex_hull(points)


def _cylinder_shell(radius: float, model: SkinModel):
    import trimesh

    y = model.positions[:, 1]
    length = np.ptp(y) + 0.06
    shell = trimesh.creation.cylinder(radius=radius - 0.3e-3, height=length, sections=256)
    # trimesh's cylinder runs along z; the demo shell runs along y
    shell.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
    shell.apply_translation([0.0, (y.max() + y.min()) / 2, 0.0])
    return shell


def _robot_rgb(robot: RobotDescription, link: str) -> np.ndarray:
    for visual in robot._urdf.link_map[link].visuals:
        material = visual.material
        if material is not None and material.color is not None:
            return np.asarray(material.color.rgba[:3], dtype=float)
    return np.array([0.25, 0.25, 0.27])


def _demo_part() -> TwinPart:
    """The demo part: the project's own layout on a cylinder."""
    layout = demo_layout()
    from skincal.model.builders import model_from_module_poses

    poses = {m: T for m, T in demo_module_frames(layout).items()}
    # demo frames have x along the layout's x; turn each to its pads' own x axis
    for sensor in layout.modules:
        a = np.radians(sensor.orientation_deg)
        R = poses[sensor.module_id][:3, :3].copy()
        poses[sensor.module_id][:3, 0] = R @ [np.cos(a), np.sin(a), 0]
        poses[sensor.module_id][:3, 1] = R @ [-np.sin(a), np.cos(a), 0]
    model = model_from_module_poses(layout, poses, DEMO_FRAME, "demo shell")
    return TwinPart(
        "demo",
        DEMO_FRAME,
        layout,
        model,
        _cylinder_shell(DEMO_RADIUS_M, model),
        np.array([0.16, 0.16, 0.18]),
    )


def _part_sources(
    name: str,
    custom: bool,
    data_dir: Path | None,
    ini: Path | None,
    positions: Path | None,
    link: str | None,
    model_source: str | None,
) -> tuple[Path, Path | None, str, str]:
    """(ini, positions or None, link, surface) of a named part (from the iCub reference
    files) or of a custom one (checked for what it needs)."""
    spec = PARTS.get(name) if not custom else None
    if spec is not None:
        data_dir = data_dir or find_icub_data()
        if data_dir is None:
            raise SkincalError(
                f"part '{name}' needs the iCub reference files: set SKINCAL_ICUB_DATA",
                field="--part",
            )
        ini = Path(data_dir) / "skinGui" / spec.ini
        if spec.positions is not None:
            positions = Path(data_dir) / "positions" / spec.positions
        link = link or spec.link
        surface = spec.surface
    else:
        if link is None:
            raise SkincalError("a custom part needs --link", field="--link")
        if positions is None and model_source != "urdf":
            raise SkincalError("give --positions FILE or --model urdf", field="--positions")
        surface = "link-mesh"
    return ini, positions, link, surface


def _positions_on_mesh(positions: Path, link: str, layout: SkinLayout, shell):
    """The rigid model of a positions file on the link's mesh ``shell``, and the median depth
    (metres, positive inside) of its taxels in the mesh; refused when far from it."""
    pf = read_positions(positions, link)
    used = pf.positions[pf.used_rows]
    # trimesh: positive inside the mesh
    depth = np.median(shell.nearest.signed_distance(used[:: max(1, len(used) // 200)]))
    if abs(depth) > ON_MESH_TOLERANCE_M:
        raise SkincalError(
            f"the taxels lie {abs(depth) * 1e3:.0f} mm (median) from the mesh of link "
            f"'{link}': the file is not in that link's frame",
            path=positions,
            field="name",
        )
    return rigid_model_from_positions(pf, layout, shell), depth


def _context_meshes(robot: RobotDescription, link: str) -> list:
    """[(trimesh, rgb)] of the links next to ``link``, in ``link``'s frame."""
    context = []
    T_root_link = robot.T_root_link(link)
    for other in adjacent_links(robot, link):
        try:
            mesh = robot.link_mesh(other)
        except SkincalError:
            continue
        mesh.apply_transform(np.linalg.inv(T_root_link) @ robot.T_root_link(other))
        context.append((mesh, _robot_rgb(robot, other)))
    return context


def load_part(
    name: str,
    robot: RobotDescription | None = None,
    data_dir: Path | None = None,
    ini: Path | None = None,
    positions: Path | None = None,
    link: str | None = None,
    model_source: str | None = None,
) -> TwinPart:
    """A named part, or a custom one from ``ini`` plus ``positions`` or ``model_source="urdf"``."""
    custom = ini is not None
    if not custom and name not in PARTS:
        raise SkincalError(
            f"unknown part '{name}'; named parts: {', '.join(PARTS)} "
            "(or give --ini with --positions or --model urdf)",
            field="--part",
        )
    if not custom and PARTS[name].surface == "cylinder":
        return _demo_part()
    ini, positions, link, surface = _part_sources(
        name, custom, data_dir, ini, positions, link, model_source
    )
    layout = read_layout(ini)
    robot = robot or RobotDescription.load()
    if surface == "hull":
        pf = read_positions(positions, link)
        model = rigid_model_from_positions(pf, layout)
        shell = _hull_shell(model)
        rgb = np.array([0.22, 0.22, 0.24])
        return TwinPart(name, link, layout, model, shell, rgb)
    robot.check_link(link)
    shell = robot.link_mesh(link)
    if positions is not None:
        model, depth = _positions_on_mesh(positions, link, layout, shell)
        if depth > INSIDE_M:
            # The modules sit under a cover of the CAD mesh (the sole): calibrating them means
            # taking the cover off, so the twin shows them on a surface of their own.
            return TwinPart(name, link, layout, model, _hull_shell(model), _robot_rgb(robot, link))
    else:
        model = model_from_urdf(layout, robot, link)
    context = _context_meshes(robot, link)
    return TwinPart(name, link, layout, model, shell, _robot_rgb(robot, link), context)
