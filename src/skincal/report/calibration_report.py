"""The report folder of a calibration: ``report.html`` (self-contained: the taxels in 3D, each
view with its detections and module ids, histograms, the module table, timings), the same
figures as PNG for papers, and the numbers (``summary.json``, ``modules.csv``)."""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np

from skincal.fileio import atomic_write_bytes, atomic_write_text
from skincal.model.skin_model import SkinModel
from skincal.report.html import Page
from skincal.report.plotly_parts import points_trace, segments_trace
from skincal.report.tables import rows_csv
from skincal.result import Calibration


def _png(path: Path, fig) -> bytes:
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110, bbox_inches="tight")
    atomic_write_bytes(path, buffer.getvalue())
    return buffer.getvalue()


def view_overlay(color: np.ndarray, detections, uv_modules, module_ids) -> np.ndarray:
    """BGR image: detections (green taxels, orange thermal pads) and module ids at the
    projected module centres ``uv_modules`` (M, 2)."""
    import cv2

    image = np.ascontiguousarray(color[:, :, ::-1].copy())
    for (u, v), kind in zip(detections.uv, detections.kind, strict=True):
        colour = (60, 255, 60) if kind == "taxel" else (0, 140, 255)
        centre = (int(round(u * 4)), int(round(v * 4)))
        cv2.circle(image, centre, 12 if kind == "taxel" else 8, colour, 1, cv2.LINE_AA, shift=2)
    for (u, v), module in zip(uv_modules, module_ids, strict=True):
        org = (int(u) - 8, int(v) + 5)
        cv2.putText(image, str(module), org, cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 3)
        cv2.putText(image, str(module), org, cv2.FONT_HERSHEY_SIMPLEX, 0.45, (255, 255, 255), 1)
    return image


def prior_distances(model: SkinModel, prior: SkinModel | None) -> np.ndarray:
    """(N,) distance of every taxel of ``model`` to the same id in ``prior`` (NaN: none)."""
    out = np.full(len(model.taxel_ids), np.nan)
    if prior is None:
        return out
    row_of = {int(t): i for i, t in enumerate(prior.taxel_ids)}
    for i, t in enumerate(model.taxel_ids):
        j = row_of.get(int(t))
        if j is not None:
            out[i] = np.linalg.norm(model.positions[i] - prior.positions[j])
    return out


def figure_3d(model: SkinModel, prior: SkinModel | None, distance: np.ndarray):
    """Plotly figure: calibrated taxels (coloured by distance to the prior when there is one)
    with their normals, and the prior."""
    import plotly.graph_objects as go

    taxels = ~model.thermal
    p = model.positions[taxels] * 1e3
    d = distance[taxels] * 1e3
    text = [
        f"taxel {t} (module {m})<br>{s}<br>views {v}"
        + (f"<br>{x:.2f} mm from prior" if np.isfinite(x) else "")
        for t, m, s, v, x in zip(
            model.taxel_ids[taxels],
            model.module_ids[taxels],
            model.sources[taxels],
            model.n_views[taxels] if model.n_views is not None else np.zeros(taxels.sum(), int),
            d,
            strict=True,
        )
    ]
    colour = np.nan_to_num(d, nan=0.0) if prior is not None else "#2a7f3f"
    traces = [
        go.Scatter3d(
            x=p[:, 0],
            y=p[:, 1],
            z=p[:, 2],
            mode="markers",
            marker=dict(
                size=3,
                color=colour,
                colorscale="Viridis",
                showscale=prior is not None,
                colorbar=dict(title="mm to prior") if prior is not None else None,
            ),
            text=text,
            hoverinfo="text",
            name="calibrated taxels",
        )
    ]
    traces.append(segments_trace(p, p + model.normals[taxels] * 4.0, "normals (4 mm)"))
    if prior is not None:
        q = prior.positions[~prior.thermal] * 1e3
        traces.append(points_trace(q, "prior", size=2, color="#d62728", opacity=0.5))
    fig = go.Figure(traces)
    fig.update_layout(
        title=f"{model.part} calibrated in {model.frame} (mm)",
        scene=dict(aspectmode="data", xaxis_title="x mm", yaxis_title="y mm", zaxis_title="z mm"),
        height=700,
    )
    return fig


def _module_centres_ref(calibration: Calibration) -> tuple[list, np.ndarray]:
    """The model's placements sorted by module id, and their centres (M, 3) metres in the
    capture's reference frame (through the anchor's ``T_link_ref``)."""
    model = calibration.model
    T_ref_link = np.linalg.inv(calibration.anchor.T_link_ref)
    placements = sorted(model.placements.items())
    centres_link = np.array([p.T_frame_module[:3, 3] for _, p in placements]).reshape(-1, 3)
    centres_ref = centres_link @ T_ref_link[:3, :3].T + T_ref_link[:3, 3]
    return placements, centres_ref


def _write_view_overlays(
    calibration: Calibration, capture, out: Path
) -> tuple[list[Path], list[tuple[bytes, str]]]:
    """``views/NNNNNN.png``: each view with its detections and the ids of the modules in front
    of its camera. Returns the paths written and the page's half-size JPEGs with captions."""
    import cv2

    written = []
    view_pngs: list[tuple[bytes, str]] = []
    placements, centres_ref = _module_centres_ref(calibration)
    for index, (frame, detections, registration) in enumerate(
        zip(capture.frames, calibration.detections, calibration.registrations, strict=True)
    ):
        uv, ids = np.zeros((0, 2)), []
        if registration and len(centres_ref):
            T_cam_ref = np.linalg.inv(registration.T_ref_cam)
            points_cam = centres_ref @ T_cam_ref[:3, :3].T + T_cam_ref[:3, 3]
            ahead = points_cam[:, 2] > 0.05
            uv = capture.intrinsics.project(points_cam[ahead])
            ids = [m for (m, _), a in zip(placements, ahead, strict=True) if a]
        image = view_overlay(frame.color, detections, uv, ids)
        ok, png = cv2.imencode(".png", image)
        path = out / "views" / f"{index:06d}.png"
        atomic_write_bytes(path, png.tobytes())
        written.append(path)
        # the page shows them at half size as JPEG (the full PNGs sit next to it)
        small = cv2.resize(image, None, fx=0.5, fy=0.5, interpolation=cv2.INTER_AREA)
        ok, jpeg = cv2.imencode(".jpg", small, [cv2.IMWRITE_JPEG_QUALITY, 85])
        view_pngs.append((jpeg.tobytes(), f"view {index}"))
    return written, view_pngs


def _write_taxels_3d(model: SkinModel, prior: SkinModel | None, distance: np.ndarray, out: Path):
    """``taxels_3d.png`` (matplotlib) and ``taxels_3d.html`` (plotly); returns the paths
    written and the plotly figure for the page."""
    import matplotlib.pyplot as plt

    from skincal.report.model_plot import draw_model_3d

    written = []
    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    draw_model_3d(ax, model)
    ax.set_title(f"{model.part}: {model.n_taxels} taxels in {model.frame}")
    _png(out / "taxels_3d.png", fig)
    plt.close(fig)
    written.append(out / "taxels_3d.png")
    figure = figure_3d(model, prior, distance)
    atomic_write_text(out / "taxels_3d.html", figure.to_html(include_plotlyjs=True))
    written.append(out / "taxels_3d.html")
    return written, figure


def _write_histograms(
    model: SkinModel, prior: SkinModel | None, distance: np.ndarray, out: Path
) -> tuple[Path, list[bytes]]:
    """``histograms.png``: the views' spread per taxel and, with a prior, the distance to it
    (mm). Returns the path and the PNG bytes for the page."""
    import matplotlib.pyplot as plt

    taxels = ~model.thermal
    histograms = []
    spread = model.std_m if model.std_m is not None else np.full(len(model.taxel_ids), np.nan)
    panels = [("spread of the views per taxel, mm", spread[taxels])]
    if prior is not None and np.isfinite(distance[taxels]).any():
        panels.append(("distance to the prior (same ids), mm", distance[taxels]))
    fig, axes = plt.subplots(1, len(panels), figsize=(5 * len(panels), 3.5), squeeze=False)
    for ax, (title, values) in zip(axes[0], panels, strict=True):
        values = values[np.isfinite(values)] * 1e3
        ax.hist(values, bins=40, color="#4c72b0")
        ax.set_xlabel(title)
        ax.set_ylabel("taxels")
    histograms.append(_png(out / "histograms.png", fig))
    plt.close(fig)
    return out / "histograms.png", histograms


def _module_rows(calibration: Calibration, distance: np.ndarray) -> list[dict]:
    """One row per identified module for ``modules.csv`` and the page's table."""
    model = calibration.model
    identification = calibration.identification
    taxels = ~model.thermal
    rows = []
    for identity in identification.identities:
        module = identification.modules[identity.index]
        mine = (model.module_ids == identity.module_id) & taxels
        rows.append(
            {
                "module": identity.module_id,
                "method": identity.method,
                "confidence": round(identity.confidence, 2),
                "taxels_measured": int(np.sum(mine & (model.sources == "measured"))),
                "taxels_filled": int(np.sum(mine & (model.sources == "layout-fill"))),
                "thermal_seen": module.n_thermal,
                "fit_rms_mm": round(module.rms_m * 1e3, 3),
                "mean_mm_to_prior": (
                    round(float(np.nanmean(distance[mine]) * 1e3), 3)
                    if mine.any() and np.isfinite(distance[mine]).any()
                    else ""
                ),
                "note": identity.note,
            }
        )
    return rows


def _write_page(
    calibration: Calibration, figure, view_pngs, summary: dict, histograms, rows, out: Path
) -> Path:
    """``report.html``: everything above on one self-contained page; returns its path."""
    page = Page(f"skincal calibration: {calibration.model.part} in {calibration.link}")
    page.paragraph(calibration.summary())
    page.items(calibration.findings, "note")
    page.heading("Taxels in 3D")
    page.figure(figure)
    page.heading("Views: detections and identified modules")
    page.images(view_pngs)
    page.heading("Registration of the views")
    page.table(summary["views"])
    page.heading("Histograms")
    for png in histograms:
        page.image(png, "histograms")
    page.heading("Modules")
    page.table(rows)
    page.heading("Timings (s)")
    page.table([{k: round(v, 2) for k, v in calibration.timings.items()}])
    page.write(out / "report.html")
    return out / "report.html"


def write_calibration_report(
    calibration: Calibration, capture, layout, prior: SkinModel | None, out: Path
):
    """Write the report folder ``out``; returns the paths written."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: F401  (after the backend is chosen)

    out = Path(out)
    (out / "views").mkdir(parents=True, exist_ok=True)
    model = calibration.model
    written, view_pngs = _write_view_overlays(calibration, capture, out)
    distance = prior_distances(model, prior)
    paths_3d, figure = _write_taxels_3d(model, prior, distance, out)
    written.extend(paths_3d)
    histograms_path, histograms = _write_histograms(model, prior, distance, out)
    written.append(histograms_path)
    rows = _module_rows(calibration, distance)
    atomic_write_text(out / "modules.csv", rows_csv(rows))
    written.append(out / "modules.csv")
    summary = calibration_summary(calibration, distance)
    atomic_write_text(out / "summary.json", json.dumps(summary, indent=1))
    written.append(out / "summary.json")
    written.append(_write_page(calibration, figure, view_pngs, summary, histograms, rows, out))
    return written


def calibration_summary(calibration: Calibration, distance: np.ndarray | None = None) -> dict:
    """The numbers of a calibration as one JSON-ready dict (millimetres where it says mm)."""
    model = calibration.model
    taxels = ~model.thermal
    summary = {
        "link": calibration.link,
        "part": model.part,
        "taxels": int(taxels.sum()),
        "taxels_measured": int(np.sum(taxels & (model.sources == "measured"))),
        "modules_identified": calibration.identification.n_identified,
        "modules_seen": len(calibration.identification.modules),
        "anchor": {
            "method": calibration.anchor.method,
            "rms_mm": calibration.anchor.residual_m * 1e3,
            "points": calibration.anchor.n_points,
        },
        "views": [
            {
                "view": r.view,
                "registered": bool(r),
                "method": r.method,
                "depth_rms_mm": r.rms_m * 1e3,
                "taxel_pairs": r.taxel_pairs,
                "taxel_rms_mm": r.taxel_rms_m * 1e3,
                "reason": r.reason,
            }
            for r in calibration.registrations
        ],
        "timings_s": calibration.timings,
        "findings": calibration.findings,
    }
    if calibration.metric_scale is not None:
        summary["depth_scale"] = calibration.metric_scale.to_json()
        summary["depth_scale"]["corrected_by"] = calibration.depth_factor
    if calibration.depth_offset is not None:
        summary["depth_offset_px"] = calibration.depth_offset.to_json()
    if distance is not None and np.isfinite(distance[taxels]).any():
        d = distance[taxels][np.isfinite(distance[taxels])] * 1e3
        summary["to_prior_mm"] = {
            "mean": float(d.mean()),
            "median": float(np.median(d)),
            "p95": float(np.percentile(d, 95)),
            "max": float(d.max()),
        }
    return summary
