"""Decoding a loaded scene's frames: colour images and label masks per camera, in rig order.

:class:`FrameReader` opens each camera's source (found by :mod:`stratapose.scene.sources`)
and applies the scene's size policy on every frame. Size policy ``pad``: colour images are
padded at the right / bottom by replicating their last column / row (so that a plain
background stays plain for keying and no artificial edge appears); masks are padded with 0
(background).
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import TYPE_CHECKING

import cv2
import numpy as np

from stratapose.errors import InputError
from stratapose.scene.sources import frame_ranges, size_problem

if TYPE_CHECKING:
    from stratapose.scene.model import Scene

__all__ = ["FrameReader", "fit_image", "check_complete", "MAX_GRAB_AHEAD"]

_PNG_END = b"\x00\x00\x00\x00IEND\xaeB`\x82"


def check_complete(path: Path) -> None:
    """Raise :class:`InputError` when a JPEG or PNG file is truncated: OpenCV decodes a cut
    JPEG without an error (the missing rows come out grey), so the file must end with its
    end marker (JPEG ``FF D9``, possibly followed by padding; PNG the ``IEND`` chunk)."""
    suffix = Path(path).suffix.lower()
    if suffix not in (".jpg", ".jpeg", ".png"):
        return
    try:
        with open(path, "rb") as fh:
            fh.seek(0, 2)
            size = fh.tell()
            fh.seek(max(0, size - 64))
            tail = fh.read()
    except OSError as exc:
        raise InputError(f"{path}: cannot read image ({exc.strerror or exc})") from None
    if suffix == ".png":
        ok = tail.endswith(_PNG_END)
    else:
        ok = tail.rstrip(b"\x00\r\n \t").endswith(b"\xff\xd9")
    if not ok:
        kind = "PNG" if suffix == ".png" else "JPEG"
        raise InputError(f"{path}: truncated or corrupt {kind} (no end marker): the frame would decode "
                         f"partly grey; re-export or re-copy it")

#: forward gaps up to this many frames are skipped by decoding, not by seeking
MAX_GRAB_AHEAD = 16


def fit_image(image: np.ndarray, expected: tuple[int, int], policy: str, where: str,
              replicate: bool = True) -> np.ndarray:
    """Return ``image`` (h, w[, c]) at the calibration size ``expected`` (w, h).

    Raises :class:`InputError` naming ``where`` when the size is wrong under
    ``policy``; with ``pad``, missing columns / rows are added at the right /
    bottom, replicating the edge (``replicate``) or with zeros.
    """
    h, w = image.shape[:2]
    problem = size_problem((w, h), expected, policy, where)
    if problem:
        raise InputError(problem)
    if (w, h) == tuple(expected):
        return image
    border = cv2.BORDER_REPLICATE if replicate else cv2.BORDER_CONSTANT
    return cv2.copyMakeBorder(image, 0, expected[1] - h, 0, expected[0] - w, border, value=0)


class _VideoStream:
    """One open video: sequential decoding, seeking only when the wanted frame is not next."""

    def __init__(self, path: Path):
        self.path = path
        self.cap = cv2.VideoCapture(str(path))
        if not self.cap.isOpened():
            raise InputError(f"{path}: cannot open video")
        self.next_index: int | None = 0
        self.seeks = 0

    def read(self, index: int) -> np.ndarray:
        if index != self.next_index:
            if self.next_index is not None and self.next_index < index <= self.next_index + MAX_GRAB_AHEAD:
                while self.next_index < index:
                    if not self.cap.grab():
                        raise InputError(f"{self.path}: cannot decode frame {self.next_index} "
                                         f"(the video ends early?)")
                    self.next_index += 1
            else:
                self.cap.set(cv2.CAP_PROP_POS_FRAMES, float(index))
                self.seeks += 1
                self.next_index = index
        ok, img = self.cap.read()
        if not ok or img is None:
            self.next_index = None  # position unknown: seek next time
            raise InputError(f"{self.path}: cannot decode frame {index}")
        self.next_index = index + 1
        return img

    def close(self) -> None:
        self.cap.release()


class FrameReader:
    """Decodes a scene's colour frames and label masks, per frame, in rig order.

    Video captures are opened once per camera and decoded sequentially;
    image sizes are checked (and padded under ``size_policy = "pad"``) on
    every frame. Not thread-safe; :meth:`iter_frames` reads ahead in one
    background thread.
    """

    def __init__(self, scene: "Scene"):
        self.scene = scene
        self._videos: dict[str, _VideoStream] = {}

    def _check_frame(self, frame: int) -> int:
        frame = int(frame)
        frames = self.scene.frames
        if frame not in frames:
            raise InputError(f"{self.scene.folder}: frame {frame} is outside the scene's frames "
                             f"{frame_ranges(frames)}")
        return frame

    def read_camera(self, camera: str, frame: int) -> np.ndarray:
        """BGR uint8 image (h, w, 3) of one camera at ``frame`` (at the calibration size)."""
        frame = self._check_frame(frame)
        src = self.scene.sources[camera]
        native = src.native(frame)
        if src.kind == "images":
            path = src.files.get(native)
            if path is None:
                raise InputError(f"{src.path}: frame {native} of camera {camera} is missing")
            # pixels as stored: an EXIF orientation tag must not rotate a calibrated view
            check_complete(path)  # before decoding: libjpeg would only print a warning
            img = cv2.imread(str(path), cv2.IMREAD_COLOR | cv2.IMREAD_IGNORE_ORIENTATION)
            if img is None:
                raise InputError(f"{path}: cannot read image (missing or corrupt)")
        else:
            stream = self._videos.get(camera)
            if stream is None:
                stream = self._videos[camera] = _VideoStream(src.path)
            img = stream.read(native)
        where = src.describe(native)
        return fit_image(img, self.scene.rig[camera].size, self.scene.size_policy, where, replicate=True)

    def read(self, frame: int) -> list[np.ndarray]:
        """BGR uint8 images, one (h, w, 3) per camera in rig order, at ``frame``."""
        return [self.read_camera(name, frame) for name in self.scene.rig.names]

    def mask_path(self, camera: str, frame: int) -> Path:
        """The mask file of ``camera`` at scene frame ``frame``: from ``[masks]``, else
        ``masks/<camera>/<frame:06d>.png``."""
        src = getattr(self.scene, "mask_sources", {}).get(camera)
        if src is None:
            return self.scene.folder / "masks" / camera / f"{int(frame):06d}.png"
        return src.files.get(src.native(frame), src.path)

    def read_masks(self, frame: int) -> list[np.ndarray]:
        """Label masks, one (h, w) uint8 per camera in rig order: 0 background,
        1..P people in ``[[people]]`` order, 255 a person unlabelled (any other
        non-zero value of the file)."""
        frame = self._check_frame(frame)
        people = len(self.scene.people)
        out = []
        for name in self.scene.rig.names:
            path = self.mask_path(name, frame)
            m = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
            if m is None:
                raise InputError(f"{path}: cannot read mask (missing or corrupt)")
            check_complete(path)
            if m.dtype != np.uint8 or m.ndim not in (2, 3) or (m.ndim == 3 and m.shape[2] not in (3, 4)):
                raise InputError(f"{path}: a mask must be an 8-bit image (one channel, or colour read "
                                 f"as grey), got {m.dtype} with shape {m.shape}")
            if m.ndim == 3:
                m = cv2.cvtColor(m, cv2.COLOR_BGRA2GRAY if m.shape[2] == 4 else cv2.COLOR_BGR2GRAY)
            unlabelled = (m > people) & (m != 255)
            if unlabelled.any():
                m = m.copy()
                m[unlabelled] = 255
            out.append(fit_image(m, self.scene.rig[name].size, self.scene.size_policy, str(path),
                                 replicate=False))
        return out

    def iter_frames(self, frames: Iterable[int] | None = None, prefetch: int = 2
                    ) -> Iterator[tuple[int, list[np.ndarray]]]:
        """Yield ``(frame, images)`` for ``frames`` (default: all the scene's), decoding
        up to ``prefetch`` frames ahead in a background thread."""
        frames = list(self.scene.frames if frames is None else frames)
        if not frames:
            return
        with ThreadPoolExecutor(max_workers=1) as pool:
            pending = [pool.submit(self.read, f) for f in frames[: max(1, prefetch)]]
            nxt = len(pending)
            for i, frame in enumerate(frames):
                images = pending[i].result()
                pending[i] = None
                if nxt < len(frames):
                    pending.append(pool.submit(self.read, frames[nxt]))
                    nxt += 1
                yield frame, images

    def close(self) -> None:
        """Release the video captures."""
        for stream in self._videos.values():
            stream.close()
        self._videos.clear()

    def __enter__(self) -> "FrameReader":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
