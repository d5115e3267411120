"""Per-pad columns tagged with the frame they are expressed in, with their helpers written once.

A record is a frozen dataclass whose first field is ``frame`` (the frame's name, as in
docs/conventions.md: ``cam0``, ``ref``, a link's name) and whose other fields are arrays with
one row per pad. ``POINTS`` names its columns of positions (metres, moved by a transform),
``DIRECTIONS`` its columns of unit vectors (turned only); every other column rides along.
``transformed(T_target_source, source, target)`` refuses a record that is not in ``source``,
as pytransform3d's transform manager refuses a transform between frames it does not link.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from typing import ClassVar, TypeVar

import numpy as np

R = TypeVar("R", bound="FramedRecord")


class FrameMismatchError(ValueError):
    """A record was used as if it were in another frame than the one it carries."""


@dataclass(frozen=True)
class FramedRecord:
    """Rows of per-pad columns in one frame (module docstring)."""

    frame: str

    POINTS: ClassVar[tuple[str, ...]] = ("points",)
    DIRECTIONS: ClassVar[tuple[str, ...]] = ("normals",)
    NOT_ROWS: ClassVar[tuple[str, ...]] = ()  # array fields that are not one row per pad
    LENGTHS: ClassVar[tuple[str, ...]] = ()  # columns of distances, metres (``scaled``)

    @classmethod
    def _columns(cls) -> list[str]:
        return [f.name for f in fields(cls) if f.name != "frame" and f.name not in cls.NOT_ROWS]

    def __len__(self) -> int:
        return len(getattr(self, self.POINTS[0]))

    def select(self: R, rows: np.ndarray) -> R:
        """The rows ``rows`` ((N,) bool mask or (K,) int indices), in the same frame."""
        return replace(self, **{c: getattr(self, c)[rows] for c in self._columns()})

    def transformed(self: R, T_target_source: np.ndarray, source: str, target: str) -> R:
        """The same rows in frame ``target``: positions mapped by the (4, 4)
        ``T_target_source``, directions turned by its rotation. The record must be in
        ``source``."""
        if self.frame != source:
            raise FrameMismatchError(
                f"a record in frame '{self.frame}' was given a transform from '{source}'"
            )
        R_ts, t_ts = T_target_source[:3, :3], T_target_source[:3, 3]
        moved = {c: getattr(self, c) @ R_ts.T + t_ts for c in self.POINTS}
        moved.update({c: getattr(self, c) @ R_ts.T for c in self.DIRECTIONS})
        return replace(self, frame=target, **moved)

    def scaled(self: R, factor: float) -> R:
        """The same rows ``factor`` times further from the frame's origin (a similarity
        about it: the correction of a depth scale error in a camera's frame); directions
        unchanged. ``LENGTHS`` columns (distances, metres) scale with them."""
        moved = {c: getattr(self, c) * factor for c in (*self.POINTS, *self.LENGTHS)}
        return replace(self, **moved)

    @classmethod
    def concatenate(cls: type[R], parts: list[R], frame: str) -> R:
        """One record of the rows of ``parts``, which must all be in ``frame`` (an empty
        list: ``cls.empty(frame)``)."""
        strangers = sorted({p.frame for p in parts} - {frame})
        if strangers:
            raise FrameMismatchError(
                f"cannot join records in frame(s) {strangers} to one in '{frame}'"
            )
        parts = [p for p in parts if len(p)]
        if not parts:
            return cls.empty(frame)
        return replace(
            parts[0], **{c: np.concatenate([getattr(p, c) for p in parts]) for c in cls._columns()}
        )

    @classmethod
    def empty(cls: type[R], frame: str) -> R:
        raise NotImplementedError(f"{cls.__name__} must say what an empty record holds")
