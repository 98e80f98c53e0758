"""`stratapose evaluate OUT SCENE [--truth FILE] [--json] [--plot FILE]`: tracked poses against truth.

Metrics and their exact meanings: :mod:`stratapose.evaluation.metrics`. With ``--json``
stdout is exactly one JSON object (notes go to stderr); without it a table.
``--plot`` writes the figure of ``stratapose plot OUT SCENE`` (per person the trajectories,
the confidence per part and the mean joint error per frame; :mod:`stratapose.evaluation.figure`).
"""

from __future__ import annotations

import argparse
import json
import sys

from stratapose.body.layout import JOINTS, PARTS


def register(sub) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "evaluate",
        help="compare a tracker run with the ground truth (joint errors, lost parts, PCK, jitter, swaps)",
        description="Compare OUT/poses.jsonl with the scene's groundtruth.jsonl (or --truth FILE): "
                    "mean joint error in mm per person and joint, worst frames, parts lost (mean error "
                    "of the part's joints over 150 mm, judged from the truth), PCK at 50 and 100 mm, "
                    "jitter (mean joint acceleration) and left/right swaps. The init frame is excluded. A frame "
                    "where the tracker reports a person absent while the truth has them counts every part "
                    "lost; the absent frames are counted per person.",
    )
    p.add_argument("out", metavar="OUT", help="tracker output folder holding poses.jsonl")
    p.add_argument("scene", metavar="SCENE", help="the scene folder that was tracked")
    p.add_argument("--truth", metavar="FILE", help="ground truth jsonl (default SCENE/groundtruth.jsonl)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    p.add_argument("--plot", metavar="FILE.png",
                   help="write a PNG per person of the trajectories, confidence and mean joint error over time "
                        "(what 'stratapose plot OUT SCENE' writes)")
    return p


def _f(v: float | None, fmt: str = "{:.1f}") -> str:
    return "-" if v is None else fmt.format(v)


def format_table(result: dict) -> str:
    """A readable report of an ``Evaluation.to_json()`` object."""
    people, extra = result["people"], result["extra"]
    ids = list(people)
    col = max(10, *(len(i) + 2 for i in ids))
    lines = [f"evaluate {extra['poses']} against {extra['truth']}",
             f"  {extra['frames_evaluated']} frames evaluated (init frame {extra['init_frame']} excluded)"]
    skipped = extra["frames_without_truth"]
    if skipped:
        lines.append(f"  skipped {len(skipped)} frame{'s' if len(skipped) != 1 else ''} of poses.jsonl with no "
                     f"truth: {', '.join(map(str, skipped[:10]))}{' ...' if len(skipped) > 10 else ''}")
    lines.append(f"  overall mean joint error: {_f(result['overall_mm'])} mm")
    lines.append("")

    def row(label: str, values: list[str]) -> str:
        return f"  {label:<24}" + "".join(f"{v:>{col}}" for v in values)

    lines.append(row("", ids))
    lines.append(row("mean joint error (mm)", [_f(people[i]["mean_mm"]) for i in ids]))
    lines.append(row("PCK 50 mm", [_f(people[i]["pck_50"], "{:.1%}") for i in ids]))
    lines.append(row("PCK 100 mm", [_f(people[i]["pck_100"], "{:.1%}") for i in ids]))
    lines.append(row("frames over 150 mm", [str(people[i]["frames_over_150mm"]) for i in ids]))
    lines.append(row("longest lost run", [str(people[i]["longest_lost_run"]) for i in ids]))
    lines.append(row("jitter (mm/s^2)", [_f(people[i]["jitter_mm_s2"], "{:.0f}") for i in ids]))
    lines.append(row("truth jitter (mm/s^2)", [_f(extra["people"][i]["truth_jitter_mm_s2"], "{:.0f}") for i in ids]))
    lines.append(row("left/right swap frames", [str(len(people[i]["lr_swap_frames"])) for i in ids]))
    ex = extra["people"]
    if any(ex[i].get("absent_frames") or ex[i].get("truth_absent_frames") for i in ids):
        lines.append(row("frames absent (tracker)", [str(ex[i]["absent_frames"]) for i in ids]))
        lines.append(row("  of them truth present", [str(ex[i]["absent_when_present"]) for i in ids]))
        lines.append(row("frames absent (truth)", [str(ex[i]["truth_absent_frames"]) for i in ids]))
        lines.append(row("  of them tracked", [str(ex[i]["present_when_absent"]) for i in ids]))
    lines.append("")
    lines.append(row("joint error (mm)", ids))
    for name in JOINTS:
        lines.append(row(f"  {name}", [_f(people[i]["joints"][name]) for i in ids]))
    lines.append("")
    lines.append(row("frames lost, per part", ids))
    for part in PARTS:
        lines.append(row(f"  {part}", [str(len(people[i]["lost_parts"][part])) for i in ids]))
    for i in ids:
        worst = ", ".join(f"{f} ({_f(e)} mm)" for f, e in people[i]["worst_frames"])
        lines.append(f"\n  {i}: worst frames {worst}")
        for part in PARTS:
            frames = people[i]["lost_parts"][part]
            if frames:
                lines.append(f"  {i}: {part} lost in frames {_spans(frames)}")
        if people[i]["lr_swap_frames"]:
            lines.append(f"  {i}: left/right swapped in frames {_spans(people[i]['lr_swap_frames'])}")
    return "\n".join(lines)


def _spans(frames: list[int]) -> str:
    """[3, 4, 5, 9] -> '3-5, 9'."""
    out, start = [], None
    for k, f in enumerate(frames):
        if start is None:
            start = f
        if k + 1 == len(frames) or frames[k + 1] != f + 1:
            out.append(str(start) if start == f else f"{start}-{f}")
            start = None
    return ", ".join(out)


def run(args: argparse.Namespace) -> int:
    from stratapose.evaluation.report import evaluate_run, write_error_plot

    evaluation = evaluate_run(args.out, args.scene, args.truth)
    result = evaluation.to_json()
    if args.plot:
        write_error_plot(evaluation, args.plot, scene=args.scene)
    if args.json:
        print(json.dumps(result, allow_nan=False))
        skipped = result["extra"]["frames_without_truth"]
        if skipped:
            print(f"stratapose evaluate: skipped {len(skipped)} frames of poses.jsonl with no truth", file=sys.stderr)
    else:
        print(format_table(result))
    if args.plot:
        print(f"plot: {args.plot}", file=sys.stderr if args.json else sys.stdout)
    return 0
