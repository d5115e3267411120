"""The whole-robot report: every calibrated taxel on the robot's meshes in its root frame, one
table of the parts, and links to each part's own report (one HTML file that opens offline)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from skincal.report.html import Page
from skincal.report.plotly_parts import points_trace

ERROR_SCALE_MM = 3.0  # the colour scale's top: past it a taxel is plainly off


@dataclass(frozen=True)
class PartTaxels:
    """One part's calibrated taxels in the robot's root frame: ``points_root`` (N, 3) metres,
    ``ids`` (N,) int, ``error_mm`` (N,) against the part's reference (NaN where there is
    none)."""

    part: str
    points_root: np.ndarray
    ids: np.ndarray
    error_mm: np.ndarray


@dataclass(frozen=True)
class LinkMesh:
    """A link's visual mesh in the root frame: ``vertices_root`` (V, 3) metres, ``faces``
    (F, 3) int."""

    link: str
    vertices_root: np.ndarray
    faces: np.ndarray


def robot_figure(title: str, taxels: list[PartTaxels], meshes: list[LinkMesh]):
    """Plotly figure in millimetres: the meshes in grey, each part's taxels coloured by their
    error against its reference (0 to ``ERROR_SCALE_MM``), or in one colour per part where it
    has no reference."""
    import plotly.graph_objects as go
    from plotly.colors import qualitative

    traces = []
    for mesh in meshes:
        v = mesh.vertices_root * 1e3
        traces.append(
            go.Mesh3d(
                x=v[:, 0],
                y=v[:, 1],
                z=v[:, 2],
                i=mesh.faces[:, 0],
                j=mesh.faces[:, 1],
                k=mesh.faces[:, 2],
                color="#c8c8c8",
                opacity=0.35,
                name=mesh.link,
                hoverinfo="name",
                showlegend=False,
            )
        )
    palette = qualitative.D3
    scale_shown = False
    for index, part in enumerate(taxels):
        p = part.points_root * 1e3
        checked = np.isfinite(part.error_mm).any()
        text = [
            f"{part.part} taxel {t}" + (f"<br>{e:.2f} mm off" if np.isfinite(e) else "")
            for t, e in zip(part.ids, part.error_mm, strict=True)
        ]
        marker = dict(size=2.5)
        if checked:
            marker.update(
                color=np.nan_to_num(part.error_mm, nan=0.0),
                colorscale="Turbo",
                cmin=0.0,
                cmax=ERROR_SCALE_MM,
                showscale=not scale_shown,
                colorbar=dict(title="mm off the reference"),
            )
            scale_shown = True
        else:
            marker.update(color=palette[index % len(palette)])
        traces.append(points_trace(p, part.part, text=text, **marker))
    fig = go.Figure(traces)
    fig.update_layout(
        title=title,
        scene=dict(aspectmode="data", xaxis_title="x mm", yaxis_title="y mm", zaxis_title="z mm"),
        height=850,
        legend=dict(itemsizing="constant"),
    )
    return fig


def write_robot_report(
    out: Path, title: str, rows: list[dict], taxels: list[PartTaxels], meshes: list[LinkMesh]
) -> Path:
    """Write ``out`` (an HTML file): ``rows`` one dict per part (its ``report`` key, a path
    relative to ``out``'s folder, becomes a link), then the 3D figure. Returns ``out``."""
    import html

    page = Page(title)
    total = sum(len(t.ids) for t in taxels)
    failed = [r["part"] for r in rows if r.get("status") == "failed"]
    page.paragraph(
        f"{len(rows)} parts, {total} calibrated taxels"
        + (f"; failed: {', '.join(failed)}" if failed else "; no part failed")
    )
    page.heading("Parts")
    shown = [{k: v for k, v in r.items() if k != "report"} for r in rows]
    page.table(shown)
    links = [
        f'<a href="{html.escape(r["report"])}">{html.escape(r["part"])}</a>'
        for r in rows
        if r.get("report")
    ]
    if links:
        page.parts.append("<p>Each part's own report: " + " · ".join(links) + "</p>")
    page.heading("Every taxel on the robot (root frame, zero joint angles)")
    page.figure(robot_figure(title, taxels, meshes))
    page.write(out)
    return out
