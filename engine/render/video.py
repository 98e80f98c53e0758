"""Writing videos with PyAV (the optional extra ``stratapose[video]``; it brings its own FFmpeg).

:class:`VideoWriter` encodes BGR frames as H.264 (``libx264``, else another H.264 encoder of
the FFmpeg build, yuv420p, constant quality :data:`CRF`); when the build has no H.264 encoder
it falls back to MPEG-4 part 2 with a warning. Frames are converted to 4:2:0 with OpenCV
(BT.601). The video is written to a temporary file in
the same folder and renamed over the target only by :meth:`VideoWriter.finish`, so a failed
or interrupted render leaves any earlier file of that name as it was.
"""

from __future__ import annotations

import logging
import os
from fractions import Fraction
from pathlib import Path

import cv2
import numpy as np

from stratapose.errors import InputError

log = logging.getLogger(__name__)

__all__ = ["VideoWriter", "require_av", "pick_codec", "VIDEO_SUFFIXES", "EXTRA", "CRF"]

#: File suffixes a video is written as (the container follows the suffix).
VIDEO_SUFFIXES = (".mp4", ".mkv", ".mov")
#: The pip extra that installs the video writer.
EXTRA = 'pip install "stratapose[video]"'
#: H.264 constant-rate factor (lower is better; 18-23 is visually near lossless).
CRF = 18
#: libx264's speed preset: ``superfast`` encodes about twice as fast as ``veryfast`` at the
#: same quality, in files about twice as large.
PRESET = "superfast"
_H264 = ("libx264", "libopenh264", "h264")
_FALLBACK = ("mpeg4",)


def require_av():
    """The ``av`` module (PyAV); an :class:`InputError` (exit 2) naming the extra when absent."""
    try:
        import av  # noqa: F401
    except ImportError:
        raise InputError(f"writing video needs PyAV, which is not installed: {EXTRA} "
                         "(or pip install av)") from None
    return av


def _has_encoder(av, name: str) -> bool:
    try:
        av.Codec(name, "w")
        return True
    except Exception:
        return False


def pick_codec(av) -> tuple[str, bool]:
    """``(encoder name, is H.264)``: the first available of libx264, libopenh264, h264, else
    MPEG-4 part 2; an :class:`InputError` when the FFmpeg build has none of them."""
    for name in _H264:
        if _has_encoder(av, name):
            return name, True
    for name in _FALLBACK:
        if _has_encoder(av, name):
            return name, False
    raise InputError("the installed PyAV has no H.264 or MPEG-4 encoder; reinstall it: pip install --force-reinstall av")


def _rate(fps: float) -> Fraction:
    return Fraction(fps).limit_denominator(1001)


class VideoWriter:
    """One video file being written.

    Parameters
    ----------
    path : the target (.mp4, .mkv or .mov); its folder must exist.
    size : (w, h) of every frame, both even.
    fps : frames per second.
    codec : encoder name (default :func:`pick_codec`'s).
    """

    def __init__(self, path: str | Path, size: tuple[int, int], fps: float, codec: str | None = None) -> None:
        av = require_av()
        self.path = Path(path)
        w, h = int(size[0]), int(size[1])
        if w % 2 or h % 2:
            raise ValueError(f"video size must be even, got {w}x{h}")
        if codec is None:
            codec, self.h264 = pick_codec(av)
        else:
            self.h264 = codec in _H264
        self.codec = codec
        self.size = (w, h)
        self.frames = 0
        self._tmp = self.path.with_name(f".{self.path.stem}.part{self.path.suffix}")
        fmt = {".mp4": "mp4", ".mkv": "matroska", ".mov": "mov"}[self.path.suffix.lower()]
        try:
            self._container = av.open(str(self._tmp), mode="w", format=fmt)
        except Exception as exc:
            raise InputError(f"{self.path}: cannot write the video: {exc}") from None
        options = {"crf": str(CRF), "preset": PRESET} if codec == "libx264" else {}
        self._stream = self._container.add_stream(codec, rate=_rate(fps), options=options)
        self._stream.width, self._stream.height = w, h
        self._stream.pix_fmt = "yuv420p"
        if not self.h264:
            self._stream.bit_rate = max(2_000_000, int(w * h * fps * 0.25))
        self._av = av

    def write(self, image: np.ndarray) -> None:
        """Encode one (h, w, 3) uint8 BGR frame."""
        if image.shape[:2] != (self.size[1], self.size[0]):
            raise ValueError(f"frame of {image.shape[1]}x{image.shape[0]} for a {self.size[0]}x{self.size[1]} video")
        # OpenCV's BT.601 conversion to planar 4:2:0 is faster than PyAV's and reads back closer
        frame = self._av.VideoFrame.from_ndarray(cv2.cvtColor(image, cv2.COLOR_BGR2YUV_I420), format="yuv420p")
        for packet in self._stream.encode(frame):
            self._container.mux(packet)
        self.frames += 1

    def finish(self) -> Path:
        """Flush the encoder, close the file and rename it over the target."""
        for packet in self._stream.encode(None):
            self._container.mux(packet)
        self._container.close()
        os.replace(self._tmp, self.path)
        return self.path

    def abort(self) -> None:
        """Close and delete the temporary file (the target is not touched)."""
        try:
            self._container.close()
        except Exception:
            pass
        try:
            self._tmp.unlink()
        except FileNotFoundError:
            pass
