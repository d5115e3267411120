"""Rows of dicts as CSV text (the reports' ``modules.csv``)."""

from __future__ import annotations

import csv
import io


def rows_csv(rows: list[dict]) -> str:
    """CSV with a header from the first row's keys; no rows: an empty text."""
    buffer = io.StringIO()
    if rows:
        writer = csv.DictWriter(buffer, fieldnames=list(rows[0]), lineterminator="\n")
        writer.writeheader()
        writer.writerows(rows)
    return buffer.getvalue()
