"""The report of `stratapose bench accuracy`: a text table, a markdown table and a PNG.

Rows are the cases of :mod:`stratapose.bench.accuracy` (medians over seeds), the tuning
set first and the held-out takes in their own section. The PNG is a bar chart drawn with
OpenCV: one bar per case (median mean joint error, mm), a dot for every seed's value, the
held-out cases in another colour, and the issue's 40 mm target as a dashed line.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from stratapose.evaluation.plot import FONT, PALETTE, THRESHOLD_COLOUR, nice_step, write_png

__all__ = ["TARGET_MM", "format_table", "markdown", "draw_chart", "write_report"]

#: the issue's per-take (and per-person) target, drawn on the chart
TARGET_MM = 40.0
_COLUMNS = ("case", "people", "frames", "mean_mm", "worst_joint", "worst_joint_mm", "pck_50", "longest_lost_run",
            "worst_person_mm")
_HEADERS = ("case", "P", "frames", "mean mm", "worst joint", "worst mm", "PCK@50", "longest lost", "worst person mm")


def _cell(row: dict, key: str) -> str:
    v = row.get(key)
    if v is None:
        return "-"
    if key == "pck_50":
        return f"{v:.3f}"
    if key in ("mean_mm", "worst_joint_mm", "worst_person_mm"):
        return f"{v:.1f}"
    if key == "longest_lost_run":
        return f"{v:g}"
    if key == "frames" and row.get("start_frame"):
        return f"{v} from {row['start_frame']}"
    return str(v)


def _sections(report: dict) -> list[tuple[str, list[dict]]]:
    rows = report["cases"]
    return [(title, [r for r in rows if r["held_out"] == held]) for title, held in
            (("tuning set", False), ("held out", True)) if any(r["held_out"] == held for r in rows)]


def _title(report: dict) -> str:
    bits = [f"{report['seeds']} seed(s)", f"first {report['frames']} frames at 25 fps, 5 cameras "
            f"(a take that leaves the cameras' views: its longest stretch inside them, 'N from S')"]
    if report.get("model_error"):
        bits.append(f"model error {report['model_error']}")
    if report.get("quick"):
        bits.append("quick subset")
    if report.get("singles_only"):
        bits.append("one-person cases only")
    return "bench accuracy: " + ", ".join(bits) + " (median over seeds)"


def format_table(report: dict) -> str:
    """The table printed on stdout."""
    lines = [_title(report)]
    for title, rows in _sections(report):
        cells = [_HEADERS] + [tuple(_cell(r, k) for k in _COLUMNS) for r in rows]
        widths = [max(len(c[i]) for c in cells) for i in range(len(_HEADERS))]
        lines += ["", f"[{title}]"]
        for k, c in enumerate(cells):
            lines.append("  ".join(x.ljust(w) if i in (0, 4) else x.rjust(w) for i, (x, w) in enumerate(zip(c, widths))))
            if k == 0:
                lines.append("  ".join("-" * w for w in widths))
    return "\n".join(lines)


def markdown(report: dict) -> str:
    """The report as markdown: a title line and one table per section."""
    out = [f"# {_title(report)}", ""]
    for title, rows in _sections(report):
        out += [f"## {title}", "", "| " + " | ".join(_HEADERS) + " |", "|" + "---|" * len(_HEADERS)]
        out += ["| " + " | ".join(_cell(r, k) for k in _COLUMNS) + " |" for r in rows]
        out.append("")
    return "\n".join(out)


def draw_chart(report: dict, width: int = 1100) -> np.ndarray:
    """The bar chart (H, W, 3) uint8 BGR: median mean joint error per case, seeds as dots."""
    rows = [r for _, rs in _sections(report) for r in rs]
    bar_h, top, left, right, bottom = 22, 48, 330, 40, 46
    height = top + bottom + bar_h * max(len(rows), 1)
    img = np.full((height, width, 3), 255, np.uint8)
    values = [s["mean_mm"] for r in rows for s in r["seeds"] if s["mean_mm"] is not None]
    vmax = max(values + [TARGET_MM]) * 1.08
    scale = (width - left - right) / vmax
    x_of = lambda v: int(round(left + v * scale))  # noqa: E731
    cv2.putText(img, _title(report), (10, 22), FONT, 0.5, (0, 0, 0), 1, cv2.LINE_AA)
    step = nice_step(vmax, 8)
    for k in range(int(vmax // step) + 1):
        x = x_of(k * step)
        cv2.line(img, (x, top - 4), (x, height - bottom), (225, 225, 225), 1)
        cv2.putText(img, f"{k * step:g}", (x - 10, height - bottom + 18), FONT, 0.4, (0, 0, 0), 1, cv2.LINE_AA)
    cv2.putText(img, "mean joint error (mm), bar: median over seeds, dots: seeds", (left, height - 10), FONT, 0.45,
                (0, 0, 0), 1, cv2.LINE_AA)
    for i, row in enumerate(rows):
        y0 = top + i * bar_h
        colour = PALETTE[1] if row["held_out"] else PALETTE[0]
        label = row["case"] if len(row["case"]) <= 44 else row["case"][:41] + "..."
        label += " (held out)" if row["held_out"] else ""
        cv2.putText(img, label, (8, y0 + 15), FONT, 0.38, (0, 0, 0), 1, cv2.LINE_AA)
        if row["mean_mm"] is not None:
            cv2.rectangle(img, (left, y0 + 4), (x_of(row["mean_mm"]), y0 + bar_h - 4), colour, -1)
        for s in row["seeds"]:
            if s["mean_mm"] is not None:
                cv2.circle(img, (x_of(s["mean_mm"]), y0 + bar_h // 2), 3, (0, 0, 0), -1, cv2.LINE_AA)
    x = x_of(TARGET_MM)
    for y in range(top - 4, height - bottom, 8):
        cv2.line(img, (x, y), (x, min(y + 4, height - bottom)), THRESHOLD_COLOUR, 2)
    cv2.putText(img, f"target {TARGET_MM:g} mm", (x + 4, top - 8), FONT, 0.4, THRESHOLD_COLOUR, 1, cv2.LINE_AA)
    return img


def _write_text(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)


def write_report(report: dict[str, Any], folder: str | Path) -> dict[str, Path]:
    """Write ``accuracy.md``, ``accuracy.png`` and ``accuracy.json`` into ``folder`` (created);
    each file is written to a temporary name and renamed."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    paths = {"markdown": folder / "accuracy.md", "png": folder / "accuracy.png", "json": folder / "accuracy.json"}
    _write_text(paths["markdown"], markdown(report))
    _write_text(paths["json"], json.dumps(report, indent=1) + "\n")
    tmp = folder / "accuracy.png.tmp"
    write_png(draw_chart(report), tmp)
    os.replace(tmp, paths["png"])
    return paths
