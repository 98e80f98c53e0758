"""Frame sources per camera (image folders, videos), image sizes and the size policy.

A scene's frames live in ``images/<camera>/<frame:06d>.<suffix>`` (suffixes
:data:`IMAGE_SUFFIXES`, any case) or in ``videos/<camera>.<mp4|avi|mov|mkv>``;
``[files]`` in ``scene.toml`` may name another source or a file-name pattern
(:mod:`stratapose.scene.patterns`). :func:`discover_source` finds a camera's
source and its frame numbers; :func:`size_problem` judges an image size under a
size policy. Decoding is in :mod:`stratapose.scene.reader`.

Size policy ``pad``: an image smaller than the calibration's size gets the
missing columns / rows at the right / bottom; an image larger than the
calibration's size is an error under either policy.
"""

from __future__ import annotations

import re
import struct
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import cv2

IMAGE_NAME = re.compile(r"^(\d{6,})\.(png|jpg|jpeg|bmp|tif|tiff)$", re.IGNORECASE)
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")
VIDEO_SUFFIXES = (".mp4", ".avi", ".mov", ".mkv")
SIZE_POLICIES = ("error", "pad")


@dataclass(frozen=True)
class ImageInfo:
    """Header facts of an image file: ``width``, ``height``, ``channels``, bits per channel ``depth``."""

    width: int
    height: int
    channels: int
    depth: int

    @property
    def size(self) -> tuple[int, int]:
        """(w, h)."""
        return (self.width, self.height)


def image_info(path: Path) -> ImageInfo | None:
    """Read the size of a PNG or JPEG from its header only (cheap); None if unrecognised."""
    try:
        with open(path, "rb") as f:
            head = f.read(26)
            if head[:8] == b"\x89PNG\r\n\x1a\n" and head[12:16] == b"IHDR" and len(head) >= 26:
                w, h = struct.unpack(">II", head[16:24])
                channels = {0: 1, 2: 3, 3: 3, 4: 2, 6: 4}.get(head[25], 0)
                return ImageInfo(int(w), int(h), channels, int(head[24]))
            if head[:2] != b"\xff\xd8":
                return None
            f.seek(2)
            while True:
                byte = f.read(1)
                while byte == b"\xff":
                    byte = f.read(1)
                if not byte:
                    return None
                marker = byte[0]
                if marker in (0xD8, 0x01) or 0xD0 <= marker <= 0xD7:
                    continue
                seg = f.read(2)
                if len(seg) < 2:
                    return None
                length = struct.unpack(">H", seg)[0]
                if 0xC0 <= marker <= 0xCF and marker not in (0xC4, 0xC8, 0xCC):
                    data = f.read(6)
                    if len(data) < 6:
                        return None
                    depth, h, w, n = struct.unpack(">BHHB", data)
                    return ImageInfo(int(w), int(h), int(n), int(depth))
                f.seek(length - 2, 1)
    except OSError:
        return None


def read_image_info(path: Path) -> ImageInfo | None:
    """:func:`image_info` from the header, else by decoding the image (BMP, TIFF); None if unreadable."""
    info = image_info(path)
    if info is not None:
        return info
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None:
        return None
    return ImageInfo(int(img.shape[1]), int(img.shape[0]), 1 if img.ndim == 2 else int(img.shape[2]),
                     int(img.dtype.itemsize * 8))


def frame_ranges(frames: Iterable[int]) -> str:
    """Compact text of frame numbers: ``[0, 1, 2, 5, 7, 8] -> "0-2, 5, 7-8"``."""
    values = sorted(set(int(v) for v in frames))
    if not values:
        return "none"
    parts = []
    start = prev = values[0]
    for v in values[1:] + [None]:
        if v is not None and v == prev + 1:
            prev = v
            continue
        parts.append(f"{start}" if start == prev else f"{start}-{prev}")
        if v is not None:
            start = prev = v
    return ", ".join(parts)


@dataclass(frozen=True)
class CameraSource:
    """Where one camera's frames come from.

    ``kind`` is ``"images"`` (``path`` a folder, a single image or a file-name
    pattern, ``files`` frame -> file) or ``"video"`` (``path`` the file, frames
    are 0-based decode indices). ``frames`` are the source's own frame numbers
    present (file numbers or decode indices), sorted; ``size`` (w, h) of the
    first frame, None when it could not be read. ``offset`` is the ``[sync]``
    offset: scene frame ``k`` is the source's frame ``k + offset``.
    """

    camera: str
    kind: str
    path: Path
    frames: tuple[int, ...]
    files: Mapping[int, Path] = field(default_factory=dict)
    size: tuple[int, int] | None = None
    offset: int = 0

    @property
    def scene_frames(self) -> tuple[int, ...]:
        """The scene frames this source covers (its frames minus ``offset``, those >= 0)."""
        return tuple(f - self.offset for f in self.frames if f - self.offset >= 0)

    def native(self, frame: int) -> int:
        """The source's own frame number of scene frame ``frame``."""
        return int(frame) + self.offset

    def file(self, frame: int) -> Path:
        """The image file of ``frame`` (image sources only)."""
        return self.files[frame]

    def describe(self, frame: int | None = None) -> str:
        """The file a frame is read from, for messages."""
        if self.kind == "images" and frame is not None and frame in self.files:
            return str(self.files[frame])
        if self.kind == "video" and frame is not None:
            return f"{self.path} (frame {frame})"
        return str(self.path)


def list_images(camera: str, folder: Path) -> tuple[CameraSource | None, list[str]]:
    problems: list[str] = []
    files: dict[int, Path] = {}
    for entry in sorted(folder.iterdir()):
        if not entry.is_file() or entry.suffix.lower() not in IMAGE_SUFFIXES:
            continue
        m = IMAGE_NAME.match(entry.name)
        if not m:
            problems.append(f"{entry}: image name is not a frame number <frame:06d>.<suffix> "
                            f"({'|'.join(x[1:] for x in IMAGE_SUFFIXES)})")
            continue
        frame = int(m.group(1))
        if frame in files:
            problems.append(f"{entry}: frame {frame} also exists as {files[frame].name}")
            continue
        files[frame] = entry
    if not files:
        problems.append(f"{folder}: no frames for camera {camera} (expected files named "
                        f"<frame:06d>.<{'|'.join(x[1:] for x in IMAGE_SUFFIXES)}>, e.g. 000000.png)")
        return None, problems
    return image_source(camera, folder, files, problems), problems


def image_source(camera: str, path: Path, files: Mapping[int, Path], problems: list[str]) -> CameraSource:
    """A ``"images"`` source of ``files`` (frame -> file); the first image's size is read
    (a problem naming it when it cannot be)."""
    frames = tuple(sorted(files))
    info = read_image_info(files[frames[0]])
    if info is None:
        problems.append(f"{files[frames[0]]}: cannot read image")
    size = info.size if info else None
    return CameraSource(camera, "images", path, frames, dict(files), size)


def probe_video(camera: str, path: Path) -> tuple[CameraSource | None, list[str]]:
    cap = cv2.VideoCapture(str(path))
    try:
        if not cap.isOpened():
            return None, [f"{path}: cannot open video for camera {camera}"]
        count = int(round(cap.get(cv2.CAP_PROP_FRAME_COUNT)))
        w = int(round(cap.get(cv2.CAP_PROP_FRAME_WIDTH)))
        h = int(round(cap.get(cv2.CAP_PROP_FRAME_HEIGHT)))
    finally:
        cap.release()
    if count <= 0:
        return None, [f"{path}: the video reports no frames (frame count {count})"]
    size = (w, h) if w > 0 and h > 0 else None
    return CameraSource(camera, "video", path, tuple(range(count)), {}, size), []


def discover_source(
    folder: Path, camera: str, override: str | None = None, where: str = "scene.toml"
) -> tuple[CameraSource | None, list[str]]:
    """Find the frame source of ``camera`` in a scene folder.

    Parameters
    ----------
    folder : the scene folder.
    camera : camera name.
    override : the ``[files]`` entry for this camera (relative to ``folder``), if any:
        an image folder or a video file.
    where : how to name ``scene.toml`` in messages.

    Returns
    -------
    (source or None, problems) ; every problem names its path.
    """
    if override is not None:
        path = folder / override
        if path.is_dir():
            return list_images(camera, path)
        if path.is_file():
            if path.suffix.lower() in VIDEO_SUFFIXES:
                return probe_video(camera, path)
            return None, [f"{where}: files.{camera}: {path} is neither an image folder nor a "
                          f"video ({'|'.join(s[1:] for s in VIDEO_SUFFIXES)})"]
        return None, [f"{where}: files.{camera}: {path} does not exist"]
    images = folder / "images" / camera
    videos = [folder / "videos" / f"{camera}{s}" for s in VIDEO_SUFFIXES]
    videos = [v for v in videos if v.is_file()]
    if images.is_dir() and videos:
        return None, [f"{images}: camera {camera} has both an image folder and {videos[0]}; "
                      f"keep one of them"]
    if len(videos) > 1:
        return None, [f"{folder / 'videos'}: camera {camera} has several videos: "
                      + ", ".join(v.name for v in videos)]
    if images.is_dir():
        return list_images(camera, images)
    if videos:
        return probe_video(camera, videos[0])
    return None, [f"{images}: missing: no frames for camera {camera} (expected the folder "
                  f"images/{camera}/ or videos/{camera}.<{'|'.join(s[1:] for s in VIDEO_SUFFIXES)}>)"]


def size_problem(actual: tuple[int, int], expected: tuple[int, int], policy: str, where: str) -> str | None:
    """The problem with an image of size ``actual`` (w, h) where the calibration says
    ``expected`` under ``policy``; None when it is acceptable (equal, or smaller with ``pad``)."""
    if tuple(actual) == tuple(expected):
        return None
    if policy == "pad" and actual[0] <= expected[0] and actual[1] <= expected[1]:
        return None
    text = f"{where}: image size {actual[0]}x{actual[1]}, the calibration says {expected[0]}x{expected[1]}"
    if policy == "pad":
        return text + " (size_policy 'pad' only adds columns/rows; the image is larger)"
    return text + " (set size_policy = \"pad\" in scene.toml to pad at the right/bottom)"
