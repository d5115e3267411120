"""The report of a comparison: ``report.html`` (self-contained: numbers, histograms, the taxels
in 3D coloured by error, the module table), the figures as PNG and HTML, and the numbers
(``comparison.json``, ``modules.csv``)."""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np

from skincal.fileio import atomic_write_bytes, atomic_write_text
from skincal.report.html import Page
from skincal.report.plotly_parts import points_trace, segments_trace
from skincal.report.tables import rows_csv


def write_compare_report(comparison, result, reference, out: Path, summary: dict) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import plotly.graph_objects as go

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.5))
    for ax, values, title in (
        (axes[0], comparison.error_m, "absolute (link frame)"),
        (axes[1], comparison.shape_error_m, "shape (after best rigid fit)"),
    ):
        ax.hist(values * 1e3, bins=40, color="#4c72b0")
        ax.set_xlabel("error, mm")
        ax.set_title(title)
    axes[0].set_ylabel("taxels")
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110, bbox_inches="tight")
    plt.close(fig)
    histogram = buffer.getvalue()
    atomic_write_bytes(out / "error_histogram.png", histogram)
    written.append(out / "error_histogram.png")
    row = {int(t): i for i, t in enumerate(result.ids)}
    p = np.array([result.positions[row[int(t)]] for t in comparison.taxel_ids]).reshape(-1, 3)
    p = p * 1e3
    e = comparison.error_m * 1e3
    ref_rows = {int(t): i for i, t in enumerate(reference.ids)}
    q = np.array([reference.positions[ref_rows[int(t)]] for t in comparison.taxel_ids]) * 1e3
    q = q.reshape(-1, 3)
    fig3d = go.Figure(
        [
            points_trace(
                p,
                "result",
                size=3,
                color=e,
                colorscale="Viridis",
                colorbar=dict(title="mm"),
                text=[
                    f"taxel {t}: {x:.2f} mm" for t, x in zip(comparison.taxel_ids, e, strict=True)
                ],
            ),
            points_trace(q, "reference", size=2, color="#d62728", opacity=0.5),
            segments_trace(p, q, "error", "#999"),
        ]
    )
    fig3d.update_layout(
        title="result vs reference (mm)",
        scene=dict(aspectmode="data", xaxis_title="x mm", yaxis_title="y mm", zaxis_title="z mm"),
    )
    atomic_write_text(out / "compare_3d.html", fig3d.to_html(include_plotlyjs=True))
    written.append(out / "compare_3d.html")
    rows = comparison.per_module()
    atomic_write_text(out / "modules.csv", rows_csv(rows))
    atomic_write_text(out / "comparison.json", json.dumps(summary, indent=1))
    written += [out / "modules.csv", out / "comparison.json"]
    page = Page(f"skincal compare: {summary['result_file']} vs {summary['reference_file']}")
    page.paragraph(
        f"{summary['compared']} of {summary['reference']} reference taxels compared (coverage "
        f"{summary['coverage']:.1%}); wrong ids {summary['wrong_ids']}; frame {summary['frame']}"
    )
    page.table(
        [
            {"error (mm)": key, **{k.replace("_mm", ""): v for k, v in summary[key].items()}}
            for key in ("absolute", "shape")
        ]
    )
    page.heading("Histograms")
    page.image(histogram, "error histograms")
    page.heading("Result vs reference in 3D")
    page.figure(fig3d)
    page.heading("Modules")
    page.table(rows)
    page.write(out / "report.html")
    written.append(out / "report.html")
    return written
