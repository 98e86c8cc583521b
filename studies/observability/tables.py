"""CSV files of the observability sweep: rows with a column each, in a chosen order."""

from __future__ import annotations

import csv
import io
from collections.abc import Sequence
from pathlib import Path
from typing import Any


def write_table(path: Path, rows: list[dict[str, Any]]) -> Path:
    """Rows with possibly different keys as one CSV (columns in first-seen order)."""
    columns = list(dict.fromkeys(k for r in rows for k in r))
    write_rows(path, rows, columns)
    return path


def write_rows(path: Path, rows: list[dict[str, Any]], columns: Sequence[str]) -> None:
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(columns), extrasaction="ignore")
        writer.writeheader()
        for row in rows:
            writer.writerow({c: row.get(c, "") for c in columns})


def csv_text(rows: list[dict[str, Any]]) -> str:
    """Rows with possibly different keys as CSV text (columns in first-seen order)."""
    text = io.StringIO()
    writer = csv.DictWriter(text, fieldnames=list(dict.fromkeys(k for r in rows for k in r)))
    writer.writeheader()
    writer.writerows(rows)
    return text.getvalue()
