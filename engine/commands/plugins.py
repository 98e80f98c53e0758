"""`stratapose plugins [--json] [--strict]`: every cue, dynamics model and body model, and
the distribution each came from; broken third-party plugins (with the reason) at the end.

The registry is built exactly as ``stratapose track`` builds it (built-ins, then the
entry-point group ``stratapose``), but never with ``strict`` loading, so that every
broken plugin is listed rather than only the first; ``--strict`` then turns their
presence into exit code 1. Two plugins registering one name are a ``PluginError``
(exit 1) naming both distributions, as in ``track``.
"""

from __future__ import annotations

import argparse
import json
from typing import Any

#: Kinds in the order they are listed, with their headings.
KINDS = (("cues", "cues"), ("dynamics", "dynamics models"), ("body_models", "body models"))


def register(sub) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "plugins",
        help="list every cue, dynamics model and body model with its distribution, and broken plugins",
        description=(
            "List the cues, dynamics models and body models known to stratapose (built-ins and "
            "third-party plugins found through the entry-point group 'stratapose'), the distribution "
            "each came from and its description; broken plugins are listed at the end with the reason."
        ),
    )
    p.add_argument("--json", action="store_true",
                   help='print one JSON object: {"cues": [...], "dynamics": [...], "body_models": [...], "broken": [...]}')
    p.add_argument("--strict", action="store_true", help="exit 1 when any plugin is broken")
    return p


def describe(registry) -> dict[str, Any]:
    """The registry as plain data (the ``--json`` output).

    Returns
    -------
    dict
        ``{kind: [{"name", "distribution", "plugin", "description"[, "per_camera"]}, ...]}``
        for ``kind`` in cues, dynamics, body_models (sorted by name), and
        ``"broken": [message, ...]`` (each naming the plugin, its distribution and the reason).
    """
    out: dict[str, Any] = {}
    for kind, _ in KINDS:
        rows = []
        for name, reg in sorted(registry.kinds.get(kind, {}).items()):
            row = {"name": name, "distribution": reg.distribution, "plugin": reg.plugin,
                   "description": getattr(reg.record, "description", "")}
            if kind == "cues":
                row["per_camera"] = bool(reg.record.per_camera)
            rows.append(row)
        out[kind] = rows
    out["broken"] = list(registry.broken)
    return out


def format_text(info: dict[str, Any]) -> str:
    """The human-readable listing: one aligned table per kind, then the broken plugins."""
    lines: list[str] = []
    for kind, heading in KINDS:
        rows = info[kind]
        lines.append(f"{heading} ({len(rows)}):")
        if not rows:
            lines.append("  (none)")
        w_name = max([len(r["name"]) for r in rows] + [4])
        w_dist = max([len(r["distribution"]) for r in rows] + [12])
        if rows:
            lines.append(f"  {'name':<{w_name}}  {'distribution':<{w_dist}}  description")
        for r in rows:
            extra = " [per camera]" if r.get("per_camera") else ""
            lines.append(f"  {r['name']:<{w_name}}  {r['distribution']:<{w_dist}}  {r['description']}{extra}")
        lines.append("")
    broken = info["broken"]
    lines.append(f"broken plugins ({len(broken)}):")
    if broken:
        lines.extend(f"  {msg}" for msg in broken)
    else:
        lines.append("  (none)")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    from stratapose.plugin.registry import load_registry

    registry = load_registry(strict=False)
    info = describe(registry)
    print(json.dumps(info, indent=2) if args.json else format_text(info))
    return 1 if (args.strict and registry.broken) else 0
