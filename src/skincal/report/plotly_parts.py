"""Plotly traces shared by the reports: points and line segments in millimetres."""

from __future__ import annotations

import numpy as np


def points_trace(points_mm: np.ndarray, name: str, **marker):
    """Scatter3d markers at ``points_mm`` (N, 3); ``marker`` keys go to plotly's marker."""
    import plotly.graph_objects as go

    text = marker.pop("text", None)
    return go.Scatter3d(
        x=points_mm[:, 0],
        y=points_mm[:, 1],
        z=points_mm[:, 2],
        mode="markers",
        marker=marker,
        text=text,
        hoverinfo="text" if text is not None else None,
        name=name,
    )


def segments_trace(starts_mm: np.ndarray, ends_mm: np.ndarray, name: str, color: str = "#777"):
    """One Scatter3d of line segments start -> end, (N, 3) each (NaN rows break the line)."""
    import plotly.graph_objects as go

    segments = np.full((len(starts_mm) * 3, 3), np.nan)
    segments[0::3], segments[1::3] = starts_mm, ends_mm
    return go.Scatter3d(
        x=segments[:, 0],
        y=segments[:, 1],
        z=segments[:, 2],
        mode="lines",
        line=dict(color=color, width=1),
        name=name,
    )
