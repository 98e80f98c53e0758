"""`stratapose masks SCENE -o DIR [--frames A:B]`: write the silhouettes of a scene for a look
before tracking.

Writes, for every scene frame in A..B (inclusive; default every frame) and camera,
``DIR/<camera>/<frame:06d>.png``: the label mask after the garbage mattes (0 background,
255 foreground; with method ``masks`` or a segmenter with labels, 1..P the people, 255 an
unlabelled person), and one contact sheet per frame, ``DIR/sheets/<frame:06d>.png``: every
view with its foreground tinted red and outlined, the area outside the garbage matte
darkened. init.json is not needed.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import cv2
import numpy as np

from stratapose.errors import InputError

__all__ = ["register", "run", "select_frames", "overlay"]


def register(sub) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "masks",
        help="write every camera's silhouettes (PNG) and a contact sheet per frame",
        description=("Segment a scene as its [segmentation] says and write DIR/<camera>/<frame:06d>.png "
                     "(0 background, 255 foreground, or the people's labels 1..P) and "
                     "DIR/sheets/<frame:06d>.png (the views with the foreground tinted red, outside the "
                     "garbage matte darkened), to check the masks before tracking."),
    )
    p.add_argument("scene", metavar="SCENE", help="scene folder")
    p.add_argument("-o", "--output", required=True, metavar="DIR", help="folder to write")
    p.add_argument("--frames", default=None, metavar="A:B", help="inclusive scene frame range (default: every frame)")
    p.add_argument("--max-width", type=int, default=2000, metavar="PX", help="sheet width limit (default 2000)")
    return p


def select_frames(text: str | None, frames) -> list[int]:
    """The scene frames in ``A:B`` (inclusive; gaps allowed), every frame when None."""
    frames = list(frames)
    if text is None:
        return frames
    try:
        a, b = (int(x) for x in text.split(":"))
    except ValueError:
        raise InputError(f"--frames must be A:B (inclusive frame numbers), got {text!r}") from None
    chosen = [f for f in frames if a <= f <= b]
    if b < a or not chosen:
        raise InputError(f"--frames {text}: no scene frame in {a}..{b} (the scene's frames: {frames[0]}.."
                         f"{frames[-1]})")
    return chosen


def overlay(image: np.ndarray, mask: np.ndarray, allowed: np.ndarray | None) -> np.ndarray:
    """BGR ``image`` with ``mask``'s foreground tinted red and outlined, the pixels outside
    ``allowed`` (the garbage matte) at a third of their brightness."""
    out = image.astype(np.float32)
    if allowed is not None:
        out[~allowed] *= 1.0 / 3.0
    fg = mask != 0
    out[fg] = 0.5 * out[fg] + 0.5 * np.array([0, 0, 255], np.float32)
    out = out.astype(np.uint8)
    contours, _ = cv2.findContours(fg.astype(np.uint8), cv2.RETR_LIST, cv2.CHAIN_APPROX_SIMPLE)
    thick = max(1, int(round(min(image.shape[:2]) / 300)))
    cv2.drawContours(out, contours, -1, (0, 255, 255), thick)
    return out


def run(args: argparse.Namespace) -> int:
    from stratapose.evaluation.sheet import contact_sheet
    from stratapose.scene.load import load_scene
    from stratapose.scene.reader import FrameReader
    from stratapose.scene.segmentation.silhouettes import Silhouettes

    scene = load_scene(args.scene, truth=False)
    frames = select_frames(args.frames, scene.frames)
    out = Path(args.output)
    if out.exists() and not out.is_dir():
        raise InputError(f"-o {out}: exists and is not a folder")
    for cam in scene.rig.names:
        (out / cam).mkdir(parents=True, exist_ok=True)
    (out / "sheets").mkdir(parents=True, exist_ok=True)
    with FrameReader(scene) as reader:
        sil = Silhouettes(scene, reader)
        for f in frames:
            images = reader.read(f)
            labels = sil.labels(f, images)
            for cam, lab in zip(scene.rig.names, labels):
                path = out / cam / f"{f:06d}.png"
                if not cv2.imwrite(str(path), lab):
                    raise InputError(f"{path}: cannot write the mask")
            tiles = [overlay(img, lab, a) for img, lab, a in zip(images, labels, sil.mattes)]
            sheet = contact_sheet(tiles, list(scene.rig), title=f"frame {f} ({sil.method})", max_width=args.max_width)
            cv2.imwrite(str(out / "sheets" / f"{f:06d}.png"), sheet)
    print(f"wrote {len(frames)} frame(s) x {len(scene.rig)} camera(s) of masks and {len(frames)} sheet(s) to {out} "
          f"({sil.describe()})")
    return 0
