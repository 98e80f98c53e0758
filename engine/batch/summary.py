"""``OUT/summary.csv`` and ``OUT/summary.md``: one row per take.

Columns: ``take``, ``state`` (done, skipped, failed, lost), ``exit_code``, ``frames`` (tracked
in total), ``fps`` (frames per second of tracking over its runs), ``mean_error_mm`` (the
overall mean joint error against ``groundtruth.jsonl``, empty without one), ``attempts``,
``resumed`` and ``message`` (an error, or why a take was skipped or started over).
"""

from __future__ import annotations

import csv
import io
import os
from pathlib import Path
from typing import Any

__all__ = ["write_summary", "COLUMNS"]

COLUMNS = ("take", "state", "exit_code", "frames", "fps", "mean_error_mm", "attempts", "resumed", "message")


def _cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return f"{value:.3f}".rstrip("0").rstrip(".")
    return str(value)


def _atomic(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)


def write_summary(out: Path, results: list[dict[str, Any]]) -> tuple[Path, Path]:
    """Write both summaries (atomically); returns their paths."""
    rows = [{c: _cell(r.get(c)) for c in COLUMNS} for r in results]
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=COLUMNS, lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    _atomic(out / "summary.csv", buf.getvalue())
    counts: dict[str, int] = {}
    for r in results:
        counts[r["state"]] = counts.get(r["state"], 0) + 1
    lines = [f"# Batch summary ({len(results)} takes: "
             + ", ".join(f"{n} {s}" for s, n in sorted(counts.items())) + ")", "",
             "| " + " | ".join(COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    for row in rows:
        lines.append("| " + " | ".join(row[c].replace("|", "\\|").replace("\n", " ") for c in COLUMNS) + " |")
    md, csv_path = out / "summary.md", out / "summary.csv"
    _atomic(md, "\n".join(lines) + "\n")
    return csv_path, md
