"""URDF access: skin module frames and link meshes, from an icub-models robot name or any URDF.

Module frames are fixed frames named like ``r_lower_leg_skin_12`` whose parent chain reaches the
requested link; they are returned as ``T_link_module`` (4, 4), metres. ``--link`` names the link
frame the results are expressed in; the frames need not hang directly on it (e.g.
``r_sole_skin_N`` hang on ``r_foot``).
"""

from __future__ import annotations

import re
import warnings
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np

from skincal.errors import RobotModelError

# what yourdfpy (and lxml below it) raises on a malformed URDF, found by fuzzing: a bad number
# is a ValueError, a missing element or attribute an AttributeError, KeyError or TypeError,
# broken XML an lxml syntax error (a SyntaxError)
URDF_ERRORS = (ValueError, AttributeError, KeyError, TypeError, IndexError, SyntaxError, OSError)

DEFAULT_ROBOT = "iCubGazeboV2_7"
DEFAULT_FRAME_PATTERN = r"^(?P<prefix>.+)_skin_(?P<module>\d+)$"


def icub_urdf_path(robot: str) -> Path:
    """Path of the URDF of ``robot`` from the icub-models package."""
    try:
        import icub_models
    except ImportError as exc:  # pragma: no cover - declared dependency
        raise RobotModelError("icub-models is not installed (pip install icub-models)") from exc
    names = sorted(icub_models.get_robot_names())
    if robot not in names:
        raise RobotModelError(
            f"unknown robot '{robot}'; icub-models has: {', '.join(names)}", field="--robot"
        )
    return Path(icub_models.get_model_file(robot))


def _package_handler(urdf_path: Path):
    """Resolve ``package://NAME/rest`` against the folders above the URDF and icub-models' share."""
    import yourdfpy

    roots = [p for p in urdf_path.resolve().parents]
    try:
        import icub_models

        roots.append(Path(icub_models.get_models_path()).parent.parent)
    except ImportError:  # pragma: no cover
        pass

    def handler(fname: str) -> str:
        match = re.match(r"package://([^/]+)/(.*)", fname)
        if match:
            package, rest = match.groups()
            for root in roots:
                for candidate in (root / package / rest, root / rest):
                    if candidate.exists():
                        return str(candidate)
        return yourdfpy.filename_handler_magic(fname, dir=str(urdf_path.parent))

    return handler


@dataclass
class RobotDescription:
    """A parsed URDF with helpers for skin frames and link meshes."""

    urdf_path: Path

    @classmethod
    def load(cls, robot: str | None = None, urdf: str | Path | None = None) -> RobotDescription:
        """From ``urdf`` (a path) if given, else from the icub-models ``robot`` name."""
        if urdf is not None:
            path = Path(urdf)
            if not path.is_file():
                raise RobotModelError("URDF file not found", path=path, field="--urdf")
        else:
            path = icub_urdf_path(robot or DEFAULT_ROBOT)
        description = cls(path)
        description.parse()  # now, so that errors surface at load time
        return description

    def parse(self) -> None:
        """Parse the URDF (done lazily otherwise); raises ``RobotModelError`` when malformed."""
        self._urdf  # noqa: B018 - the cached property does the work

    @cached_property
    def _urdf(self):
        import yourdfpy

        # yourdfpy computes with whatever numbers the file holds (an origin of 1e400 overflows);
        # _parent_of and T_root_link refuse the non-finite transforms that result, by name
        with np.errstate(all="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            return self._load_urdf(yourdfpy)

    def _load_urdf(self, yourdfpy):
        try:
            return yourdfpy.URDF.load(
                str(self.urdf_path),
                build_scene_graph=True,
                load_meshes=False,
                load_collision_meshes=False,
                filename_handler=_package_handler(self.urdf_path),
            )
        except URDF_ERRORS as exc:
            raise RobotModelError(f"cannot parse URDF: {exc}", path=self.urdf_path) from None

    @property
    def name(self) -> str:
        return self._urdf.robot.name

    @cached_property
    def link_names(self) -> list[str]:
        return [link.name for link in self._urdf.robot.links]

    @cached_property
    def _parent_of(self) -> dict[str, tuple[str, np.ndarray]]:
        """child link -> (parent link, T_parent_child at the joint's zero position); a joint
        origin that is not a finite rigid transform is a ``RobotModelError`` naming it."""
        from skincal.validate import check_rigid

        parents = {}
        for joint in self._urdf.robot.joints:
            T = np.eye(4) if joint.origin is None else np.asarray(joint.origin, dtype=float)
            T = check_rigid(
                T.tolist(),
                path=self.urdf_path,
                field=f"joint '{joint.name}' origin",
                error=RobotModelError,
            )
            parents[joint.child] = (joint.parent, T, joint.type)
        return parents

    def check_link(self, link: str) -> None:
        if link not in self.link_names:
            close = [n for n in self.link_names if link.split("_")[-1] in n][:8]
            hint = f"; links with similar names: {', '.join(close)}" if close else ""
            raise RobotModelError(
                f"link '{link}' is not in robot '{self.name}'{hint}",
                path=self.urdf_path,
                field="--link",
            )

    def T_link_frame_fixed(self, link: str, frame: str) -> np.ndarray | None:
        """``T_link_frame`` (4, 4) if ``frame`` hangs below ``link`` through fixed joints only."""
        T = np.eye(4)
        current = frame
        while current != link:
            entry = self._parent_of.get(current)
            if entry is None:
                return None
            parent, T_parent_child, joint_type = entry
            if joint_type != "fixed":
                return None
            T = T_parent_child @ T
            current = parent
        return T

    def T_root_link(self, link: str) -> np.ndarray:
        """``T_root_link`` (4, 4) at the zero joint configuration."""
        from skincal.validate import check_rigid

        self.check_link(link)
        T = np.asarray(self._urdf.get_transform(link, self._urdf.base_link), dtype=float)
        return check_rigid(T.tolist(), path=self.urdf_path, field=link, error=RobotModelError)

    def skin_frames(
        self, link: str, pattern: str = DEFAULT_FRAME_PATTERN
    ) -> dict[int, tuple[str, np.ndarray]]:
        """Module id -> (frame name, ``T_link_module`` (4, 4)) of skin frames fixed to ``link``.

        ``pattern`` is a regular expression with a named group ``module`` (the module id).
        An empty dict means the URDF has no skin frames on that link.
        """
        self.check_link(link)
        regex = re.compile(pattern)
        frames: dict[int, tuple[str, np.ndarray]] = {}
        for name in self.link_names:
            match = regex.match(name)
            if not match or name == link:
                continue
            T = self.T_link_frame_fixed(link, name)
            if T is None:
                continue
            frames[int(match.group("module"))] = (name, T)
        return dict(sorted(frames.items()))

    def links_with_skin_frames(self, pattern: str = DEFAULT_FRAME_PATTERN) -> dict[str, int]:
        """Link name -> number of skin frames whose joint hangs directly on it (for hints)."""
        regex = re.compile(pattern)
        counts: dict[str, int] = {}
        for name in self.link_names:
            if regex.match(name) and name in self._parent_of:
                parent = self._parent_of[name][0]
                counts[parent] = counts.get(parent, 0) + 1
        return counts

    def link_mesh(self, link: str):
        """The visual mesh(es) of ``link`` as one ``trimesh.Trimesh`` in the link frame (metres)."""
        import trimesh

        self.check_link(link)
        link_obj = self._urdf.link_map[link]
        handler = _package_handler(self.urdf_path)
        meshes = []
        for visual in link_obj.visuals:
            geometry = visual.geometry
            if geometry is None or geometry.mesh is None:
                continue
            filename = handler(geometry.mesh.filename)
            if not Path(filename).is_file():
                raise RobotModelError(
                    f"mesh of link '{link}' not found: {geometry.mesh.filename}",
                    path=self.urdf_path,
                )
            mesh = trimesh.load(filename, force="mesh")
            scale = geometry.mesh.scale
            if scale is not None:
                mesh.apply_scale(np.broadcast_to(np.asarray(scale, dtype=float), (3,)))
            T_link_visual = np.eye(4) if visual.origin is None else np.asarray(visual.origin)
            mesh.apply_transform(T_link_visual)
            meshes.append(mesh)
        if not meshes:
            raise RobotModelError(f"link '{link}' has no visual mesh", path=self.urdf_path)
        return meshes[0] if len(meshes) == 1 else trimesh.util.concatenate(meshes)


def adjacent_links(robot: RobotDescription, link: str) -> list[str]:
    """Links joined to ``link`` by one joint (its parent and children), skipping frames
    without visual meshes (skin frames, sensors)."""
    robot.check_link(link)
    names = set()
    for joint in robot._urdf.robot.joints:
        if joint.parent == link:
            names.add(joint.child)
        elif joint.child == link:
            names.add(joint.parent)
    return sorted(n for n in names if robot._urdf.link_map[n].visuals)


def find_icub_data() -> Path | None:
    """The iCub reference files: ``SKINCAL_ICUB_DATA``, else ``../shared/data/icub`` from the
    working folder or from the repository this package is installed from."""
    import os

    candidates = []
    if os.environ.get("SKINCAL_ICUB_DATA"):
        candidates.append(Path(os.environ["SKINCAL_ICUB_DATA"]))
    candidates.append(Path.cwd().parent / "shared" / "data" / "icub")
    candidates += [p / "shared" / "data" / "icub" for p in Path(__file__).resolve().parents]
    for candidate in candidates:
        if (candidate / "skinGui").is_dir():
            return candidate
    return None
