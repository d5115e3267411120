"""A self-contained HTML page (opens offline): numbers, tables, PNGs embedded as data URIs and
plotly figures with plotly.js inlined once."""

from __future__ import annotations

import base64
import html
from pathlib import Path

from skincal.fileio import atomic_write_text

STYLE = """
body { font-family: system-ui, sans-serif; margin: 2em auto; max-width: 1200px; color: #222; }
h1 { font-size: 1.5em; } h2 { font-size: 1.2em; margin-top: 2em; border-bottom: 1px solid #ddd; }
table { border-collapse: collapse; font-size: 0.9em; }
td, th { border: 1px solid #ddd; padding: 3px 8px; text-align: right; }
th { background: #f3f3f3; } td.text { text-align: left; }
img { max-width: 100%; border: 1px solid #eee; }
.views img { max-width: 49%; }
.note { color: #8a5a00; }
"""


class Page:
    """Sections appended in order, written with ``write``."""

    def __init__(self, title: str) -> None:
        self.title = title
        self.parts: list[str] = []
        self._plotly_included = False

    def heading(self, text: str) -> None:
        self.parts.append(f"<h2>{html.escape(text)}</h2>")

    def paragraph(self, text: str, css: str = "") -> None:
        klass = f' class="{css}"' if css else ""
        self.parts.append(f"<p{klass}>{html.escape(text)}</p>")

    def items(self, lines: list[str], css: str = "") -> None:
        if not lines:
            return
        klass = f' class="{css}"' if css else ""
        body = "".join(f"<li>{html.escape(line)}</li>" for line in lines)
        self.parts.append(f"<ul{klass}>{body}</ul>")

    def table(self, rows: list[dict], columns: list[str] | None = None) -> None:
        if not rows:
            self.paragraph("(none)")
            return
        columns = columns or list(rows[0])
        head = "".join(f"<th>{html.escape(str(c))}</th>" for c in columns)
        body = []
        for row in rows:
            cells = []
            for c in columns:
                value = row.get(c, "")
                if isinstance(value, float):
                    text, css = f"{value:.3g}" if abs(value) < 1e4 else f"{value:.0f}", ""
                else:
                    text, css = str(value), ' class="text"' if isinstance(value, str) else ""
                cells.append(f"<td{css}>{html.escape(text)}</td>")
            body.append("<tr>" + "".join(cells) + "</tr>")
        self.parts.append(f"<table><tr>{head}</tr>{''.join(body)}</table>")

    def image(self, data: bytes, alt: str) -> None:
        """An embedded PNG or JPEG (told apart by its first bytes)."""
        kind = "jpeg" if data[:2] == b"\xff\xd8" else "png"
        encoded = base64.b64encode(data).decode()
        self.parts.append(
            f'<img alt="{html.escape(alt)}" src="data:image/{kind};base64,{encoded}">'
        )

    def images(self, pngs: list[tuple[bytes, str]]) -> None:
        self.parts.append('<div class="views">')
        for png, alt in pngs:
            self.image(png, alt)
        self.parts.append("</div>")

    def figure(self, fig) -> None:
        """A plotly figure; plotly.js is inlined with the first one only."""
        self.parts.append(fig.to_html(full_html=False, include_plotlyjs=not self._plotly_included))
        self._plotly_included = True

    def write(self, path: str | Path) -> Path:
        text = (
            f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{html.escape(self.title)}"
            f"</title><style>{STYLE}</style></head><body><h1>{html.escape(self.title)}</h1>"
            + "\n".join(self.parts)
            + "</body></html>"
        )
        return atomic_write_text(path, text)
