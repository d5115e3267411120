"""Plots of a skin model: the 2D layout (outlines, module and taxel ids) and the 3D model."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from skincal.fileio import atomic_write_bytes, atomic_write_text
from skincal.model.layout import SkinLayout
from skincal.model.module_geometry import placed_offsets
from skincal.model.skin_model import SkinModel
from skincal.report.plotly_parts import segments_trace

TAXEL_COLOUR = "#2a7f3f"
THERMAL_COLOUR = "#d08a1c"


def draw_layout(ax, layout: SkinLayout, taxel_ids: bool = True) -> None:
    """Module outlines, pads and ids of ``layout`` on a matplotlib axis, in GUI units."""
    from matplotlib.patches import Circle, Polygon

    for sensor in layout.modules:
        geometry = sensor.geometry
        outline = (
            placed_offsets(geometry.outline_gui, sensor.orientation_deg, sensor.mirror) + sensor.xy
        )
        ax.add_patch(
            Polygon(
                outline,
                closed=True,
                fill=True,
                facecolor="#e8f3ea",
                edgecolor="#3c6e47",
                linewidth=0.8,
            )
        )
        pads = sensor.pads_gui()
        for pad, (x, y) in enumerate(pads):
            thermal = pad in geometry.thermal_pads
            ax.add_patch(
                Circle(
                    (x, y),
                    geometry.radii_gui[pad],
                    color=THERMAL_COLOUR if thermal else TAXEL_COLOUR,
                    alpha=0.8,
                )
            )
            if taxel_ids and not thermal:
                ax.text(
                    x,
                    y,
                    str(sensor.module_id * 12 + pad),
                    fontsize=3.2,
                    ha="center",
                    va="center",
                    color="white",
                )
        ax.text(
            *sensor.xy,
            str(sensor.module_id),
            fontsize=7,
            ha="center",
            va="center",
            color="black",
            fontweight="bold",
            bbox=dict(boxstyle="round,pad=0.1", fc="white", ec="none", alpha=0.7),
        )
    centres = (
        np.vstack([s.pads_gui() for s in layout.modules]) if layout.modules else np.zeros((1, 2))
    )
    margin = 20
    ax.set_xlim(centres[:, 0].min() - margin, centres[:, 0].max() + margin)
    ax.set_ylim(centres[:, 1].min() - margin, centres[:, 1].max() + margin)
    ax.set_aspect("equal")
    ax.set_xlabel("X (GUI units ~ mm)")
    ax.set_ylabel("Y (GUI units ~ mm)")


def draw_model_3d(ax, model: SkinModel, normal_length_m: float = 0.006) -> None:
    """Taxels (green), thermal pads (orange) and outward normals, in millimetres."""
    p = model.positions * 1e3
    taxel = ~model.thermal
    ax.scatter(*p[taxel].T, s=4, c=TAXEL_COLOUR, depthshade=False)
    ax.scatter(*p[model.thermal].T, s=2, c=THERMAL_COLOUR, depthshade=False)
    centres = {m: pl.T_frame_module for m, pl in model.placements.items()}
    for module, T in centres.items():
        c = T[:3, 3] * 1e3
        n = T[:3, 2] * normal_length_m * 1e3
        ax.plot([c[0], c[0] + n[0]], [c[1], c[1] + n[1]], [c[2], c[2] + n[2]], color="#555", lw=0.6)
        ax.text(*(c + n), str(module), fontsize=5)
    span = np.ptp(p, axis=0).max() / 2 if len(p) else 1.0
    mid = (p.max(axis=0) + p.min(axis=0)) / 2 if len(p) else np.zeros(3)
    ax.set_xlim(mid[0] - span, mid[0] + span)
    ax.set_ylim(mid[1] - span, mid[1] + span)
    ax.set_zlim(mid[2] - span, mid[2] + span)
    ax.set_xlabel("x mm")
    ax.set_ylabel("y mm")
    ax.set_zlabel("z mm")


def plot_model_png(model: SkinModel, layout: SkinLayout, out: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    three_d = model.frame != "layout"
    fig = plt.figure(figsize=(13 if three_d else 8, 6.5), dpi=160)
    ax = fig.add_subplot(1, 2 if three_d else 1, 1)
    draw_layout(ax, layout)
    ax.set_title(f"{layout.path.name}: {len(layout.modules)} modules")
    if three_d:
        ax3 = fig.add_subplot(1, 2, 2, projection="3d")
        draw_model_3d(ax3, model)
        ax3.set_title(f"3D model in {model.frame}")
    import io

    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format=out.suffix.lstrip(".") or "png")
    plt.close(fig)
    return atomic_write_bytes(out, buffer.getvalue())


def plot_model_html(model: SkinModel, out: Path) -> Path:
    import plotly.graph_objects as go

    p = model.positions * 1e3
    taxel = ~model.thermal
    text = [
        f"taxel {t} (module {m}, pad {k})<br>{model.sources[i]}"
        for i, (t, m, k) in enumerate(
            zip(model.taxel_ids, model.module_ids, model.pads, strict=False)
        )
    ]
    text = np.array(text)
    traces = [
        go.Scatter3d(
            x=p[taxel, 0],
            y=p[taxel, 1],
            z=p[taxel, 2],
            mode="markers",
            marker=dict(size=3, color=TAXEL_COLOUR),
            text=text[taxel],
            hoverinfo="text",
            name="taxels",
        ),
        go.Scatter3d(
            x=p[model.thermal, 0],
            y=p[model.thermal, 1],
            z=p[model.thermal, 2],
            mode="markers",
            marker=dict(size=2, color=THERMAL_COLOUR),
            text=text[model.thermal],
            hoverinfo="text",
            name="thermal pads",
        ),
    ]
    traces.append(segments_trace(p[taxel], p[taxel] + model.normals[taxel] * 4.0, "normals (4 mm)"))
    fig = go.Figure(traces)
    fig.update_layout(
        title=f"{model.part} in {model.frame} (mm)",
        scene=dict(aspectmode="data", xaxis_title="x mm", yaxis_title="y mm", zaxis_title="z mm"),
    )
    # inline plotly.js so the page opens offline
    atomic_write_text(out, fig.to_html(include_plotlyjs=True, full_html=True))
    return out


def plot_model(model: SkinModel, layout: SkinLayout, out: str | Path) -> Path:
    """PNG (layout + 3D) or self-contained HTML (3D), chosen by ``out``'s suffix."""
    out = Path(out)
    if out.suffix.lower() == ".html":
        return plot_model_html(model, out)
    return plot_model_png(model, layout, out)
